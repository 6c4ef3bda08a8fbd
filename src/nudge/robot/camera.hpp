#pragma once
// The abstract camera of the robot layer: everything perception may see of the world.
// The simulator implements it (sim/sim_camera.hpp); a real robot implements it with its driver.

#include "nudge/core/rgbd_frame.hpp"

namespace nudge::robot {

class Camera {
 public:
  virtual ~Camera() = default;
  /// Captures one RGB-D frame with intrinsics and the current camera pose X_WC.
  virtual RgbdFrame capture() = 0;
  /// The intrinsics of the frames `capture` returns.
  virtual CameraModel model() const = 0;
};

}  // namespace nudge::robot
