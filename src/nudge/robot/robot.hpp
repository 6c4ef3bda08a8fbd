#pragma once
// The abstract robot of the robot layer: a hand (gripper G) with straight-line Cartesian moves,
// a wrist force/torque sensor, a two-jaw gripper and a pan/tilt head. Perception and behaviours
// see the hand only through proprioception, i.e. the *believed* pose, which on a real robot (and
// in the simulator) differs from the true one by the kinematic calibration error.

#include <Eigen/Geometry>
#include <functional>
#include <limits>
#include <string>

namespace nudge::robot {

/// Wrist force/torque in the world frame, with the hand's own weight tared at the start of a move.
/// Sign: the load the hand applies to what it touches (a hand pressing down on the table reads a
/// force along -z of W); the torque is about the sensor's origin at the wrist.
struct Wrench {
  Eigen::Vector3d force_W_N = Eigen::Vector3d::Zero();
  Eigen::Vector3d torque_W_Nm = Eigen::Vector3d::Zero();
};

/// What the robot senses about itself.
struct Proprioception {
  Eigen::Isometry3d X_WG = Eigen::Isometry3d::Identity();  ///< believed hand pose
  double gripper_width_m = 0.0;                             ///< measured jaw opening
  Wrench wrench;                                            ///< wrist F/T (tared)
  double head_pan_rad = 0.0;
  double head_tilt_rad = 0.0;
  double time_s = 0.0;
};

/// A straight-line Cartesian move of the hand to a (believed) target pose.
struct LinearMove {
  Eigen::Isometry3d X_WG_target = Eigen::Isometry3d::Identity();
  double speed_m_per_s = 0.10;         ///< translational speed along the line
  double angular_speed_rad_per_s = 1.0;  ///< rotational speed (the slower of the two sets time)
  /// Stop when the tared wrist force exceeds this [N]; infinity disables the check.
  double max_force_N = std::numeric_limits<double>::infinity();
  double timeout_s = 20.0;  ///< give up after this much time
};

enum class MoveStatus { kReached, kContact, kStoppedByObserver, kTimeout };

struct MoveResult {
  MoveStatus status = MoveStatus::kReached;
  Proprioception end;       ///< state where the move ended
  double peak_force_N = 0;  ///< largest tared wrist force during the move
  std::string message;      ///< why it stopped, for logs and reports
};

/// Called every `observer_period_s` of a move; return false to stop the hand (e.g. a visual
/// collision detector). It may capture camera frames.
using MoveObserver = std::function<bool(const Proprioception&)>;

class Robot {
 public:
  virtual ~Robot() = default;

  virtual Proprioception sense() = 0;

  /// Moves the hand along a straight line (position and slerped orientation) and blocks until the
  /// move ends. The wrist sensor is tared at the start of the move.
  virtual MoveResult moveLinear(const LinearMove& move, const MoveObserver& observer = {},
                                double observer_period_s = 1.0 / 30.0) = 0;

  /// Opens or closes the gripper to `width_m` (blocking; closing stops on contact).
  virtual double setGripper(double width_m) = 0;
  virtual double maxGripperWidth() const = 0;

  /// Moves the hand to its parking pose outside the camera's view.
  virtual MoveResult park() = 0;
  /// The parking pose (believed).
  virtual Eigen::Isometry3d parkingPose() const = 0;

  /// Head target; the head moves there at its own speed while the robot does other things.
  virtual void setHead(double pan_rad, double tilt_rad) = 0;
  /// Points the head's camera at p_W (sets pan and tilt).
  virtual void lookAt(const Eigen::Vector3d& p_W) = 0;
  /// Lets time pass without moving the hand (lets the scene and the head settle).
  virtual void wait(double seconds) = 0;
};

}  // namespace nudge::robot
