#pragma once
// The collision monitor of the grasp approach (thesis ch. 5, Fig. 5.1): fed every camera frame
// of a move together with proprioception, it runs the whole chain of §5.1 on it —
//   hand tracking (§5.1.1, collision::HandTracker, model filled from robot::HandGeometry),
//   optical flow between this frame and the previous one (§5.1.2, run concurrently with the
//   tracker on a second thread, as the thesis does: "concurrently with the hand localization"),
//   the window in front of the hand along its current motion and the X-means test (§5.1.3,
//   collision::detectCollision, which also handles the ego-motion of the moving head cameras),
//   fused with the wrist force and the colliding jaw (§5.2.1) —
// and returns per frame whether the hand collided, which sensor said so and what each stage took.
//
// Choices where the thesis is silent:
// - The hand's motion direction comes from successive *believed* poses (proprioception): they
//   move smoothly along the commanded line, while the tracked pose jitters by ~1 mm per frame
//   (hand_tracker.hpp), as much as the hand moves per frame at 3 cm/s. The calibration error is
//   an offset in the hand frame (believed = true * E, sim/sim_robot.hpp), so a translation of the
//   believed pose is the same translation of the true one. While the hand stands still (the last
//   motion is shorter than min_motion_m) the last direction is kept; before any motion it is the
//   approach axis z of the tracked G (a grasp approach moves along it).
// - The hand point is the tracked hand's leading point along that direction (the farthest
//   fingertip pad face), and its image direction the projection of a step of look_ahead_m along
//   it; the window's side is the object's image size
//   (collisionWindowSidePx with object_extent_m at the hand's depth, §5.1.3 footnote 2).
// - The ignore mask is the union of the tracked hand masks of the previous and the current
//   frame: flow vectors sit at the previous frame's pixels, and the hand moved in between.
// - The detector's photometric confirmation gets the two colour frames the flow was computed
//   between (collision_detector.hpp).
// - The detector's hand-coupled test (collision_detector.hpp: the hand's shadow moves with the
//   hand beside it) needs a history: the monitor keeps the places that moved with the hand of
//   the last coupled_memory_checks checks and how many checks the hand has been moving, and
//   clears both on reset() and on a frame restart. nudge eval collision --trials 25 --seed 1
//   (DIS): false positives 0.44 -> 0.18 of the approaches, detection rates unchanged (2/5/10 mm
//   0.84/0.80/0.80, 0/45/70/90 deg 0.80/0.88/0.84/0.64), all 10 light pushes that F/T missed
//   still caught by vision; --trials 10 --seed 200: every figure as before (false positives
//   0.05 there already); tuned on seeds 100-111 (0.625 -> 0.29, pushes 5 of 5 caught, measured
//   before the coupled_min_hand_motion_sigma guard).
//   The remaining false positives are along-edge flow errors while the head reverses and a few
//   shadow onsets; the misses (seeds 3, 4: the moved object holds most of the few textured
//   vectors, so the ego-motion fit follows it and sigma_r grows with the displacement, 0.8 / 1.8
//   / 4.2 px at 2 / 5 / 10 mm; seeds 8, 15: 20-26 window vectors, nothing distinct) are
//   untouched by it.
// - The detector's kinematic ego-motion (collision_detector.hpp, the default) gets what the
//   robot knows of its head: the previous and the current frame's camera poses (RgbdFrame::
//   X_WC, proprioception of the head joints; never the simulator's truth) as X_C1C0, the
//   previous frame's depth (the flow vectors sit at its pixels) and the intrinsics. A frame
//   without a pose (pose_known false) or depth leaves them out and the detector falls back to
//   its image-only model. nudge eval collision --trials 25 --seed 1 (DIS), image-only
//   quadratic fit to all vectors -> kinematic prediction: 2/5/10 mm 0.84/0.80/0.80 ->
//   0.88/0.88/0.88, 0/45/70/90 deg 0.80/0.88/0.84/0.64 -> 0.84/0.92/0.92/0.68, false
//   positives 0.18 -> 0.18; --trials 10 --seed 200: 0.80/0.80/0.70 -> 0.80/0.80/0.80,
//   0.80/0.80/0.80/0.50 -> 0.80/0.90/0.90/0.50, 0.05 -> 0.05. Most of that gain comes from
//   fitting outside the window, not from the kinematics: the quadratic fit outside the window
//   measures 0.88/0.88/0.88, 0.84/0.92/0.88/0.68, 0.18 on seed 1 and 0.80/0.80/0.80,
//   0.80/0.80/0.80/0.50, 0.05 on seed 200; the kinematics add 3 detections over both (at 45
//   and 70 deg) and no false positive (see the README).
// - Bad input never throws: a frame of another size than the previous one restarts the monitor
//   (the frame becomes the new previous frame), an unreadable frame is skipped; both are
//   reported in the status, and the F/T test still runs on every call.
//
// Robot layer: sees only frames (with intrinsics and camera pose) and proprioception.

