#pragma once
// Evaluation of the reactive grasp correction (thesis §6.3.2, Fig. 6.10) in the simulated world.
// Ground truth is read here only.
//
// Protocol. 5 known, free-standing objects at 5 poses each (trial t = pose * objects + object
// uses the spread scene of seed + t with that object alone). As in the thesis the objects are
// known: the grasp is planned (grasp/grasp_planner.hpp) on the object's model — an area-uniform
// sample of its mesh with face normals, placed at its true pose — against the scene the head
// camera sees (the object's pixels removed) and the table plane. The robot then executes it with
// robot::executeGrasp and the chosen reaction strategy, the collision monitor on every frame.
//   forced (default): the hand's calibration error is forced_calibration_error_m /
//     forced_calibration_error_deg in a direction drawn per attempt (SceneConfig::calibration_seed,
//     the scene otherwise unchanged). An attempt whose first approach meets no collision is set
//     aside and the trial repeated with the next direction (§6.3.2: "grasp attempts that were
//     immediately successful were ignored and repeated"), up to max_attempts; so every counted
//     trial needed at least one correction. success_after[k] is the share of counted trials that
//     lifted the object after at most k corrections.
//   realistic: the scene's own calibration error (SceneConfig defaults: 1 cm, 3 deg), no attempt
//     set aside; first_try_success (lifted without a correction) and final_success (lifted within
//     max_corrections).
// A trial succeeds when the object (truth) rose by at least half of the lift and the jaws still
// hold it (the robot's own test: their opening stays above GraspExecutorConfig::min_held_width_m).

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "nudge/grasp/grasp_planner.hpp"
#include "nudge/robot/grasp_executor.hpp"

namespace nudge::eval {

/// What the grasp is planned on.
enum class GraspModel {
  kKnown,      ///< the object's mesh sample at its true pose (§6.3.2: known objects)
  kCompleted,  ///< the symmetry completion (ch. 4) of its pixels in the head camera's frame
};
const char* toString(GraspModel model);  ///< "known" or "completed"

/// Options of evaluateGrasp().
struct GraspEvalConfig {
  std::filesystem::path objects_dir;  ///< empty = the built-in procedural set (one per scene)
  /// The known objects; empty = the defaults (header of grasp_eval.cpp) of a YCB-format set, or
  /// the scene's own procedural object. Each must exist in the set.
  std::vector<std::string> object_ids;
  std::uint64_t seed = 1;  ///< trial t uses scene seed + t
  int poses = 5;           ///< poses per object (§6.3.2: 5)
  int objects = 5;         ///< objects (§6.3.2: 5); with object_ids, their count
  robot::ReactionStrategy strategy = robot::ReactionStrategy::kRotate;
  bool realistic = false;  ///< see the header comment
  /// Forced mode's calibration error: 2 cm and 4 deg put the fingertips ~2 cm off, twice the
  /// planner's 1 cm clearance, so that most approaches touch the object.
  double forced_calibration_error_m = 0.02;
  double forced_calibration_error_deg = 4.0;
  /// Forced mode: attempts per trial until one collides (set-aside attempts are reported).
  int max_attempts = 6;
  /// Points of the known model's sample.
  int model_points = 4000;
  /// kCompleted: the object's ground-truth mask (the segmentation's stand-in, as `eval shape
  /// --input gt-mask`) at this pixel stride is completed by symmetry (default config).
  GraspModel model = GraspModel::kKnown;
  int mask_stride = 2;
  grasp::GraspPlannerConfig planner;
  robot::GraspExecutorConfig executor;
  robot::CollisionMonitorConfig monitor;
  std::string validate() const;  ///< empty if valid, else the field at fault
};

/// One collision of an attempt.
struct GraspCollisionRecord {
  std::string source;  ///< "vision", "ft" or "both"
  int jaw = -1;        ///< the jaw the reaction used (0 thumb, 1 finger)
  bool jaw_from_vision = false;
  /// Truth: the jaw whose (true) fingertip pad was nearer to the object's model at its initial
  /// pose when the hand stopped.
  int true_jaw = -1;
  double true_jaw_distance_m = 0;   ///< that pad's centre to the nearest model point
  double other_jaw_distance_m = 0;  ///< the other pad's
  double wrist_force_n = 0;
};

/// One attempt: plan and execute once.
struct GraspAttempt {
  std::uint64_t calibration_seed = 0;
  bool planned = false;
  int model_points = 0;  ///< points the grasp was planned on
  std::string plan_message;
  double plan_ms = 0;
  double grasp_score = 0, grasp_width_m = 0, grasp_tilt_deg = 0;
  robot::GraspExecutionResult::Outcome outcome = robot::GraspExecutionResult::Outcome::kGaveUp;
  int collisions = 0;
  int corrections = 0;
  int vision_collisions = 0, ft_collisions = 0;  ///< by the source that fired
  std::vector<GraspCollisionRecord> collision_records;
  int ignored_far = 0;  ///< visual collisions ignored before contact was possible
  int unconfirmed = 0;  ///< visual detections not confirmed by the next frame(s)
  bool lifted = false;  ///< truth: its lowest point rose by >= lift/2, and held
  double object_rise_m = 0;  ///< truth: how far its lowest point (GroundTruthObject::lowest_z_W) rose
  bool object_left_table = false;
  double seconds = 0;
  std::string message;
};

/// One trial (the counted attempt, and those set aside before it).
struct GraspTrial {
  int trial = 0;
  std::uint64_t seed = 0;
  std::string object_id;
  std::vector<GraspAttempt> attempts;  ///< set-aside attempts first, the counted one last
  bool counted = false;  ///< forced: an attempt collided; realistic: planned
  /// The counted attempt (the last one) when counted.
  const GraspAttempt& last() const { return attempts.back(); }
};

/// Outcome of evaluateGrasp().
struct GraspEvalResult {
  robot::ReactionStrategy strategy = robot::ReactionStrategy::kRotate;
  bool realistic = false;
  int trials = 0;                     ///< counted trials
  std::vector<double> success_after;  ///< k = 1..5: lifted after <= k corrections
  double first_try_success = 0;       ///< attempts lifted without a correction / all attempts
  double final_success = 0;           ///< counted trials lifted (<= max_corrections)
  int set_aside = 0;                  ///< forced: attempts without a collision
  int not_planned = 0;                ///< trials without a grasp plan
  int never_collided = 0;             ///< forced: trials whose attempts all went without collision
  double seconds = 0;
  std::vector<GraspTrial> per_trial;
};

/// Progress callback: (trial, of, one line).
using GraspEvalProgress = std::function<void(int, int, const std::string&)>;

/// Runs the evaluation (header comment). Throws nudge::Error for an invalid config, an object
/// set that cannot be read or an object id not in it.
GraspEvalResult evaluateGrasp(const GraspEvalConfig& config, const GraspEvalProgress& progress = {});

/// Writes the JSON (keys strategy, trials, success_after {"1".."5"}, first_try_success,
/// final_success, set_aside, not_planned, never_collided, per_trial).
void writeGraspEvalJson(const GraspEvalResult& result, const GraspEvalConfig& config,
                        const std::filesystem::path& file);

}  // namespace nudge::eval
