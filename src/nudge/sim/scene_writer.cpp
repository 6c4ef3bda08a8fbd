#include "nudge/sim/scene_writer.hpp"

#include <vector>

#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"
#include "nudge/core/frame_io.hpp"
#include "nudge/core/image_io.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/core/pose.hpp"
#include "nudge/sim/world.hpp"

namespace nudge::sim {
namespace fs = std::filesystem;

namespace {

Json vec3(const Eigen::Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }

Json sceneJson(World& world, const RgbdFrame& frame) {
  const SceneConfig& c = world.config();
  const Environment& e = world.environment();
  const SettleReport& s = world.settleReport();
  Json j;
  j["format"] = "nudge-scene-1";
  j["seed"] = c.seed;
  j["layout"] = toString(c.layout);
  j["depth"] = toString(c.depth);
  j["objects_dir"] = c.objects_dir.empty() ? "procedural" : fs::absolute(c.objects_dir).string();
  j["time_s"] = world.time();
  Json objects = Json::array();
  for (const GroundTruthObject& o : world.objects()) {
    Json jo;
    jo["instance"] = o.instance;
    jo["id"] = o.asset.id;
    jo["name"] = o.asset.name;
    jo["mass_kg"] = o.asset.mass_kg;
    jo["bbox_min"] = vec3(o.asset.bbox_min);
    jo["bbox_max"] = vec3(o.asset.bbox_max);
    jo["visual"] = o.asset.visual.string();
    jo["X_WO"] = toRowMajor(o.X_WO);
    jo["on_table"] = o.on_table;
    objects.push_back(jo);
  }
  j["objects"] = objects;
  j["environment"] = {{"table_texture", e.table_texture},
                      {"table_center_W", vec3(e.table_center_W)},
                      {"table_half_size_m", {e.table_half_size_m.x(), e.table_half_size_m.y()}},
                      {"heap_center_W", vec3(e.heap_center_W)},
                      {"light_dir_W", vec3(e.light_dir_W)},
                      {"light_intensity", e.light_intensity},
                      {"head_W", vec3(e.head_W)}};
  j["settle"] = {{"drops", s.drops},
                 {"redrops", s.redrops},
                 {"removed", s.removed}};
  const Eigen::Isometry3d X_true = world.trueHandPose();
  j["hand"] = {{"X_WG_true", toRowMajor(X_true)},
               {"X_WG_believed", toRowMajor(X_true * world.calibrationError())},
               {"calibration_error_m", c.calibration_error_m},
               {"calibration_error_deg", c.calibration_error_deg},
               {"calibration_seed", c.calibration_seed},
               {"gripper_width_m", world.gripperWidth()}};
  j["X_WC"] = toRowMajor(frame.X_WC);
  j["mujoco_warnings"] = world.warningCount();
  return j;
}

}  // namespace

void writeSceneDir(World& world, const fs::path& out) {
  const RgbdFrame frame = world.captureFrame();
  writeSceneDir(world, frame, out);
}

void writeSceneDir(World& world, const RgbdFrame& frame, const fs::path& out) {
  ensureWritableDir(out);
  const fs::path staging = out / ".staging";
  std::error_code ec;
  fs::remove_all(staging, ec);
  ensureWritableDir(staging);
  try {
    saveFrame(frame, staging);
    writePng(staging / "instances.png", world.renderInstances());
    writeJsonFile(staging / "scene.json", sceneJson(world, frame));
    // scene.json last: its presence marks a complete scene directory.
    for (const char* f : {"color.png", "depth.png", "camera.json", "instances.png", "scene.json"}) {
      fs::rename(staging / f, out / f, ec);
      NUDGE_CHECK(!ec, (out / f).string(), ": cannot write (", ec.message(), ")");
    }
  } catch (...) {
    fs::remove_all(staging, ec);
    throw;
  }
  fs::remove_all(staging, ec);
}

}  // namespace nudge::sim
