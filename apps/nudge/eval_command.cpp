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

namespace nudge::cli {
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
      ->capture_default_str();
  sub->add_option("--seed", o.seed, "Seed of the first scene")->capture_default_str();
  sub->add_option("--objects", o.objects,
                  "Object set folder (format of ../shared/assets/ycb/README.md); default: the "
                  "built-in procedural set");
  sub->add_option("--count", o.count, "Objects per scene (all of the set if it is smaller)")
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

}  // namespace

Run registerEval(CLI::App& app) {
  CLI::App* eval = app.add_subcommand("eval", "Evaluations on simulated scenes: nudge eval <what>");
  eval->require_subcommand(1);
  // One entry per evaluation; add new ones here.
  std::vector<std::pair<CLI::App*, Run>> runs;
  for (Run (*add)(CLI::App&) : {registerEvalHypotheses}) {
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
