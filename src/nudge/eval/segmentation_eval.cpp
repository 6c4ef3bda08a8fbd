#include "nudge/eval/segmentation_eval.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/sim/sim_robot.hpp"
#include "nudge/sim/world.hpp"

namespace nudge::eval {
namespace {

/// Scores of the points' density image against `truth` at every threshold: overlap and boundary.
void scoreAll(const PointCloud& points, const RgbdFrame& frame, const cv::Mat& truth, int stride,
              const std::vector<double>& thresholds, std::vector<MaskScore>* overlap,
              std::vector<MaskScore>* boundary) {
  overlap->clear();
  boundary->clear();
  const cv::Mat density = pointDensityImage(points, frame.camera, frame.X_WC, stride);
  for (double t : thresholds) {
    const cv::Mat mask = binarize(density, t);
    overlap->push_back(scoreMask(mask, truth));
    boundary->push_back(boundaryScore(mask, truth));
  }
}

double mean(const std::vector<double>& v) {
  if (v.empty()) return 0.0;
  double s = 0.0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

double stddev(const std::vector<double>& v) {
  if (v.size() < 2) return 0.0;
  const double m = mean(v);
  double s = 0.0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size()));
}

SegmentationAggregate aggregate(const std::vector<const MaskScore*>& overlap,
                                const std::vector<const MaskScore*>& boundary) {
  std::vector<double> f1, p, r, bf;
  for (const MaskScore* s : overlap) {
    f1.push_back(s->f1);
    p.push_back(s->precision);
    r.push_back(s->recall);
  }
  for (const MaskScore* s : boundary) bf.push_back(s->f1);
  SegmentationAggregate a;
  a.f1_mean = mean(f1);
  a.f1_std = stddev(f1);
  a.precision_mean = mean(p);
  a.recall_mean = mean(r);
  a.boundary_f_mean = mean(bf);
  return a;
}

Json aggregateJson(const SegmentationAggregate& a) {
  return {{"f1_mean", a.f1_mean},
          {"f1_std", a.f1_std},
          {"precision_mean", a.precision_mean},
          {"recall_mean", a.recall_mean},
          {"boundary_f_mean", a.boundary_f_mean}};
}

}  // namespace

SimEpisode runSimEpisode(const sim::SceneConfig& scene, const robot::EpisodeConfig& episode,
                         const robot::PushObserver& observer) {
  if (std::string e = scene.validate(); !e.empty()) NUDGE_FAIL(e);
  if (std::string e = episode.validate(); !e.empty()) NUDGE_FAIL("EpisodeConfig: ", e);
  const auto world = sim::World::create(scene);
  sim::SimRobot robot(*world);
  sim::SimCamera camera(*world);
  SimEpisode out;
  // The episode's first frame is taken with the hand parked: so is this ground truth.
  robot.park();
  out.instances_initial = world->renderInstances();
  out.episode = robot::runSegmentationEpisode(robot, camera, episode,
                                              [&](const robot::PushRecord& r) {
                                                out.instances_after.push_back(
                                                    world->renderInstances());
                                                if (observer) observer(r);
                                              });
  out.objects = world->objects();
  return out;
}

std::string SegmentationEvalConfig::validate() const {
  std::ostringstream e;
  if (scenes < 1)
    e << "scenes = " << scenes << " must be >= 1";
  else if (count < 1)
    e << "count = " << count << " must be >= 1";
  else if (pushes < 1 || pushes > 20)
    e << "pushes = " << pushes << " must be in [1, 20]";
  else if (run_lccp && lccp_seed_resolutions_m.empty())
    e << "lccp_seed_resolutions_m must not be empty";
  else if (const std::string s0 = lccp.validate(); run_lccp && !s0.empty())
    e << "lccp." << s0;
  return e.str();
}

