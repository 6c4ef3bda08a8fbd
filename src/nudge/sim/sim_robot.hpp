#pragma once
// The simulator behind the robot layer's two interfaces. A real robot replaces exactly these two
// classes. SimRobot reports the *believed* hand pose (true pose composed with the world's
// calibration error) and interprets commanded poses as believed poses, like real kinematics.

#include "nudge/robot/camera.hpp"
#include "nudge/robot/robot.hpp"

namespace nudge::sim {

class World;

class SimCamera final : public robot::Camera {
 public:
  explicit SimCamera(World& world) : world_(world) {}
  RgbdFrame capture() override;
  CameraModel model() const override;

 private:
  World& world_;
};

class SimRobot final : public robot::Robot {
 public:
  explicit SimRobot(World& world);

  robot::Proprioception sense() override;
  robot::MoveResult moveLinear(const robot::LinearMove& move, const robot::MoveObserver& observer,
                               double observer_period_s) override;
  double setGripper(double width_m) override;
  double maxGripperWidth() const override;
  robot::MoveResult park() override;
  Eigen::Isometry3d parkingPose() const override;
  void setHead(double pan_rad, double tilt_rad) override;
  void lookAt(const Eigen::Vector3d& p_W) override;
  void wait(double seconds) override;

 private:
  Eigen::Isometry3d believedHandPose() const;
  World& world_;
  Eigen::Vector3d force_tare_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d torque_tare_ = Eigen::Vector3d::Zero();
};

}  // namespace nudge::sim
