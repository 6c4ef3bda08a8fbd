#include "nudge/sim/sim_robot.hpp"

#include <algorithm>
#include <cmath>

#include "nudge/core/check.hpp"
#include "nudge/sim/world.hpp"

namespace nudge::sim {

RgbdFrame SimCamera::capture() { return world_.captureFrame(); }
CameraModel SimCamera::model() const { return world_.cameraModel(); }

SimRobot::SimRobot(World& world) : world_(world) {}

Eigen::Isometry3d SimRobot::believedHandPose() const {
  return world_.trueHandPose() * world_.calibrationError();
}

robot::Proprioception SimRobot::sense() {
  robot::Proprioception p;
  p.X_WG = believedHandPose();
  p.gripper_width_m = world_.gripperWidth();
  Eigen::Vector3d f, t;
  world_.wristWrench(&f, &t);
  p.wrench.force_W_N = f - force_tare_;
  p.wrench.torque_W_Nm = t - torque_tare_;
  world_.headAngles(&p.head_pan_rad, &p.head_tilt_rad);
  p.time_s = world_.time();
  return p;
}

robot::MoveResult SimRobot::moveLinear(const robot::LinearMove& move,
                                       const robot::MoveObserver& observer,
                                       double observer_period_s) {
  NUDGE_CHECK(move.speed_m_per_s > 0 && move.angular_speed_rad_per_s > 0,
              "LinearMove: speeds must be positive (", move.speed_m_per_s, " m/s, ",
              move.angular_speed_rad_per_s, " rad/s)");
  NUDGE_CHECK(move.X_WG_target.translation().allFinite(), "LinearMove: target is not finite");
  // Tare the wrist sensor while the hand is at rest, as a real F/T sensor is zeroed.
  world_.wristWrench(&force_tare_, &torque_tare_);

  const Eigen::Isometry3d start = believedHandPose();
  const Eigen::Vector3d p0 = start.translation(), p1 = move.X_WG_target.translation();
  const Eigen::Quaterniond q0(start.linear()), q1(move.X_WG_target.linear());
  const double dist = (p1 - p0).norm(), angle = q0.angularDistance(q1);
  // Trapezoidal profile: 0.15 s ramps keep the inertial force on the wrist sensor below 1 N.
  const double ramp_s = 0.15;
  const double cruise_s = std::max(dist / move.speed_m_per_s, angle / move.angular_speed_rad_per_s);
  const double total_s = cruise_s + ramp_s;
  auto progress = [&](double t) {
    if (total_s <= ramp_s + 1e-9) return std::min(1.0, t / std::max(total_s, 1e-9));
    // Velocity ramps linearly over ramp_s at both ends; s(t) is its integral, normalized.
    const double v = 1.0 / cruise_s;
    if (t <= 0) return 0.0;
    if (t < ramp_s) return 0.5 * v * t * t / ramp_s;
    if (t < total_s - ramp_s) return v * (t - 0.5 * ramp_s);
    if (t < total_s) return 1.0 - 0.5 * v * (total_s - t) * (total_s - t) / ramp_s;
    return 1.0;
  };

  robot::MoveResult result;
  const Eigen::Isometry3d E_inv = world_.calibrationError().inverse();
  const double dt = world_.timestep();
  const int observe_every = std::max(1, static_cast<int>(std::lround(observer_period_s / dt)));
  const double t_start = world_.time();
  int step = 0;
  // Settling time after the profile ends: the servo catches up with the last setpoint.
  const double settle_s = 0.25;
  while (true) {
    const double t = world_.time() - t_start;
    const double s = progress(t);
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = p0 + s * (p1 - p0);
    X.linear() = q0.slerp(s, q1).toRotationMatrix();
    world_.setHandTarget(X * E_inv);
    world_.step(1);
    ++step;
    const robot::Proprioception now = sense();
    const double force = now.wrench.force_W_N.norm();
    result.peak_force_N = std::max(result.peak_force_N, force);
    if (force > move.max_force_N) {
      // Stop where we are: hold the current pose.
      world_.setHandTarget(world_.trueHandPose());
      result.status = robot::MoveStatus::kContact;
      result.message = "wrist force " + std::to_string(force) + " N exceeded " +
                       std::to_string(move.max_force_N) + " N";
      break;
    }
    if (observer && step % observe_every == 0 && !observer(now)) {
      world_.setHandTarget(world_.trueHandPose());
      result.status = robot::MoveStatus::kStoppedByObserver;
      result.message = "stopped by the move observer";
      break;
    }
    if (t >= total_s) {
      const double err = (now.X_WG.translation() - p1).norm();
      if (err < 0.002 || t >= total_s + settle_s) {
        result.status = robot::MoveStatus::kReached;
        result.message = "reached (position error " + std::to_string(err * 1000) + " mm)";
        break;
      }
    }
    if (t > move.timeout_s) {
      result.status = robot::MoveStatus::kTimeout;
      result.message = "move timed out";
      break;
    }
  }
  result.end = sense();
  return result;
}

double SimRobot::setGripper(double width_m) {
  NUDGE_CHECK(std::isfinite(width_m), "setGripper: width is not finite");
  world_.setGripperTarget(width_m);
  // Jaws move until they reach the width or stop against an object (at most 1.5 s).
  double last = world_.gripperWidth();
  const double t0 = world_.time();
  while (world_.time() - t0 < 1.5) {
    world_.step(25);
    const double w = world_.gripperWidth();
    if (std::abs(w - width_m) < 5e-4 || (world_.time() - t0 > 0.2 && std::abs(w - last) < 5e-5)) break;
    last = w;
  }
  return world_.gripperWidth();
}

double SimRobot::maxGripperWidth() const { return world_.handGeometry().max_width_m; }

Eigen::Isometry3d SimRobot::parkingPose() const { return world_.environment().hand_park_W; }

robot::MoveResult SimRobot::park() {
  // Up first, then across: the hand never sweeps through the heap on its way out.
  const Eigen::Isometry3d now = believedHandPose();
  const Eigen::Isometry3d park_pose = parkingPose();
  robot::LinearMove up;
  up.X_WG_target = now;
  up.X_WG_target.translation().z() = std::max(now.translation().z(), park_pose.translation().z());
  up.speed_m_per_s = 0.25;
  // Even if the way up is blocked (kContact), the hand goes on across, above what it touched.
  moveLinear(up, {}, 1.0);
  robot::LinearMove across;
  across.X_WG_target = park_pose;
  across.speed_m_per_s = 0.3;
  return moveLinear(across, {}, 1.0);
}

void SimRobot::setHead(double pan_rad, double tilt_rad) { world_.setHeadTarget(pan_rad, tilt_rad); }

void SimRobot::lookAt(const Eigen::Vector3d& p_W) {
  double pan = 0, tilt = 0;
  world_.lookAtAngles(p_W, &pan, &tilt);
  world_.setHeadTarget(pan, tilt);
}

void SimRobot::wait(double seconds) {
  const int n = std::max(0, static_cast<int>(std::lround(seconds / world_.timestep())));
  world_.step(n);
}

}  // namespace nudge::sim