SegmentationEvalResult evaluateSegmentation(const SegmentationEvalConfig& config,
                                            const SegmentationProgress& progress) {
  if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL("SegmentationEvalConfig: ", e);
  robot::EpisodeConfig episode = config.episode;
  episode.num_pushes = config.pushes;
  if (std::string e = episode.validate(); !e.empty()) NUDGE_FAIL("EpisodeConfig: ", e);
  const int stride = episode.segmenter.cloud.pixel_stride;

  SegmentationEvalResult out;
  out.thresholds = defaultThresholds();
  const std::size_t nt = out.thresholds.size();
  const auto K = static_cast<std::size_t>(config.pushes);

  for (int k = 0; k < config.scenes; ++k) {
    sim::SceneConfig scene;
    scene.seed = config.seed + static_cast<std::uint64_t>(k);
    scene.objects_dir = config.objects_dir;
    scene.count = config.count;
    scene.layout = config.layout;
    scene.depth = config.depth;
    const SimEpisode sim_episode = runSimEpisode(scene, episode);
    const robot::EpisodeResult& ep = sim_episode.episode;
    const cv::Mat& instances_initial = sim_episode.instances_initial;
    const std::vector<cv::Mat>& instances_after = sim_episode.instances_after;
    SceneSegmentationResult s;
    s.seed = scene.seed;
    s.pushes_done = static_cast<int>(ep.pushes.size());
    s.restarts = ep.restarts;

    // After push k: the selected hypothesis's confirmed points in that push's frame. An episode
    // that ended early keeps its last state for the remaining k; no segmentation scores 0.
    std::vector<MaskScore> overlap, boundary;
    PointCloud last_points;
    const RgbdFrame* last_frame = nullptr;
    const cv::Mat* last_instances = nullptr;
    for (std::size_t p = 0; p < K; ++p) {
      if (p < ep.pushes.size()) {
        const robot::PushRecord& rec = ep.pushes[p];
        last_points.clear();
        for (const TrackedHypothesis& t : rec.hypotheses)
          if (t.id == rec.selected_id) last_points = t.confirmed();
        last_frame = &rec.after;
        last_instances = &instances_after[p];
        s.perception_ms.push_back(rec.update.ms.total_ms);
      }
      int instance = 0;
      if (last_frame != nullptr && !last_points.empty())
        instance = majorityInstance(last_points, *last_instances, last_frame->camera,
                                    last_frame->X_WC);
      s.target_instance.push_back(instance);
      if (instance > 0) {
        scoreAll(last_points, *last_frame, instanceMask(*last_instances, instance), stride,
                 out.thresholds, &overlap, &boundary);
      } else {
        overlap.assign(nt, MaskScore{});
        boundary.assign(nt, MaskScore{});
      }
      s.overlap.push_back(overlap);
      s.boundary.push_back(boundary);
    }

    // LCCP on the first frame, scored against the object the interactive segmentation ended on
    // (else the one the first push aimed at).
    if (config.run_lccp) {
      s.lccp_instance = s.target_instance.back();
      if (s.lccp_instance == 0 && !ep.pushes.empty() && ep.pushes.front().plan.valid) {
        for (const ObjectHypothesis& h : ep.initial.hypotheses)
          if (h.id == ep.pushes.front().plan.hypothesis_id)
            s.lccp_instance = majorityInstance(h.points, instances_initial,
                                               ep.initial_frame.camera, ep.initial_frame.X_WC);
      }
      s.lccp_overlap.assign(nt, MaskScore{});
      s.lccp_boundary.assign(nt, MaskScore{});
      if (s.lccp_instance > 0) {
        const cv::Mat truth = instanceMask(instances_initial, s.lccp_instance);
        const OrganizedCloud cloud = makeOrganizedCloud(ep.initial_frame, episode.segmenter.cloud);
        std::vector<double> best_f1(nt, -1.0);
        for (double seed_res : config.lccp_seed_resolutions_m) {
          LccpConfig lc = config.lccp;
          lc.seed_resolution_m = seed_res;
          lc.viewpoint_W = ep.initial_frame.X_WC.translation();
          const LccpResult r = segmentLccp(cloud.cloud, lc);
          s.lccp_ms += r.ms;
          // The segment with the best overlap with the ground truth (§6.1.2), per threshold.
          for (const std::vector<int>& seg : segmentsOf(r)) {
            std::vector<MaskScore> so, sb;
            scoreAll(cloud.cloud.subset(seg), ep.initial_frame, truth, stride, out.thresholds,
                     &so, &sb);
            for (std::size_t t = 0; t < nt; ++t) {
              if (so[t].f1 > best_f1[t]) {
                best_f1[t] = so[t].f1;
                s.lccp_overlap[t] = so[t];
                s.lccp_boundary[t] = sb[t];
              }
            }
          }
        }
      }
    }
    s.message = ep.message;
    out.per_scene.push_back(std::move(s));
    if (progress) progress(k, config.scenes, out.per_scene.back());
  }

  // Aggregates.
  const std::size_t n = out.per_scene.size();
  out.sweep_f1_mean.assign(K, std::vector<double>(nt, 0.0));
  out.lccp_sweep_f1_mean.assign(nt, 0.0);
  for (const SceneSegmentationResult& s : out.per_scene) {
    for (std::size_t p = 0; p < K; ++p)
      for (std::size_t t = 0; t < nt; ++t)
        out.sweep_f1_mean[p][t] += s.overlap[p][t].f1 / static_cast<double>(n);
    if (config.run_lccp)
      for (std::size_t t = 0; t < nt; ++t)
        out.lccp_sweep_f1_mean[t] += s.lccp_overlap[t].f1 / static_cast<double>(n);
  }
  double best_all = -1.0;
  for (std::size_t t = 0; t < nt; ++t) {
    double sum = 0.0;
    for (std::size_t p = 0; p < K; ++p) sum += out.sweep_f1_mean[p][t];
    if (sum > best_all) {
      best_all = sum;
      out.threshold_index = static_cast<int>(t);
    }
  }
  for (std::size_t p = 0; p < K; ++p) {
    std::vector<const MaskScore*> o, b;
    for (const SceneSegmentationResult& s : out.per_scene) {
      o.push_back(&s.overlap[p][static_cast<std::size_t>(out.threshold_index)]);
      b.push_back(&s.boundary[p][static_cast<std::size_t>(out.threshold_index)]);
    }
    out.pushes.push_back(aggregate(o, b));
    const auto it = std::max_element(out.sweep_f1_mean[p].begin(), out.sweep_f1_mean[p].end());
    out.best_threshold_index.push_back(static_cast<int>(it - out.sweep_f1_mean[p].begin()));
    out.best_f1_mean.push_back(*it);
  }
  if (config.run_lccp) {
    const auto it = std::max_element(out.lccp_sweep_f1_mean.begin(), out.lccp_sweep_f1_mean.end());
    out.lccp_threshold_index = static_cast<int>(it - out.lccp_sweep_f1_mean.begin());
    std::vector<const MaskScore*> o, b;
    for (const SceneSegmentationResult& s : out.per_scene) {
      o.push_back(&s.lccp_overlap[static_cast<std::size_t>(out.lccp_threshold_index)]);
      b.push_back(&s.lccp_boundary[static_cast<std::size_t>(out.lccp_threshold_index)]);
    }
    out.lccp = aggregate(o, b);
  }
  std::vector<double> ms;
  for (const SceneSegmentationResult& s : out.per_scene)
    ms.insert(ms.end(), s.perception_ms.begin(), s.perception_ms.end());
  out.perception_ms_mean = mean(ms);
  out.perception_ms_max = ms.empty() ? 0.0 : *std::max_element(ms.begin(), ms.end());
  return out;
}

