// nudge eval grasp: the reactive grasp correction of thesis §6.3.2 (Fig. 6.10) — known objects at
// several poses, grasps planned on their models, executed with the collision monitor and one of
// the four reaction strategies (eval/grasp_eval.hpp). Registered in eval_command.cpp's list.

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "command.hpp"
#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"
#include "nudge/eval/grasp_eval.hpp"

namespace nudge::cli {

/// Adds `nudge eval grasp` to `eval` and returns its callback.
Run registerEvalGrasp(CLI::App& eval) {
  struct Options {
    std::string strategy = "rotate";
    int trials = 25;
    int objects = 5;
    std::uint64_t seed = 1;
    std::string objects_dir;
    bool realistic = false;
    std::string model = "known";
    int max_corrections = 5;
    int confirm = 2;
    std::string json;
  };
  auto o = std::make_shared<Options>();
  CLI::App* sub = eval.add_subcommand(
      "grasp",
      "Reactive grasp correction (§6.3.2, Fig. 6.10): known objects at several poses, grasps "
      "planned on their models and executed with the collision monitor; forced calibration error, "
      "attempts without a collision set aside; success after at most k = 1..5 corrections. "
      "--realistic: the default calibration error, first-try and final success");
  sub->add_option("--strategy", o->strategy,
                  "Reaction: random (baseline), translate, rotate, combined (§5.2.2) or tracked "
                  "(the calibration error measured by the hand tracker)")
      ->check(CLI::IsMember({"random", "translate", "rotate", "combined", "tracked"}))
      ->capture_default_str();
  sub->add_option("--trials", o->trials,
                  "Trials: objects x poses (rounded up to whole poses per object)")
      ->check(CLI::Range(1, 10000))
      ->capture_default_str();
  sub->add_option("--seed", o->seed, "Seed of the first scene (trial t: SEED + t)")->capture_default_str();
  sub->add_option("--objects", o->objects_dir,
                  "Object set folder (format of ../shared/assets/ycb/README.md; five known objects "
                  "of it); default: the built-in procedural set, one object per scene");
  sub->add_flag("--realistic", o->realistic,
                "No forcing: the default calibration error, every attempt counted");
  sub->add_option("--model", o->model,
                  "Plan on the known model (§6.3.2) or on the symmetry completion (ch. 4) of the "
                  "object's pixels in the camera frame")
      ->check(CLI::IsMember({"known", "completed"}))
      ->capture_default_str();
  sub->add_option("--max-corrections", o->max_corrections, "Corrections before giving up")
      ->check(CLI::Range(0, 50))
      ->capture_default_str();
  sub->add_option("--vision-confirm", o->confirm,
                  "Consecutive frames a visual collision must be reported in before the hand reacts")
      ->check(CLI::Range(1, 30))
      ->capture_default_str();
  sub->add_option("--json", o->json, "Write the figures and per-trial detail to this file")->required();
  return [o]() {
    eval::GraspEvalConfig config;
    config.strategy = robot::parseReactionStrategy(o->strategy);
    config.seed = o->seed;
    config.objects_dir = o->objects_dir;
    config.poses = (o->trials + config.objects - 1) / config.objects;
    if (o->trials < config.objects) {
      config.objects = o->trials;
      config.poses = 1;
    }
    config.realistic = o->realistic;
    config.model = o->model == "known" ? eval::GraspModel::kKnown : eval::GraspModel::kCompleted;
    config.executor.max_corrections = o->max_corrections;
    config.executor.vision_confirm_frames = o->confirm;
    if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL(e);
    ensureWritableDir(std::filesystem::absolute(std::filesystem::path(o->json)).parent_path());
    const eval::GraspEvalResult r = eval::evaluateGrasp(config, [](int k, int n, const std::string& line) {
      progress("eval grasp", "trial " + std::to_string(k + 1) + " of " + std::to_string(n) + ": " + line);
    });
    eval::writeGraspEvalJson(r, config, o->json);
    std::printf("%s (%s): %d trials; success after 1..5 corrections %.2f %.2f %.2f %.2f %.2f; "
                "first try %.2f, final %.2f; %d set aside, %d not planned, %d never collided; "
                "%.0f s; wrote %s\n",
                robot::toString(r.strategy), r.realistic ? "realistic" : "forced", r.trials,
                r.success_after[0], r.success_after[1], r.success_after[2], r.success_after[3],
                r.success_after[4], r.first_try_success, r.final_success, r.set_aside,
                r.not_planned, r.never_collided, r.seconds, o->json.c_str());
    return 0;
  };
}

}  // namespace nudge::cli
