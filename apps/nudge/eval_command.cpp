// nudge eval <what>: the evaluations of thesis ch. 6 on simulated scenes. Each evaluation is a
// nested subcommand added by one function below; `eval` runs whichever was selected.

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "command.hpp"
#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"
#include "nudge/eval/hypotheses_eval.hpp"
#include "nudge/eval/segmentation_eval.hpp"
#include "nudge/eval/shape_eval.hpp"

namespace nudge::cli {

Run registerEvalCollision(CLI::App& eval);  // collision_eval_command.cpp
Run registerEvalRecognition(CLI::App& eval);  // recognition_command.cpp
Run registerEvalGrasp(CLI::App& eval);        // grasp_command.cpp
Run registerEvalPipeline(CLI::App& eval);     // demo_command.cpp

namespace {

namespace fs = std::filesystem;

/// The options every evaluation shares (docs/architecture.md, CLI contract).
struct SceneOptions {
  int scenes = 20;
  std::uint64_t seed = 1;
  std::string objects;
  int count = 8;
  std::string json;
};

void addSceneOptions(CLI::App* sub, SceneOptions& o) {
  sub->add_option("--scenes", o.scenes, "Number of scenes (seeds SEED .. SEED+N-1)")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  sub->add_option("--seed", o.seed, "Seed of the first scene")->capture_default_str();
  sub->add_option("--objects", o.objects,
                  "Object set folder (format of ../shared/assets/ycb/README.md); default: the "
                  "built-in procedural set");
  sub->add_option("--count", o.count, "Objects per scene (all of the set if it is smaller)")
      ->check(CLI::Range(1, 30))
      ->capture_default_str();
  sub->add_option("--json", o.json, "Write the figures (means and per_scene) to this file")
      ->required();
}

/// Fails early (before minutes of scenes) if the JSON file cannot be written.
void checkJsonTarget(const std::string& json) {
  const fs::path parent = fs::absolute(fs::path(json)).parent_path();
  ensureWritableDir(parent);
}

Run registerEvalHypotheses(CLI::App& eval) {
  auto o = std::make_shared<SceneOptions>();
  CLI::App* sub = eval.add_subcommand(
      "hypotheses",
      "Initial object hypotheses (§3.1) on simulated heaps: object recall (visible objects with "
      ">= 1000 px that some hypothesis lies >= 80 % on), hypotheses per scene, ms per frame");
  addSceneOptions(sub, *o);
  auto layout = std::make_shared<std::string>("heap");
  auto depth = std::make_shared<std::string>("rgbd");
  sub->add_option("--layout", *layout, "heap (touching, stacked) or spread (apart, upright)")
      ->check(CLI::IsMember({"heap", "spread"}))
      ->capture_default_str();
  sub->add_option("--depth", *depth, "rgbd (structured-light-like noise) or stereo (SGBM)")
      ->check(CLI::IsMember({"rgbd", "stereo"}))
      ->capture_default_str();
  return [o, layout, depth]() {
    eval::HypothesesEvalConfig config;
    config.scenes = o->scenes;
    config.seed = o->seed;
    config.objects_dir = o->objects;
    config.count = o->count;
    config.layout = sim::parseLayout(*layout);
    config.depth = sim::parseDepthMode(*depth);
    if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL(e);
    checkJsonTarget(o->json);
    const eval::HypothesesEvalResult result =
        eval::evaluateHypotheses(config, [](int k, int n, const eval::SceneHypothesesResult& s) {
          char line[200];
          std::snprintf(line, sizeof line,
                        "scene %d of %d (seed %llu): recall %.2f (%d of %d objects), %d "
                        "hypotheses, %.0f ms",
                        k + 1, n, static_cast<unsigned long long>(s.seed), s.object_recall,
                        s.objects_found, s.objects_visible, s.hypotheses, s.ms);
          progress("eval hypotheses", line);
        });
    eval::writeHypothesesEvalJson(result, config, o->json);
    std::printf(
        "object recall %.3f, %.1f hypotheses/scene, %.1f ms/frame (max %.1f) over %zu "
        "scenes; wrote %s\n",
        result.object_recall_mean, result.hypotheses_mean, result.ms_mean, result.ms_max,
        result.per_scene.size(), o->json.c_str());
    return 0;
  };
}

Run registerEvalSegmentation(CLI::App& eval) {
  auto o = std::make_shared<SceneOptions>();
  CLI::App* sub = eval.add_subcommand(
      "segmentation",
      "Segmentation by pushing (§6.1.1) and the LCCP baseline (§6.1.2) on simulated heaps: "
      "projected confirmed points vs the ground-truth mask, F1 after k = 1..pushes, threshold "
      "sweep, OCID-style boundary F");
  addSceneOptions(sub, *o);
  auto pushes = std::make_shared<int>(5);
  auto depth = std::make_shared<std::string>("rgbd");
  auto layout = std::make_shared<std::string>("heap");
  auto no_lccp = std::make_shared<bool>(false);
  sub->add_option("--pushes", *pushes, "Pushes per scene (1..20)")
      ->check(CLI::Range(1, 20))
      ->capture_default_str();
  sub->add_option("--depth", *depth, "rgbd (structured-light-like noise) or stereo (SGBM)")
      ->check(CLI::IsMember({"rgbd", "stereo"}))
      ->capture_default_str();
  sub->add_option("--layout", *layout, "heap (touching, stacked) or spread (apart, upright)")
      ->check(CLI::IsMember({"heap", "spread"}))
      ->capture_default_str();
  sub->add_flag("--no-lccp", *no_lccp, "Skip the LCCP baseline");
  auto backward_rounds =
      std::make_shared<int>(SegmenterConfig{}.backward_verification_rounds);
  sub->add_option("--backward-rounds", *backward_rounds,
                  "Rounds per push in which candidates the push shows moving with the object are "
                  "confirmed at once (0 = the thesis: every candidate waits for the next push)")
      ->check(CLI::Range(0, 10))
      ->capture_default_str();
  return [o, pushes, depth, layout, no_lccp, backward_rounds]() {
    eval::SegmentationEvalConfig config;
    config.scenes = o->scenes;
    config.seed = o->seed;
    config.objects_dir = o->objects;
    config.count = o->count;
    config.pushes = *pushes;
    config.depth = sim::parseDepthMode(*depth);
    config.layout = sim::parseLayout(*layout);
    config.run_lccp = !*no_lccp;
    config.episode.segmenter.backward_verification_rounds = *backward_rounds;
    if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL(e);
    checkJsonTarget(o->json);
    progress("eval segmentation", std::to_string(config.scenes) + " scenes from seed " +
                                      std::to_string(config.seed) + ", " +
                                      std::to_string(config.pushes) + " pushes each");
    const int ti = 9;  // progress shows F1 at threshold 0.5; the JSON has the sweep
    const eval::SegmentationEvalResult r = eval::evaluateSegmentation(
        config, [&](int k, int n, const eval::SceneSegmentationResult& s) {
          std::string f1;
          for (const auto& sweep : s.overlap) {
            char b[16];
            std::snprintf(b, sizeof b, " %.2f", sweep[ti].f1);
            f1 += b;
          }
          char lccp[32] = "skipped";
          if (!s.lccp_overlap.empty()) std::snprintf(lccp, sizeof lccp, "%.2f", s.lccp_overlap[ti].f1);
          char line[400];
          std::snprintf(line, sizeof line,
                        "scene %d of %d (seed %llu): F1 at 0.5 after k pushes:%s; LCCP %s; %s",
                        k + 1, n, static_cast<unsigned long long>(s.seed), f1.c_str(), lccp,
                        s.message.c_str());
          progress("eval segmentation", line);
        });
    eval::writeSegmentationEvalJson(r, config, o->json);
    std::string line;
    for (std::size_t p = 0; p < r.pushes.size(); ++p) {
      char b[64];
      std::snprintf(b, sizeof b, "%s%zu: %.3f +- %.3f", p == 0 ? "" : ", ", p + 1,
                    r.pushes[p].f1_mean, r.pushes[p].f1_std);
      line += b;
    }
    char lccp[64] = "skipped";
    if (config.run_lccp) std::snprintf(lccp, sizeof lccp, "%.3f +- %.3f", r.lccp.f1_mean, r.lccp.f1_std);
    std::printf("F1 after k pushes (threshold %.2f) %s; LCCP %s; perception %.0f ms "
                "per push (max %.0f) over %zu scenes; wrote %s\n",
                r.thresholds[static_cast<std::size_t>(r.threshold_index)], line.c_str(), lccp,
                r.perception_ms_mean, r.perception_ms_max, r.per_scene.size(), o->json.c_str());
    return 0;
  };
}


Run registerEvalShape(CLI::App& eval) {
  auto o = std::make_shared<SceneOptions>();
  o->scenes = 10;
  CLI::App* sub = eval.add_subcommand(
      "shape",
      "Symmetry-based shape completion (§6.2) against the true meshes: per object a single view "
      "(ground-truth mask, or the segmentation after --pushes pushes), mean nearest-neighbour "
      "distances both ways after the 24-start ICP and unaligned, silhouette IoU and ZNCC, ms per "
      "step, the multi-view gain and a sampling-density sweep (Fig. 6.8)");
  addSceneOptions(sub, *o);
  auto input = std::make_shared<std::string>("gt-mask");
  auto pushes = std::make_shared<int>(3);
  auto depth = std::make_shared<std::string>("rgbd");
  auto positions = std::make_shared<int>(20);
  auto orientations = std::make_shared<int>(10);
  auto no_sweep = std::make_shared<bool>(false);
  auto no_multi = std::make_shared<bool>(false);
  auto ids = std::make_shared<std::vector<std::string>>();
  auto out_dir = std::make_shared<std::string>();
  sub->add_option("--input", *input,
                  "gt-mask (every object of the set, upright beside 2 others, its ground-truth "
                  "pixels) or segmentation (--scenes heaps of --count, segmented by pushing)")
      ->check(CLI::IsMember({"gt-mask", "segmentation"}))
      ->capture_default_str();
  sub->add_option("--ids", *ids, "gt-mask: only these object ids (default: the whole set)")
      ->delimiter(',');
  sub->add_option("--pushes", *pushes, "segmentation: pushes per scene (1..20)")
      ->check(CLI::Range(1, 20))
      ->capture_default_str();
  sub->add_option("--depth", *depth, "rgbd (structured-light-like noise) or stereo (SGBM)")
      ->check(CLI::IsMember({"rgbd", "stereo"}))
      ->capture_default_str();
  sub->add_option("--positions", *positions, "Symmetry plane positions per support plane")
      ->check(CLI::Range(1, 200))
      ->capture_default_str();
  sub->add_option("--orientations", *orientations, "Orientations per position")
      ->check(CLI::Range(1, 200))
      ->capture_default_str();
  sub->add_flag("--no-sweep", *no_sweep, "Skip the sampling-density sweep");
  sub->add_flag("--no-multi-view", *no_multi, "Skip the multi-view completion");
  sub->add_option("--out", *out_dir,
                  "Also write per object completed.ply, steps.png and views.png (true shape in "
                  "grey) into this folder");
  return [o, input, pushes, depth, positions, orientations, no_sweep, no_multi, ids, out_dir]() {
    eval::ShapeEvalConfig config;
    config.input = eval::parseShapeInput(*input);
    config.scenes = o->scenes;
    config.seed = o->seed;
    config.objects_dir = o->objects;
    config.count = o->count;
    config.pushes = *pushes;
    config.depth = sim::parseDepthMode(*depth);
    config.object_ids = *ids;
    config.completion.num_positions = *positions;
    config.completion.num_orientations = *orientations;
    config.multi_view = !*no_multi;
    config.output_dir = *out_dir;
    if (!out_dir->empty()) ensureWritableDir(*out_dir);
    if (*no_sweep) config.sweep.clear();
    if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL(e);
    checkJsonTarget(o->json);
    progress("eval shape", std::string("input ") + *input + ", seed " + std::to_string(config.seed));
    const eval::ShapeEvalResult r =
        eval::evaluateShapes(config, [](int k, int n, const eval::ObjectShapeResult& s) {
          char line[400];
          if (s.single.completed)
            std::snprintf(line, sizeof line,
                          "%d of %d %s (seed %llu): %.1f / %.1f mm, IoU %.2f, %.0f ms%s",
                          k + 1, n, s.id.c_str(), static_cast<unsigned long long>(s.seed),
                          s.single.aligned.completed_to_model_mm,
                          s.single.aligned.model_to_completed_mm, s.single.aligned.iou,
                          s.single.ms.total, s.multi.completed ? "" : "");
          else
            std::snprintf(line, sizeof line, "%d of %d %s (seed %llu): not completed: %s", k + 1,
                          n, s.id.c_str(), static_cast<unsigned long long>(s.seed),
                          s.message.c_str());
          progress("eval shape", line);
        });
    eval::writeShapeEvalJson(o->json, config, r);
    std::printf(
        "shape (%s): %d of %d completed; completed->model %.1f mm, model->completed %.1f mm "
        "(worst object %.1f mm), IoU %.3f, ZNCC %.3f, %.1f ms per object; multi-view (%d): %.1f "
        "/ %.1f mm, IoU %.3f; wrote %s\n",
        *input == "gt-mask" ? "gt-mask" : "segmentation", r.single.objects, r.attempted,
        r.single.completed_to_model_mm, r.single.model_to_completed_mm, r.single.max_distance_mm,
        r.single.iou, r.single.zncc, r.single.ms.total, r.multi.objects,
        r.multi.completed_to_model_mm, r.multi.model_to_completed_mm, r.multi.iou,
        o->json.c_str());
    return 0;
  };
}

}  // namespace

Run registerEval(CLI::App& app) {
  CLI::App* eval = app.add_subcommand("eval", "Evaluations on simulated scenes: nudge eval <what>");
  eval->require_subcommand(1);
  // One entry per evaluation; add new ones here.
  std::vector<std::pair<CLI::App*, Run>> runs;
  for (Run (*add)(CLI::App&) : {registerEvalHypotheses, registerEvalSegmentation, registerEvalShape,
                                 registerEvalCollision, registerEvalRecognition, registerEvalGrasp,
                                 registerEvalPipeline}) {
    Run run = add(*eval);
    runs.emplace_back(eval->get_subcommands({}).back(), std::move(run));
  }
  return [runs]() {
    for (const auto& [sub, run] : runs) {
      if (sub->parsed()) return run();
    }
    return 2;
  };
}

}  // namespace nudge::cli
