// nudge scene: build one simulated scene and write its frame directory.

#include <chrono>
#include <iostream>

#include "command.hpp"
#include "nudge/core/check.hpp"
#include "nudge/sim/scene_writer.hpp"
#include "nudge/sim/world.hpp"

namespace nudge::cli {

Run registerScene(CLI::App& app) {
  struct Options {
    std::uint64_t seed = 1;
    std::string objects;
    int count = 8;
    std::string layout = "heap";
    std::string depth = "rgbd";
    std::string out;
    double calib_m = 0.01, calib_deg = 3.0;
  };
  auto o = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand(
      "scene", "Build a simulated scene (table, heap of objects, hand, head cameras) and write "
               "color.png, depth.png, instances.png, camera.json and scene.json");
  sub->add_option("--seed", o->seed, "Scene seed: the same seed gives the same scene")
      ->capture_default_str();
  sub->add_option("--objects", o->objects,
                  "Object set folder (format of ../shared/assets/ycb/README.md); default: the "
                  "built-in procedural set");
  sub->add_option("--count", o->count, "Number of objects (1..30)")->capture_default_str();
  sub->add_option("--layout", o->layout, "heap (touching, stacked) or spread (apart, upright)")
      ->check(CLI::IsMember({"heap", "spread"}))
      ->capture_default_str();
  sub->add_option("--depth", o->depth, "rgbd (structured-light-like noise) or stereo (SGBM)")
      ->check(CLI::IsMember({"rgbd", "stereo"}))
      ->capture_default_str();
  sub->add_option("--calibration-error-m", o->calib_m, "Hand calibration error, translation [m]")
      ->capture_default_str();
  sub->add_option("--calibration-error-deg", o->calib_deg, "Hand calibration error, rotation [deg]")
      ->capture_default_str();
  sub->add_option("--out", o->out, "Output directory")->required();
  return [o]() {
    sim::SceneConfig config;
    config.seed = o->seed;
    config.objects_dir = o->objects;
    config.count = o->count;
    config.layout = sim::parseLayout(o->layout);
    config.depth = sim::parseDepthMode(o->depth);
    config.calibration_error_m = o->calib_m;
    config.calibration_error_deg = o->calib_deg;
    if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL(e);
    progress("scene", "building seed " + std::to_string(o->seed) + " (" + o->layout + ", " +
                          std::to_string(o->count) + " objects)");
    auto world = sim::World::create(config);
    const auto& s = world->settleReport();
    progress("scene", "settled after " + std::to_string(s.drops) + " drops (" +
                          std::to_string(s.redrops) + " repeated), " +
                          std::to_string(world->time()) + " s simulated");
    sim::writeSceneDir(*world, o->out);
    progress("scene", "wrote " + o->out);
    std::cout << "scene " << o->seed << ": " << world->objects().size() << " objects, "
              << s.removed.size() << " removed, written to " << o->out << "\n";
    return 0;
  };
}

}  // namespace nudge::cli
