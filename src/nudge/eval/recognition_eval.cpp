#include "nudge/eval/recognition_eval.hpp"

#include "nudge/robot/pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <limits>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/eval/segmentation_eval.hpp"
#include "nudge/eval/segmentation_metrics.hpp"
#include "nudge/sim/object_set.hpp"
#include "nudge/sim/world.hpp"

namespace nudge::eval {
namespace {

using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// F1 of one curve point: `used(view push, view index)` selects the views whose best match
/// counts.
RecognitionCurve curve(int n, const std::vector<ObjectRecognition>& objects,
                       const std::vector<double>& thresholds,
                       const std::function<bool(const ObjectRecognition&, int)>& used) {
  RecognitionCurve c;
  c.n = n;
  for (double t : thresholds) {
    int tp = 0, fp = 0, fn = 0;
    for (const ObjectRecognition& o : objects)
      for (const SceneTrial& s : o.scenes) {
        // The best match over the used views (ties: the first).
        int best = -1;
        for (int v = 0; v < static_cast<int>(s.views.size()); ++v)
          if (used(o, v) && (best < 0 || s.views[v].error_m < s.views[best].error_m)) best = v;
        const bool accepted = best >= 0 && s.views[best].error_m <= t;
        if (s.contains_object) {
          if (accepted && s.views[best].on_object) {
            ++tp;
          } else {
            ++fn;
            if (accepted) ++fp;  // accepted, but somewhere else
          }
        } else if (accepted) {
          ++fp;
        }
      }
    c.f1.push_back(tp == 0 ? 0.0 : 2.0 * tp / (2.0 * tp + fp + fn));
  }
  for (std::size_t i = 0; i < thresholds.size(); ++i)
    if (c.f1[i] > c.f1_best) {
      c.f1_best = c.f1[i];
      c.threshold_m = thresholds[i];
    }
  return c;
}

Json curveJson(const std::vector<RecognitionCurve>& curves) {
  Json a = Json::array();
  for (const RecognitionCurve& c : curves)
    a.push_back({{"n", c.n}, {"f1_best", c.f1_best}, {"threshold", c.threshold_m}, {"f1", c.f1}});
  return a;
}

}  // namespace

std::string RecognitionEvalConfig::validate() const {
  std::ostringstream e;
  if (objects_dir.empty())
    e << "objects_dir must be set: the procedural set changes with every scene's seed, so an "
         "object learned in one scene is not in the next";
  else if (pushes < 1 || pushes > 20)
    e << "pushes = " << pushes << " must be in [1, 20]";
  else if (positive_scenes < 1)
    e << "positive_scenes = " << positive_scenes << " must be >= 1";
  else if (negative_scenes < 0)
    e << "negative_scenes = " << negative_scenes << " must be >= 0";
  else if (clutter < 0)
    e << "clutter = " << clutter << " must be >= 0";
  else if (thresholds_m.empty())
    e << "thresholds_m must not be empty";
  else if (std::string l = localizer.validate(); !l.empty())
    e << "localizer." << l;
  return e.str();
}

RecognitionEvalResult evaluateRecognition(const RecognitionEvalConfig& config,
                                          const RecognitionProgress& progress) {
  if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL("RecognitionEvalConfig: ", e);
  const std::vector<sim::ObjectAsset> set = sim::loadObjectSet(config.objects_dir);
  std::vector<std::string> all_ids;
  for (const auto& a : set) all_ids.push_back(a.id);
  std::vector<std::string> ids = config.object_ids.empty() ? all_ids : config.object_ids;
  for (const std::string& id : ids)
    NUDGE_CHECK(std::find(all_ids.begin(), all_ids.end(), id) != all_ids.end(),
                "RecognitionEvalConfig: object '", id, "' is not in ", config.objects_dir.string());
  NUDGE_CHECK(static_cast<int>(all_ids.size()) >= config.clutter + 2,
              "RecognitionEvalConfig: clutter = ", config.clutter, " needs at least ",
              config.clutter + 2, " objects in the set, ", config.objects_dir.string(), " has ",
              all_ids.size());
  robot::EpisodeConfig episode = config.episode;
  episode.num_pushes = config.pushes;

  RecognitionEvalResult out;
  out.thresholds_m = config.thresholds_m;
  std::vector<double> ms;
  for (std::size_t oi = 0; oi < ids.size(); ++oi) {
    ObjectRecognition rec;
    rec.id = ids[oi];
    // Seeds: per object a block of 100 (learning scene, then the test scenes).
    const std::uint64_t base = config.seed + 100 * oi;
    rec.learn_seed = base;

    // 1. Learning by pushing, the object alone.
    sim::SceneConfig learn;
    learn.seed = base;
    learn.objects_dir = config.objects_dir;
    learn.layout = sim::Layout::kSpread;
    learn.object_ids = {rec.id};
    const SimEpisode sim_ep = runSimEpisode(learn, episode);
    const ObjectModel model = robot::objectModelFromEpisode(sim_ep.episode, rec.id);
    rec.pushes_done = static_cast<int>(sim_ep.episode.pushes.size());
    for (const ObjectView& v : model.views) {
      rec.view_push.push_back(v.push);
      rec.view_points.push_back(static_cast<int>(v.points_W.size()));
    }
    if (!model.views.empty() && !sim_ep.instances_after.empty()) {
      const ObjectView& last = model.views.back();
      const std::size_t k = static_cast<std::size_t>(last.push - 1);
      rec.segmentation_on_object =
          k < sim_ep.instances_after.size() &&
          majorityInstance(last.points_W, sim_ep.instances_after[k], last.camera, last.X_WC) > 0;
    }
    rec.message = sim_ep.episode.message;
    if (progress) {
      std::ostringstream m;
      m << "object " << oi + 1 << " of " << ids.size() << " (" << rec.id << "): learned "
        << model.views.size() << " views in " << rec.pushes_done << " pushes";
      progress(m.str());
    }

    // 2. Test scenes: heaps with and without the object.
    std::vector<std::string> others;
    for (const std::string& id : all_ids)
      if (id != rec.id) others.push_back(id);
    const int num_scenes = config.positive_scenes + config.negative_scenes;
    for (int s = 0; s < num_scenes; ++s) {
      SceneTrial trial;
      trial.seed = base + 1 + static_cast<std::uint64_t>(s);
      trial.contains_object = s < config.positive_scenes;
      // Clutter drawn from the seed: a partial Fisher-Yates over the other objects.
      Rng rng(trial.seed * 7919 + 17);
      std::vector<std::string> pool = others;
      const int n_clutter = config.clutter + (trial.contains_object ? 0 : 1);
      for (int i = 0; i < n_clutter; ++i) std::swap(pool[i], pool[i + rng.index(pool.size() - i)]);
      sim::SceneConfig sc;
      sc.seed = trial.seed;
      sc.objects_dir = config.objects_dir;
      sc.layout = config.test_layout;
      if (trial.contains_object) sc.object_ids.push_back(rec.id);
      sc.object_ids.insert(sc.object_ids.end(), pool.begin(), pool.begin() + n_clutter);
      const auto world = sim::World::create(sc);
      const RgbdFrame frame = world->captureFrame();
      const cv::Mat instances = world->renderInstances();
      int target_instance = 0;
      for (const auto& o : world->objects())
        if (o.asset.id == rec.id && o.on_table) target_instance = o.instance;
      const LocalizationScene scene(frame, config.localizer);
      for (int v = 0; v < static_cast<int>(model.views.size()); ++v) {
        const auto t0 = Clock::now();
        const ViewMatch m = localizeView(model, v, scene, config.localizer);
        ViewTrial vt;
        vt.ms = msSince(t0);
        ms.push_back(vt.ms);
        vt.error_m = m.aligned ? m.error_m : config.localizer.max_match_distance_m;
        if (m.aligned && target_instance > 0) {
          // Projected into the new frame: the learning frame's pixels do not apply here.
          PointCloud placed = model.views[v].points_W.transformed(m.X_W_V);
          std::fill(placed.pixels.begin(), placed.pixels.end(), PointCloud::noPixel());
          vt.on_object =
              majorityInstance(placed, instances, frame.camera, frame.X_WC) == target_instance;
        }
        trial.views.push_back(vt);
      }
      if (progress) {
        std::ostringstream m;
        m << "  " << rec.id << " scene " << s + 1 << " of " << num_scenes << " (seed " << trial.seed
          << (trial.contains_object ? ", with it" : ", without it") << "): errors";
        for (const ViewTrial& vt : trial.views) {
          char b[48];
          std::snprintf(b, sizeof b, " %.1f%s", vt.error_m * 1e3, vt.on_object ? "*" : "");
          m << b;
        }
        m << " mm";
        progress(m.str());
      }
      rec.scenes.push_back(std::move(trial));
    }
    out.objects.push_back(std::move(rec));
  }

  // 3. Curves.
  for (int n = 1; n <= config.pushes; ++n) {
    out.pushes.push_back(
        curve(n, out.objects, config.thresholds_m, [n](const ObjectRecognition& o, int v) {
          return o.view_push[static_cast<std::size_t>(v)] == n;
        }));
    out.views.push_back(curve(n, out.objects, config.thresholds_m,
                              [n](const ObjectRecognition&, int v) { return v < n; }));
  }
  if (!ms.empty()) {
    double sum = 0;
    for (double x : ms) sum += x;
    out.localization_ms_mean = sum / static_cast<double>(ms.size());
    out.localization_ms_max = *std::max_element(ms.begin(), ms.end());
  }
  return out;
}

void writeRecognitionEvalJson(const RecognitionEvalResult& r, const RecognitionEvalConfig& config,
                              const std::filesystem::path& file) {
  Json objects = Json::array();
  for (const ObjectRecognition& o : r.objects) {
    Json scenes = Json::array();
    for (const SceneTrial& s : o.scenes) {
      Json err = Json::array(), on = Json::array();
      for (const ViewTrial& v : s.views) {
        err.push_back(v.error_m);
        on.push_back(v.on_object);
      }
      scenes.push_back({{"seed", s.seed},
                        {"contains_object", s.contains_object},
                        {"error_m", err},
                        {"on_object", on}});
    }
    objects.push_back({{"id", o.id},
                       {"learn_seed", o.learn_seed},
                       {"pushes_done", o.pushes_done},
                       {"view_push", o.view_push},
                       {"view_points", o.view_points},
                       {"segmentation_on_object", o.segmentation_on_object},
                       {"episode", o.message},
                       {"scenes", scenes}});
  }
  writeJsonFile(
      file,
      Json{{"views", curveJson(r.views)},
           {"pushes", curveJson(r.pushes)},
           {"thresholds", r.thresholds_m},
           {"objects", objects},
           {"localization_ms",
            {{"mean_per_view", r.localization_ms_mean}, {"max_per_view", r.localization_ms_max}}},
           {"config",
            {{"objects_dir", config.objects_dir.string()},
             {"seed", config.seed},
             {"pushes", config.pushes},
             {"positive_scenes", config.positive_scenes},
             {"negative_scenes", config.negative_scenes},
             {"clutter", config.clutter},
             {"test_layout", sim::toString(config.test_layout)},
             {"accept_max_error_m", config.localizer.accept_max_error_m}}}});
}

}  // namespace nudge::eval
