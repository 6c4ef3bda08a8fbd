// nudge learn / recognize / eval recognition: object learning from the segmentation by pushing
// and multi-view recognition (thesis §3.5, §6.1.3).
//   learn      one segmentation episode in a simulated scene; the confirmed points after each push
//              are the views of the object model, written as a model directory
//              (recognition/object_model.hpp);
//   recognize  localizes a model in a frame directory (recognition/localizer.hpp): found or not,
//              pose, error, overlay image;
//   eval recognition  F1 over the error threshold per number of pushes and of views (Fig. 6.6,
//              6.7; eval/recognition_eval.hpp).

#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>

#include "command.hpp"
#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"
#include "nudge/core/frame_io.hpp"
#include "nudge/core/image_io.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/core/pose.hpp"
#include "nudge/eval/recognition_eval.hpp"
#include "nudge/robot/pipeline.hpp"
#include "nudge/eval/segmentation_eval.hpp"
#include "nudge/recognition/localizer.hpp"
#include "nudge/recognition/object_model.hpp"

namespace nudge::cli {

namespace {

Json poseJson(const Eigen::Isometry3d& X) {
  const std::array<double, 16> m = toRowMajor(X);
  return Json(std::vector<double>(m.begin(), m.end()));
}

/// The frame with the best view's points drawn where they were found: green when accepted, red
/// when not.
cv::Mat drawRecognition(const RgbdFrame& frame, const ObjectModel& model,
                        const LocalizationResult& r) {
  cv::Mat out = frame.color.clone();
  if (r.best_view < 0) return out;
  const cv::Scalar colour = r.found ? cv::Scalar(0, 220, 0) : cv::Scalar(0, 0, 230);  // BGR
  const Eigen::Isometry3d X_CW = frame.X_WC.inverse();
  for (const auto& p : model.views[static_cast<std::size_t>(r.best_view)].points_W.points_W) {
    const auto uv = frame.camera.project(X_CW * (r.X_W_V * p.cast<double>()));
    if (uv && frame.camera.contains(*uv))
      cv::circle(out, cv::Point(static_cast<int>(uv->x()), static_cast<int>(uv->y())), 1, colour,
                 cv::FILLED, cv::LINE_8);
  }
  char text[160];
  std::snprintf(text, sizeof text, "%s: view %d, error %.2f mm", r.found ? "found" : "not found",
                r.best_view, r.error_m * 1e3);
  cv::putText(out, text, cv::Point(10, 24), cv::FONT_HERSHEY_SIMPLEX, 0.6, colour, 2);
  return out;
}

}  // namespace

Run registerLearn(CLI::App& app) {
  struct Options {
    std::uint64_t seed = 1;
    std::string objects;
    int count = 1;
    int pushes = 5;
    std::string layout = "spread";
    std::string out;
  };
  auto o = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand(
      "learn",
      "Learn an object by pushing it (§3.5): a segmentation episode in a simulated scene; the "
      "confirmed points after each push are the views of the model, written as MODELDIR/"
      "view_NN.ply and model.json");
  sub->add_option("--seed", o->seed, "Scene seed")->capture_default_str();
  sub->add_option("--objects", o->objects,
                  "Object set folder (format of ../shared/assets/ycb/README.md); default: the "
                  "built-in procedural set");
  sub->add_option("--count", o->count, "Number of objects in the scene (1: the object alone)")
      ->check(CLI::Range(1, 30))
      ->capture_default_str();
  sub->add_option("--pushes", o->pushes, "Pushes to execute (1..20)")
      ->check(CLI::Range(1, 20))
      ->capture_default_str();
  sub->add_option("--layout", o->layout, "heap (touching, stacked) or spread (apart, upright)")
      ->check(CLI::IsMember({"heap", "spread"}))
      ->capture_default_str();
  sub->add_option("--out", o->out, "Model directory to write")->required();
  return [o]() {
    sim::SceneConfig scene;
    scene.seed = o->seed;
    scene.objects_dir = o->objects;
    scene.count = o->count;
    scene.layout = sim::parseLayout(o->layout);
    if (std::string e = scene.validate(); !e.empty()) NUDGE_FAIL(e);
    ensureWritableDir(o->out);
    robot::EpisodeConfig config;
    config.num_pushes = o->pushes;
    progress("learn", "building scene " + std::to_string(o->seed));
    const eval::SimEpisode sim_episode =
        eval::runSimEpisode(scene, config, [&](const robot::PushRecord& r) {
          char line[600];
          std::snprintf(line, sizeof line, "push %d of %d (%.1f s): %s", r.index + 1, o->pushes,
                        r.seconds, r.update.message.c_str());
          progress("learn", line);
        });
    const ObjectModel model = robot::objectModelFromEpisode(
        sim_episode.episode, "learned by pushing, scene seed " + std::to_string(o->seed));
    NUDGE_CHECK(!model.views.empty(), "learn: nothing was segmented in scene ", o->seed, " (",
                sim_episode.episode.message, ")");
    writeObjectModel(o->out, model);
    std::printf("learn seed %llu: %zu views (%s); wrote %s\n",
                static_cast<unsigned long long>(o->seed), model.views.size(),
                sim_episode.episode.message.c_str(), o->out.c_str());
    return 0;
  };
}

Run registerRecognize(CLI::App& app) {
  struct Options {
    std::string model;
    std::string frame;
    std::string out;
    double threshold_mm = LocalizerConfig{}.accept_max_error_m * 1e3;
    int views = 0;
  };
  auto o = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand(
      "recognize",
      "Recognize and localize a learned object (§3.5) in a frame directory: colour-histogram "
      "windows, colour ICP starts in each, best match over the model's views; prints found or "
      "not, pose and error; with --out writes recognition.json and overlay.png");
  sub->add_option("--model", o->model, "Model directory (nudge learn --out)")->required();
  sub->add_option("--frame", o->frame, "Frame directory (color.png, depth.png, camera.json)")
      ->required();
  sub->add_option("--out", o->out, "Output directory for recognition.json and overlay.png");
  sub->add_option("--threshold-mm", o->threshold_mm, "Accept a match with at most this error [mm]")
      ->check(CLI::Range(0.0, 1000.0))
      ->capture_default_str();
  sub->add_option("--views", o->views, "Use the first N views (0 = all)")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  return [o]() {
    const ObjectModel model = readObjectModel(o->model);
    const RgbdFrame frame = loadFrame(o->frame);
    if (!o->out.empty()) ensureWritableDir(o->out);
    LocalizerConfig config;
    config.accept_max_error_m = o->threshold_mm * 1e-3;
    std::vector<int> views;
    for (int k = 0; k < static_cast<int>(model.views.size()) && (o->views == 0 || k < o->views);
         ++k)
      views.push_back(k);
    const LocalizationScene scene(frame, config);
    const LocalizationResult r = localize(model, scene, config, views);
    if (!o->out.empty()) {
      Json per_view = Json::array();
      for (const ViewMatch& m : r.views)
        per_view.push_back({{"view", m.view},
                            {"aligned", m.aligned},
                            {"error_m", m.error_m},
                            {"visible_fraction", m.visible_fraction},
                            {"X_W_V", poseJson(m.X_W_V)},
                            {"message", m.message}});
      writeJsonFile(std::filesystem::path(o->out) / "recognition.json",
                    Json{{"found", r.found},
                         {"best_view", r.best_view},
                         {"error_m", r.error_m},
                         {"threshold_m", config.accept_max_error_m},
                         {"X_W_M", poseJson(r.X_W_M)},
                         {"X_W_V", poseJson(r.X_W_V)},
                         {"views", per_view},
                         {"message", r.message}});
      writePng(std::filesystem::path(o->out) / "overlay.png", drawRecognition(frame, model, r));
    }
    const Eigen::Vector3d t = r.X_W_M.translation();
    std::printf("%s: error %.2f mm, view %d, position %.3f %.3f %.3f m, rotation %.1f deg\n",
                r.found ? "found" : "not found", r.error_m * 1e3, r.best_view, t.x(), t.y(), t.z(),
                rotationAngleDeg(r.X_W_M.linear()));
    return 0;
  };
}

Run registerEvalRecognition(CLI::App& eval) {
  struct Options {
    std::string objects;
    std::string json;
    std::uint64_t seed = 1;
    int pushes = 5;
    int positives = 5;
    int negatives = 5;
    int clutter = 4;
    std::vector<std::string> ids;
    std::string layout = "spread";
  };
  auto o = std::make_shared<Options>();
  CLI::App* sub = eval.add_subcommand(
      "recognition",
      "Object learning (§6.1.3): per object a model learned by pushing, localized in scenes with "
      "and without it; F1 over the error threshold for 1..5 pushes and 1..5 views (Fig. 6.6, "
      "6.7)");
  sub->add_option("--objects", o->objects,
                  "Object set folder (format of ../shared/assets/ycb/README.md); required in "
                  "effect: the procedural set changes with every scene");
  sub->add_option("--ids", o->ids, "Evaluate only these object ids (default: all of the set)");
  sub->add_option("--seed", o->seed, "Seed of the first learning scene")->capture_default_str();
  sub->add_option("--pushes", o->pushes, "Pushes per learning episode")
      ->check(CLI::Range(1, 20))
      ->capture_default_str();
  sub->add_option("--positives", o->positives, "Test scenes with the object")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  sub->add_option("--negatives", o->negatives, "Test scenes without it")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  sub->add_option("--clutter", o->clutter, "Other objects per test scene")
      ->check(CLI::Range(0, 30))
      ->capture_default_str();
  sub->add_option("--layout", o->layout,
                  "Test scenes: spread (upright, apart) or heap (objects may lie on any face)")
      ->check(CLI::IsMember({"heap", "spread"}))
      ->capture_default_str();
  sub->add_option("--json", o->json, "Write the figures to this file")->required();
  return [o]() {
    eval::RecognitionEvalConfig config;
    config.test_layout = sim::parseLayout(o->layout);
    config.objects_dir = o->objects;
    config.object_ids = o->ids;
    config.seed = o->seed;
    config.pushes = o->pushes;
    config.positive_scenes = o->positives;
    config.negative_scenes = o->negatives;
    config.clutter = o->clutter;
    if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL(e);
    ensureWritableDir(std::filesystem::absolute(std::filesystem::path(o->json)).parent_path());
    const eval::RecognitionEvalResult r = eval::evaluateRecognition(
        config, [](const std::string& m) { progress("eval recognition", m); });
    eval::writeRecognitionEvalJson(r, config, o->json);
    std::ostringstream line;
    line << "recognition over " << r.objects.size() << " objects: F1 best per views";
    for (const auto& c : r.views) {
      char b[64];
      std::snprintf(b, sizeof b, " %d:%.3f@%.2fmm", c.n, c.f1_best, c.threshold_m * 1e3);
      line << b;
    }
    line << "; per pushes";
    for (const auto& c : r.pushes) {
      char b[64];
      std::snprintf(b, sizeof b, " %d:%.3f@%.2fmm", c.n, c.f1_best, c.threshold_m * 1e3);
      line << b;
    }
    std::printf("%s; %.0f ms per view; wrote %s\n", line.str().c_str(), r.localization_ms_mean,
                o->json.c_str());
    return 0;
  };
}

}  // namespace nudge::cli
