#pragma once
// What a simulated scene is made of. Everything random in a scene is drawn from `seed`, so the
// same config gives the same scene, the same renders and the same physics.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace nudge::sim {

enum class Layout { kHeap, kSpread };
enum class DepthMode { kRgbd, kStereo };

struct SceneConfig {
  std::uint64_t seed = 1;
  /// Object set folder (../shared/assets/ycb format); empty = the built-in procedural set.
  std::filesystem::path objects_dir;
  int count = 8;                  ///< objects in the scene (all of the set if it is smaller)
  /// If non-empty: exactly these object ids of the set, in this order (count is ignored).
  std::vector<std::string> object_ids;
  Layout layout = Layout::kHeap;  ///< heap: dropped onto each other; spread: apart, upright
  DepthMode depth = DepthMode::kRgbd;
  /// Hand calibration error: believed = true pose composed with this offset (§5: imprecise
  /// kinematics). Per episode, in a direction drawn from the seed. 0 allowed.
  double calibration_error_m = 0.01;
  double calibration_error_deg = 3.0;
  /// If non-zero, the calibration error's directions are drawn from this seed instead, and the
  /// rest of the scene stays that of `seed` (the grasp evaluation repeats an attempt on the same
  /// scene with another error).
  std::uint64_t calibration_seed = 0;
  /// Drop the objects into the layout and let them settle (off: they stay parked off-table, for
  /// tests that only check that a set compiles).
  bool build_layout = true;
  /// Colour and depth sensor noise on (off only for tests that need ideal renders).
  bool sensor_noise = true;
  /// Heap centre distance from the head camera is drawn in this range [m] (issue: 55–80 cm).
  double camera_distance_min_m = 0.65;
  double camera_distance_max_m = 0.80;

  /// Empty if valid, otherwise the field, value and constraint at fault.
  std::string validate() const;
};

Layout parseLayout(const std::string& s);
DepthMode parseDepthMode(const std::string& s);
const char* toString(Layout layout);
const char* toString(DepthMode mode);

}  // namespace nudge::sim
