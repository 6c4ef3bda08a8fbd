#pragma once
// The simulated world: a table with a heap of objects, a floating two-jaw hand and a pan/tilt
// head with cameras, in MuJoCo 2.2.2 rendered headless through OSMesa. MuJoCo is included only in
// world.cpp and renderer.cpp. Perception never sees this class: it gets a robot::Robot and a
// robot::Camera (sim_robot.hpp); ground truth (objects(), renderInstances()) is for eval only.

#include <Eigen/Geometry>
#include <filesystem>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "nudge/core/camera_model.hpp"
#include "nudge/core/rgbd_frame.hpp"
#include "nudge/robot/hand_geometry.hpp"
#include "nudge/robot/robot.hpp"
#include "nudge/sim/object_set.hpp"
#include "nudge/sim/scene_config.hpp"

namespace nudge::sim {

/// Ground truth of one object in the scene (evaluation only).
struct GroundTruthObject {
  int instance = 0;               ///< value in the instance image (1..K)
  ObjectAsset asset;              ///< id, name, files
  Eigen::Isometry3d X_WO;         ///< true pose of the object frame (body pose)
  /// The lowest point of its simulated mesh in W [m]. How far an object rose in a grasp is
  /// measured by it: the frame's origin is wherever the scan put it (YCB's pitcher hangs from its
  /// rim turned 90 deg, its origin lower than before while the whole jug is in the air).
  double lowest_z_W = 0.0;
  bool on_table = true;           ///< false if it left the table
};

/// The randomized environment of a scene (drawn from the seed), reported in scene.json.
struct Environment {
  std::string table_texture;
  Eigen::Vector3d table_center_W{0.55, 0.0, 0.75};  ///< top surface centre [m]
  Eigen::Vector2d table_half_size_m{0.40, 0.60};
  Eigen::Vector3d heap_center_W{0.50, 0.0, 0.75};
  Eigen::Vector3d light_dir_W{0, 0, -1};
  double light_intensity = 0.7;
  Eigen::Vector3d head_W{0.0, 0.0, 1.25};  ///< pan/tilt joint centre [m]
  /// Believed hand parking pose: beside and behind the head, outside the camera's view,
  /// fingers pointing down.
  Eigen::Isometry3d hand_park_W = defaultParkingPose();

  static Eigen::Isometry3d defaultParkingPose() {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
    X.translation() = Eigen::Vector3d(0.05, -0.55, 1.05);
    return X;
  }
};

/// What `World::create` did to build the heap (reported in scene.json).
struct SettleReport {
  int drops = 0;        ///< drop attempts in total
  int redrops = 0;      ///< drops repeated because an object left the table or did not settle
  double sim_time_s = 0;
  double max_speed_m_per_s = 0;  ///< largest object speed at the end
  std::vector<std::string> removed;  ///< objects that never stayed on the table (left out)
};

class World {
 public:
  /// Builds the scene, drops the objects and lets them settle. Throws nudge::Error on bad
  /// config or assets, and on any MuJoCo load error or warning.
  static std::unique_ptr<World> create(const SceneConfig& config);
  ~World();
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  const SceneConfig& config() const;
  const Environment& environment() const;
  const SettleReport& settleReport() const;
  const robot::HandGeometry& handGeometry() const;

  // ---- time -----------------------------------------------------------------------------
  double time() const;
  double timestep() const;
  /// Advances the physics by n steps (hand and head controllers run every step). An object that
  /// falls off the table (its centre 10 cm below the top) is parked on the floor far behind the
  /// robot, out of view, as the heap's spare objects are: the floor is outside the task, and the
  /// fall onto it could make the simulation unstable. Its GroundTruthObject::on_table is false.
  void step(int n = 1);
  /// Steps until all objects are still (speed < 5 mm/s, angular < 0.05 rad/s) or max_s passes;
  /// returns true if they settled.
  bool settle(double max_s);

  // ---- sensors (what the robot's camera sees) --------------------------------------------
  CameraModel cameraModel() const;
  Eigen::Isometry3d cameraPose() const;  ///< X_WC of the (left) head camera, exact
  /// One frame as the sensor delivers it: noisy colour, rgbd or stereo depth.
  RgbdFrame captureFrame();
  /// Ideal colour (BGR) and depth [m] of the left (0) or right (1) camera, no noise.
  void renderIdeal(int camera, cv::Mat* color_bgr, cv::Mat* depth_m);

  // ---- ground truth (evaluation only) ----------------------------------------------------
  std::vector<GroundTruthObject> objects() const;
  /// 16-bit instance image of the left camera: 0 = background/robot, k = object k.
  cv::Mat renderInstances();
  /// True hand pose X_WG (believed = true * calibration error).
  Eigen::Isometry3d trueHandPose() const;
  /// The calibration error E: X_WG_believed = X_WG_true * E.
  Eigen::Isometry3d calibrationError() const;
  /// Moves an object to a pose (tests and evaluations that need a known displacement); a pose
  /// 10 cm or more below the table top parks it at the next step (step()).
  void setObjectPose(int instance, const Eigen::Isometry3d& X_WO);
  /// Instances of the objects in contact with any part of the hand now (truth, for
  /// evaluations), ascending, each once.
  std::vector<int> objectsTouchingHand() const;
  /// Number of MuJoCo warnings raised since the world was created (must stay 0).
  int warningCount() const;

  // ---- the robot (used by SimRobot; true-frame commands) ---------------------------------
  /// Sets the hand controller target (true frame) and jaw width target.
  void setHandTarget(const Eigen::Isometry3d& X_WG_true);
  void setGripperTarget(double width_m);
  double gripperWidth() const;
  /// Raw wrist force/torque in the world frame (not tared).
  void wristWrench(Eigen::Vector3d* force_W, Eigen::Vector3d* torque_W) const;
  /// Teleports the hand (for test setup only; SimRobot never calls this during an episode).
  void resetHand(const Eigen::Isometry3d& X_WG_true);
  /// Head pan/tilt targets; the head moves there at 0.8 rad/s (a humanoid head's pace).
  void setHeadTarget(double pan_rad, double tilt_rad);
  void headAngles(double* pan_rad, double* tilt_rad) const;
  /// Pan/tilt that point the optical axis at p_W.
  void lookAtAngles(const Eigen::Vector3d& p_W, double* pan_rad, double* tilt_rad) const;

  /// The generated MJCF (for debugging: `nudge scene --mjcf`).
  const std::string& mjcf() const;

 private:
  World();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace nudge::sim
