#include "nudge/sim/scene_config.hpp"

#include <cmath>
#include <sstream>

#include "nudge/core/check.hpp"

namespace nudge::sim {

std::string SceneConfig::validate() const {
  std::ostringstream os;
  if (count < 1 || count > 30) {
    os << "count " << count << " must be in 1..30 (a table holds no more)";
  } else if (!(calibration_error_m >= 0 && calibration_error_m <= 0.1)) {
    os << "calibration_error_m " << calibration_error_m << " must be in [0, 0.1]";
  } else if (!(calibration_error_deg >= 0 && calibration_error_deg <= 30)) {
    os << "calibration_error_deg " << calibration_error_deg << " must be in [0, 30]";
  } else if (!(camera_distance_min_m >= 0.4 && camera_distance_min_m <= camera_distance_max_m &&
               camera_distance_max_m <= 1.2)) {
    os << "camera distance range [" << camera_distance_min_m << ", " << camera_distance_max_m
       << "] must lie within [0.4, 1.2] m";
  }
  return os.str();
}

Layout parseLayout(const std::string& s) {
  if (s == "heap") return Layout::kHeap;
  if (s == "spread") return Layout::kSpread;
  NUDGE_FAIL("layout '", s, "' is not one of heap, spread");
}

DepthMode parseDepthMode(const std::string& s) {
  if (s == "rgbd") return DepthMode::kRgbd;
  if (s == "stereo") return DepthMode::kStereo;
  NUDGE_FAIL("depth mode '", s, "' is not one of rgbd, stereo");
}

const char* toString(Layout layout) { return layout == Layout::kHeap ? "heap" : "spread"; }
const char* toString(DepthMode mode) { return mode == DepthMode::kRgbd ? "rgbd" : "stereo"; }

}  // namespace nudge::sim
