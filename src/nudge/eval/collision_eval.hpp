#pragma once
// Evaluation of the visual collision detection (thesis §6.3.1) with the whole chain of
// robot::CollisionMonitor (hand tracking, optical flow, X-means, F/T) in the simulated world.
// Ground truth is read here only. Per trial k a scene with seed + k (spread layout) and, in it:
// (a) sensitivity (Table 6.3): the hand approaches an object sideways and stops with its facing
//     fingertip pad 1-2 cm from it; the object is then moved by 2, 5 and 10 mm
//     (World::setObjectPose) between two frames, away from the hand horizontally; detection rate;
// (b) direction (Table 6.4): 5 mm at 0, 45, 70, 90 deg to the image plane (90 = along the line of
//     sight, towards the camera so that the object does not sink into the table);
// (c) false positives: approaches_per_trial approaches towards an object that stop 1-3 cm short,
//     the head panning and tilting during the approach; every frame checked; the rate of
//     approaches with any detection before the hand touched an object (truth: a palm that
//     brushes a tall object makes a real contact, counted in approaches_with_contact);
// (d) light pushes: the hand pushes the object 3 cm on; among the pushes in which the wrist force
//     stayed below the F/T threshold although the object moved (the F/T sensor alone misses
//     them), how many vision caught;
// (e) frames per second of the chain (CollisionMonitor::update, without rendering).

#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "nudge/core/rng.hpp"
#include "nudge/robot/collision_monitor.hpp"
#include "nudge/sim/sim_robot.hpp"
#include "nudge/sim/world.hpp"