#include <Eigen/Geometry>
#include <memory>
#include <string>

#include "nudge/collision/collision_detector.hpp"
#include "nudge/collision/hand_tracker.hpp"
#include "nudge/collision/optical_flow.hpp"
#include "nudge/core/rgbd_frame.hpp"
#include "nudge/robot/hand_geometry.hpp"
#include "nudge/robot/robot.hpp"

namespace nudge::robot {

/// The tracker's hand model from the robot's CAD of its hand (same names, same frame G). The
/// wrist cylinder, which HandGeometry does not describe, keeps HandModel's default (12 mm, as
/// the simulator draws it).
collision::HandModel toHandModel(const HandGeometry& geometry);

/// Options of CollisionMonitor.
struct CollisionMonitorConfig {
  /// Hand tracker (§5.1.1); its `hand` is overwritten by toHandModel() of the monitor's geometry.
  collision::HandTrackerConfig tracker;
  /// Optical flow (§5.1.2): DIS by default (optical_flow.hpp: leaves time for tracking at
  /// 30 frames/s).
  collision::FlowConfig flow;
  /// The §5.1.3 test and the F/T threshold.
  collision::CollisionConfig detector;
  /// Largest extent of the object being approached [m]: sets the window side (§5.1.3, footnote
  /// 2). 12 cm: the larger objects a 10 cm gripper grasps (YCB boxes, mugs). With 8 cm a
  /// procedural object of ~10 cm moved by 5 mm beside the hand had only 36 % of its moving
  /// vectors in the window (test scene), below the 0.5 of §5.1.3. The default for an unknown
  /// object: the grasp executor sets the extent of the object's points, nudge eval collision
  /// that of the approached object (setObjectExtent), which took 2/5/10 mm from 0.88 to
  /// 1.00/1.00/0.96 (seeds 1-25): the misses were boxes and bowls of 15-21 cm with only
  /// 20-45 % of their moving vectors in a 12 cm window.
  double object_extent_m = 0.12;
  /// The window centre is sought this far ahead of the grasp centre along the hand's motion [m]
  /// before projection (the image direction handed to detectCollision). 3 cm: the fingertip
  /// pads reach 1.4 cm beyond G's origin and the object they meet lies just beyond.
  double look_ahead_m = 0.03;
  /// A believed displacement between two frames shorter than this [m] gives no direction (the
  /// last one is kept). 0.5 mm: 1/6 of the step of a 10 cm/s move at 30 frames/s, above
  /// proprioceptive noise.
  double min_motion_m = 0.0005;
  /// Use the tracked hand pose (true) or only the believed one (false: no tracking, no hand mask
  /// beyond the believed model's projection; for comparison and when the hand is out of view).
  bool track_hand = true;
  /// Compute the optical flow on a second thread while the tracker runs (§5.1.2).
  bool concurrent_flow = true;
  /// The places that moved with the hand (CollisionResult::hand_coupled_offsets_px) of this
  /// many previous checks are handed to the detector's hand-coupled test; 0 turns it off.
  /// 8 checks (0.27 s at 30 frames/s): the hand's shadow keeps its place relative to the hand
  /// over an approach, so a short memory suffices, and marks older than a stop of the hand
  /// are gone before it moves again.
  int coupled_memory_checks = 8;
  /// Start the optical flow from the head's motion (collision::predictedEgoFlowField of the
  /// previous depth and the frames' camera poses; OpticalFlow::compute's initial flow) when
  /// both frames carry their poses: DIS then tries, at every patch, where a still surface would
  /// have gone. In a head turn of 15-25 px per frame DIS from scratch misjudged whole regions by
  /// 10-15 % (2-3 px on 14), enough to pass the detector's tests. Measured alone (nudge eval
  /// collision, seeds 1-25): false positives unchanged (0.00 procedural, 0.08 YCB), over two
  /// frames YCB 0.02 -> 0.00; every detection figure unchanged.
  bool flow_from_ego_motion = true;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// What the monitor could do with a frame.
enum class MonitorStatus {
  kOk,             ///< flow and test ran (detection.vision_status says whether vision decided)
  kFirstFrame,     ///< no previous frame yet (or after a restart): only F/T tested
  kFrameRestart,   ///< the frame's size differs from the previous one: restarted, only F/T
  kBadFrame,       ///< the frame is unusable (see message): skipped, only F/T tested
  kHandNotInView,  ///< the hand or the window lies outside the image: only F/T decided
};
const char* toString(MonitorStatus status);

/// Wall-clock time of each stage of one update() [ms].
struct MonitorTimings {
  double tracker_ms = 0;  ///< hand tracking
  double flow_ms = 0;     ///< optical flow (concurrent with the tracker by default)
  double detect_ms = 0;   ///< window, clustering and decision
  double total_ms = 0;    ///< the whole update
};

/// Outcome of CollisionMonitor::update().
struct MonitorResult {
  MonitorStatus status = MonitorStatus::kFirstFrame;
  bool collision = false;  ///< vision or F/T fired on this frame
  collision::CollisionSource source = collision::CollisionSource::kNone;
  /// The jaw that collided (§5.2.1): 0 thumb, 1 finger, -1 unknown (no vision collision).
  int colliding_jaw = -1;
  double wrist_force_n = 0;  ///< magnitude of the tared wrist force
  /// Tracker outcome; tracked pose X_WG (the prediction from the believed pose when not tracked).
  collision::HandTrackStatus tracker_status = collision::HandTrackStatus::kBadFrame;
  Eigen::Isometry3d X_WG = Eigen::Isometry3d::Identity();
  /// Hand motion direction used for the window (unit, in W).
  Eigen::Vector3d motion_dir_W = Eigen::Vector3d::UnitZ();
  /// The §5.1.3 test's details (window, clusters, ego-motion, jaw distances).
  collision::CollisionResult detection;
  /// What the §5.1.3 test was given on this frame (flow, validity and hand masks, hand point,
  /// its image motion, window side): cv::Mat headers sharing the monitor's buffers, no copy.
  /// For display and for replaying detectCollision() with other options; empty flow unless the
  /// test ran (kOk, kHandNotInView).
  collision::CollisionInput detector_input;
  MonitorTimings ms;
  std::string message;  ///< one line: status, decision, key numbers
};

/// The per-frame collision check of a grasp approach (header comment). Stateful: keeps the
/// previous frame, its hand mask and the tracker. Not thread-safe.
class CollisionMonitor {
 public:
  /// Throws nudge::Error if `config` (or the hand model made from `hand`) is invalid.
  explicit CollisionMonitor(const HandGeometry& hand, const CollisionMonitorConfig& config = {});
  ~CollisionMonitor();
  CollisionMonitor(CollisionMonitor&&) noexcept;
  CollisionMonitor& operator=(CollisionMonitor&&) noexcept;

  /// Forgets the previous frame and the motion direction, restarts the tracker on the next frame.
  void reset();

  /// Checks one frame taken at the time of `proprio` (believed hand pose, jaw width, tared
  /// wrench). Never throws for a bad frame (reported in the status); throws nudge::Error for a
  /// non-finite believed pose or width.
  MonitorResult update(const RgbdFrame& frame, const Proprioception& proprio);

  /// Sets the largest extent of the object being approached [m] (CollisionMonitorConfig::
  /// object_extent_m: the window's size) from the next update on, e.g. when the monitor moves on
  /// to another object. Throws nudge::Error unless finite and > 0.
  void setObjectExtent(double extent_m);

  const CollisionMonitorConfig& config() const;  ///< the options in use

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace nudge::robot