void writeSegmentationEvalJson(const SegmentationEvalResult& r,
                               const SegmentationEvalConfig& config,
                               const std::filesystem::path& file) {
  const auto ti = static_cast<std::size_t>(r.threshold_index);
  Json pushes = Json::array();
  for (std::size_t p = 0; p < r.pushes.size(); ++p) {
    Json j = aggregateJson(r.pushes[p]);
    j["k"] = p + 1;
    j["best_threshold"] = r.thresholds[static_cast<std::size_t>(r.best_threshold_index[p])];
    j["f1_mean_at_best"] = r.best_f1_mean[p];
    pushes.push_back(std::move(j));
  }
  Json lccp = nullptr;
  if (config.run_lccp) {
    lccp = aggregateJson(r.lccp);
    lccp["threshold"] = r.thresholds[static_cast<std::size_t>(r.lccp_threshold_index)];
    Json res = Json::array();
    for (double s : config.lccp_seed_resolutions_m) res.push_back(s);
    lccp["seed_resolutions_m"] = res;
  }
  Json per_scene = Json::array();
  for (const SceneSegmentationResult& s : r.per_scene) {
    Json f1 = Json::array(), prec = Json::array(), rec = Json::array(), bf = Json::array();
    for (std::size_t p = 0; p < s.overlap.size(); ++p) {
      f1.push_back(s.overlap[p][ti].f1);
      prec.push_back(s.overlap[p][ti].precision);
      rec.push_back(s.overlap[p][ti].recall);
      bf.push_back(s.boundary[p][ti].f1);
    }
    Json js = {{"seed", s.seed},
               {"pushes_done", s.pushes_done},
               {"restarts", s.restarts},
               {"target_instance", s.target_instance},
               {"f1", f1},
               {"precision", prec},
               {"recall", rec},
               {"boundary_f", bf},
               {"perception_ms", s.perception_ms},
               {"message", s.message}};
    if (config.run_lccp) {
      const auto lt = static_cast<std::size_t>(r.lccp_threshold_index);
      js["lccp"] = {{"instance", s.lccp_instance},
                    {"f1", s.lccp_overlap[lt].f1},
                    {"precision", s.lccp_overlap[lt].precision},
                    {"recall", s.lccp_overlap[lt].recall},
                    {"boundary_f", s.lccp_boundary[lt].f1},
                    {"ms", s.lccp_ms}};
    }
    per_scene.push_back(std::move(js));
  }
  Json sweep = {{"thresholds", r.thresholds}, {"f1_mean", r.sweep_f1_mean}};
  if (config.run_lccp) sweep["lccp_f1_mean"] = r.lccp_sweep_f1_mean;
  writeJsonFile(file,
                Json{{"pushes", pushes},
                     {"lccp", lccp},
                     {"threshold", r.thresholds[ti]},
                     {"thresholds", r.thresholds},
                     {"sweep", sweep},
                     {"perception_ms", {{"mean", r.perception_ms_mean}, {"max", r.perception_ms_max}}},
                     {"scenes", r.per_scene.size()},
                     {"per_scene", per_scene},
                     {"config",
                      {{"scenes", config.scenes},
                       {"seed", config.seed},
                       {"objects", config.objects_dir.empty() ? std::string("procedural")
                                                              : config.objects_dir.string()},
                       {"count", config.count},
                       {"layout", config.layout == sim::Layout::kHeap ? "heap" : "spread"},
                       {"depth", config.depth == sim::DepthMode::kRgbd ? "rgbd" : "stereo"},
                       {"pushes", config.pushes},
                       {"stride", config.episode.segmenter.cloud.pixel_stride},
                       {"backward_rounds",
                        config.episode.segmenter.backward_verification_rounds}}}});
}

}  // namespace nudge::eval