namespace nudge::eval {

/// Sees every frame the monitor checked during evaluateCollision() with its result: `phase` is
/// "settle" (the approach before (a)/(b)), "displacement" (the scored frame of (a)/(b)),
/// "false_positive" ((c)) or "push" ((d)); `seed` the trial's scene. For dumping and inspecting
/// single events (the flow and masks are in MonitorResult::detector_input).
using CollisionEvalFrameObserver =
    std::function<void(const std::string& phase, std::uint64_t seed, const RgbdFrame& frame,
                       const robot::MonitorResult& result)>;

/// Options of evaluateCollision().
struct CollisionEvalConfig {
  std::filesystem::path objects_dir;  ///< empty = the built-in procedural set
  std::uint64_t seed = 1;             ///< trial k uses the scene of seed + k
  /// Trials per displacement and per angle (§6.3.1: 25), one scene each.
  int trials = 25;
  int count = 3;  ///< objects per scene (spread apart, so the hand meets only one)
  std::vector<double> displacements_mm{2.0, 5.0, 10.0};  ///< Table 6.3
  std::vector<double> angles_deg{0.0, 45.0, 70.0, 90.0};  ///< Table 6.4
  double angle_displacement_mm = 5.0;                    ///< Table 6.4's distance
  /// Gap between the facing fingertip pad and the object's bounding box [m]: "next to" (issue).
  double gap_min_m = 0.01;
  double gap_max_m = 0.02;
  /// Jaw opening drawn in this range [m]: the pregrasp widths of a 10 cm gripper.
  double width_min_m = 0.04;
  double width_max_m = 0.07;
  /// The last part of the approach before (a)/(b) [m] and its speed: gives the tracker frames to
  /// converge and the monitor the hand's motion direction. 4 cm at 5 cm/s = 24 frames.
  double settle_approach_m = 0.04;
  double approach_speed_m_per_s = 0.05;
  /// (c): approaches per trial (2 x 25 = §6.3.1-sized 50), their length [m] and final gap [m].
  int approaches_per_trial = 2;
  double fp_approach_m = 0.08;
  double fp_gap_min_m = 0.01;
  double fp_gap_max_m = 0.03;
  /// (c): head pan / tilt amplitude [rad] of the head motion during an approach: the head turns
  /// to +-amplitude (0.8 rad/s, World) and back, 1.5-3 deg per frame.
  double head_pan_rad = 0.08;
  double head_tilt_rad = 0.05;
  /// (d): pushes per trial and how far the hand moves beyond first contact [m].
  int pushes_per_trial = 1;
  double push_beyond_contact_m = 0.03;
  /// (d): the object counts as pushed when it moved more than this [m].
  double pushed_min_m = 0.005;
  /// (c): an approach has touched an object once the hand is in contact with one
  /// (World::objectsTouchingHand) or any object has moved this far since it began (truth) [m];
  /// detections from then on are not false (1 mm: above settling jitter, below the 2 mm that
  /// Table 6.3 detects).
  double contact_moved_m = 0.001;
  /// (c): the false-positive rate is also given for detections confirmed over this many
  /// consecutive frames, the rule by which the grasp executor reacts to vision alone
  /// (robot::GraspExecutorConfig::vision_confirm_frames).
  int confirm_frames = 2;
  double frame_period_s = 1.0 / 30.0;  ///< monitor rate during moves (30 frames/s)
  bool run_sensitivity = true, run_angle = true, run_false_positives = true, run_pushes = true;
  robot::CollisionMonitorConfig monitor;
  /// Size the monitor's window for each approach from the approached object's largest extent
  /// (of its bounding box, axis-aligned in W), as the grasp executor does from the object's
  /// points (§5.1.3 footnote 2: "the size of the object in the image can be estimated from its
  /// maximal extent"); false = monitor.object_extent_m for every object.
  bool window_from_object = true;
  CollisionEvalFrameObserver frame_observer;  ///< empty = none
  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// The hand placed beside an object (the setup of (a), (b), (d) and the tests).
struct HandBesideObject {
  int instance = 0;                                  ///< the object (instance id)
  Eigen::Vector3d side_W = Eigen::Vector3d::UnitX();  ///< horizontal unit vector object -> hand
  double gap_m = 0;                                  ///< facing pad to the object's box
  double width_m = 0;                                ///< jaw opening
  int facing_jaw = 0;                                ///< the jaw next to the object (truth)
  Eigen::Isometry3d X_WO = Eigen::Isometry3d::Identity();  ///< object pose after the approach
  std::string object_id;
};

/// Teleports the hand beside object `instance` (fingers down, closing axis horizontal and
/// perpendicular to the camera's view, `approach_m` further out than `gap_m`), points the head
/// at the gap, lets it settle, then moves the hand in by `approach_m` at `speed` feeding every
/// frame to `monitor` (which is reset first). Returns the setup; `results` receives the
/// monitor's results of the approach (may be null). Throws nudge::Error if the object is unknown.
HandBesideObject approachBeside(sim::World& world, sim::SimRobot& robot,
                                robot::CollisionMonitor& monitor, int instance, double gap_m,
                                double width_m, int facing_jaw, double approach_m,
                                double speed_m_per_s, double frame_period_s,
                                std::vector<robot::MonitorResult>* results = nullptr);

/// Moves the object of `setup` by `d_W` from setup.X_WO between two frames and returns the
/// monitor's result on the second; then puts it back and feeds two frames (so the next call
/// starts from the rest pose).
robot::MonitorResult displaceAndCheck(sim::World& world, sim::SimRobot& robot,
                                      robot::CollisionMonitor& monitor,
                                      const HandBesideObject& setup, const Eigen::Vector3d& d_W,
                                      RgbdFrame* displaced_frame = nullptr);

/// One displacement trial.
struct DisplacementTrial {
  int trial = 0;
  std::uint64_t seed = 0;
  std::string object_id;
  std::string kind;  ///< "displacement" or "angle"
  double value = 0;  ///< mm or deg
  bool detected = false;
  bool jaw_correct = false;
  int facing_jaw = 0, colliding_jaw = -1;
  std::string status;  ///< monitor status
  std::string message;
};

/// One false-positive approach or one push.
struct MotionTrial {
  int trial = 0;
  std::uint64_t seed = 0;
  std::string object_id;
  int frames = 0;
  int vision_frames = 0;    ///< frames with a vision detection
  int ft_frames = 0;        ///< frames with an F/T detection
  bool any_detection = false;
  // pushes only:
  double object_moved_m = 0;  ///< truth: how far the object moved (approaches: any object)
  double peak_force_n = 0;
  bool ft_missed = false;     ///< pushed, F/T never above its threshold
  bool vision_caught = false; ///< vision fired after the object started moving
  /// approaches only: the hand touched an object or one moved by >= contact_moved_m; frames
  /// from then on are not counted in vision_frames / ft_frames.
  bool touched = false;
  int longest_vision_run = 0;  ///< approaches only: most consecutive vision frames (before contact)
  std::string message;
};

/// Outcome of evaluateCollision().
struct CollisionEvalResult {
  std::vector<std::pair<double, double>> displacement_rate;  ///< (mm, detection rate)
  std::vector<std::pair<double, double>> angle_rate;         ///< (deg, detection rate)
  double jaw_accuracy = 0;  ///< detected trials of (a) and (b) naming the facing jaw
  /// Approaches with a detection (vision or F/T) while no object had moved, of all approaches.
  double false_positive_rate = 0;
  int approaches_with_contact = 0;  ///< approaches that moved an object (MotionTrial::touched)
  /// ... with F/T or with vision on confirm_frames consecutive frames (the executor's reaction).
  double false_positive_rate_confirmed = 0;
  int ft_missed = 0;
  int ft_missed_caught_by_vision = 0;
  int pushes = 0;
  double fps = 0;  ///< frames / total time of CollisionMonitor::update
  double mean_ms_tracker = 0, mean_ms_flow = 0, mean_ms_detect = 0, mean_ms_total = 0;
  int frames = 0;
  std::vector<DisplacementTrial> displacement_trials;
  std::vector<MotionTrial> approaches, push_trials;
};

/// Progress callback: (trial k, of n, one-line summary).
using CollisionEvalProgress = std::function<void(int, int, const std::string&)>;

/// Runs the evaluation. Throws nudge::Error for an invalid config or object set.
CollisionEvalResult evaluateCollision(const CollisionEvalConfig& config,
                                      const CollisionEvalProgress& progress = {});

/// Writes the JSON summary (keys displacement, angle, false_positive_rate, ft_missed,
/// ft_missed_caught_by_vision, fps, trials, per-trial detail).
void writeCollisionEvalJson(const CollisionEvalResult& result, const CollisionEvalConfig& config,
                            const std::filesystem::path& file);

}  // namespace nudge::eval
