#pragma once
// The MJCF text of a scene (internal to the sim layer): table, room, lights, head cameras,
// the floating hand and the objects. Pure text generation, no MuJoCo dependency, so it can be
// inspected with `nudge scene --mjcf`.

#include <filesystem>
#include <string>
#include <vector>

#include "nudge/robot/hand_geometry.hpp"
#include "nudge/sim/object_set.hpp"
#include "nudge/sim/world.hpp"

namespace nudge::sim {

struct MjcfInputs {
  std::vector<ObjectAsset> objects;
  Environment env;
  robot::HandGeometry hand;
  std::filesystem::path table_texture, wall_texture, floor_texture;  ///< absolute PNG paths
  double fovy_deg = 45.0;       ///< head camera vertical field of view (fx = fy = 579.4 px)
  double stereo_baseline_m = 0.09;
};

/// Body name of scene object k (0-based): "obj<k>".
std::string objectBodyName(int k);

/// The complete MJCF document.
std::string buildSceneMjcf(const MjcfInputs& in);

}  // namespace nudge::sim
