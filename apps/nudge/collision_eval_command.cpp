// nudge eval collision: the sensitivity, direction, false-positive, light-push and speed figures of
// the visual collision detection (thesis §6.3.1) with the whole CollisionMonitor chain in the
// simulated world (eval/collision_eval.hpp). Registered in eval_command.cpp's list.

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "command.hpp"
#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"
#include "nudge/eval/collision_eval.hpp"

namespace nudge::cli {

/// Adds `nudge eval collision` to `eval` and returns its callback.
Run registerEvalCollision(CLI::App& eval) {
  struct Options {
    int trials = 25;
    std::uint64_t seed = 1;
    std::string objects;
    std::string json;
    std::string flow = "dis";
    std::string window = "object";
    double photometric = collision::CollisionConfig{}.min_photometric_support;
    int depth_confirm = collision::CollisionConfig{}.depth_confirm_min_pixels;
  };
  auto o = std::make_shared<Options>();
  CLI::App* sub = eval.add_subcommand(
      "collision",
      "Visual collision detection (§6.3.1) with hand tracking, optical flow, X-means and F/T: "
      "detection rate for 2/5/10 mm displacements beside the hand (Table 6.3) and for 5 mm at "
      "0/45/70/90 deg to the image plane (Table 6.4), false positives of approaches stopping "
      "short with the head moving, light pushes missed by F/T, frames/s");
  sub->add_option("--trials", o->trials, "Trials (scenes SEED .. SEED+N-1) per displacement/angle")
      ->check(CLI::Range(1, 10000))
      ->capture_default_str();
  sub->add_option("--seed", o->seed, "Seed of the first scene")->capture_default_str();
  sub->add_option("--objects", o->objects,
                  "Object set folder (format of ../shared/assets/ycb/README.md); default: the "
                  "built-in procedural set");
  sub->add_option("--flow", o->flow, "Optical flow: dis or farneback (the thesis's)")
      ->check(CLI::IsMember({"dis", "farneback"}))
      ->capture_default_str();
  sub->add_option("--window", o->window,
                  "Window in front of the hand: sized for each approached object's largest "
                  "extent (object), or for a 12 cm object always (fixed)")
      ->check(CLI::IsMember({"object", "fixed"}))
      ->capture_default_str();
  sub->add_option("--photometric-support", o->photometric,
                  "Share by which a motion's flow must explain the image change better than the "
                  "ego-motion (0 = test off)")
      ->check(CLI::Range(0.0, 0.99))
      ->capture_default_str();
  sub->add_option("--depth-confirm", o->depth_confirm,
                  "Patch pixels whose depth must follow a motion's flow better than the "
                  "ego-motion, where the depth is valid (0 = test off)")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  sub->add_option("--json", o->json, "Write the figures and per-trial detail to this file")->required();
  return [o]() {
    eval::CollisionEvalConfig config;
    config.trials = o->trials;
    config.seed = o->seed;
    config.objects_dir = o->objects;
    config.monitor.flow.method =
        o->flow == "dis" ? collision::FlowMethod::kDis : collision::FlowMethod::kFarneback;
    config.window_from_object = o->window == "object";
    config.monitor.detector.min_photometric_support = o->photometric;
    config.monitor.detector.depth_confirm_min_pixels = o->depth_confirm;
    if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL(e);
    ensureWritableDir(std::filesystem::absolute(std::filesystem::path(o->json)).parent_path());
    const eval::CollisionEvalResult r = eval::evaluateCollision(
        config, [](int k, int n, const std::string& line) {
          progress("eval collision", "trial " + std::to_string(k + 1) + " of " + std::to_string(n) + ": " + line);
        });
    eval::writeCollisionEvalJson(r, config, o->json);
    std::string disp, ang;
    for (const auto& [mm, rate] : r.displacement_rate) disp += " " + std::to_string(static_cast<int>(mm)) + "mm " + std::to_string(rate).substr(0, 4);
    for (const auto& [deg, rate] : r.angle_rate) ang += " " + std::to_string(static_cast<int>(deg)) + "deg " + std::to_string(rate).substr(0, 4);
    std::printf("detection:%s; angle:%s; false positives %.3f, %.3f confirmed over %d frames "
                "(%d of %zu approaches touched an object); F/T missed %d of %d pushes, vision "
                "caught %d; %.1f frames/s; wrote %s\n",
                disp.c_str(), ang.c_str(), r.false_positive_rate, r.false_positive_rate_confirmed,
                config.confirm_frames, r.approaches_with_contact, r.approaches.size(), r.ft_missed,
                r.pushes,
                r.ft_missed_caught_by_vision, r.fps, o->json.c_str());
    return 0;
  };
}

}  // namespace nudge::cli
