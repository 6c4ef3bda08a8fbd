#pragma once
// Execution of a planned push (thesis §3.2.2) as a behaviour on the abstract robot::Robot: from
// the parking pose (hand outside the camera's view) in straight lines to above the start point,
// down to the start, along the push to the end, up, and back to the parking pose. A descent that
// the wrist force/torque sensor stops on a collision is retried a bit closer to the object; when
// the descent point comes so close to the object centre that the hand is probably above the
// object (or after too many retries), the hand is lowered until contact and slid over the object
// towards the end point instead (§3.2.2, Fig. 3.7). Uses only the believed hand pose and the
// tared wrist force: it runs unchanged on a real robot.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "nudge/robot/push_planner.hpp"
#include "nudge/robot/robot.hpp"

namespace nudge::robot {

/// Options of executePush() (§3.2.2). Speeds in m/s, forces in N (tared wrist force), lengths in m.
struct PushExecutorConfig {
  /// Transit between the parking pose and the points above start and end. 0.25 m/s is a
  /// humanoid arm's unhurried pace; the F/T limit below still protects these moves.
  double transit_speed_m_per_s = 0.25;
  /// Force limit of the transit moves: they pass above the scene and should touch nothing; 15 N
  /// stops a move that does before it topples the scene or strains the arm.
  double transit_max_force_N = 15.0;
  /// Lowering the hand to the start point: slow, so that a collision stops it within a few
  /// millimetres (at 6 cm/s the 2-ms control step moves 0.12 mm).
  double descent_speed_m_per_s = 0.06;
  /// A descent stops when the tared wrist force exceeds this (§3.2.2 collision detection). 4 N is
  /// above the < 1 N inertial force of the move ramps and below what tips a light box over.
  double descent_max_force_N = 4.0;
  /// A descent that stops within this height above its target reached the bottom (the support
  /// or the object's base), not an obstacle: the hand then pushes from where it stopped, raised by
  /// contact_lift_m. The planned pad bottom lies ~1 cm above the support, so the support stops
  /// the descent at most (z calibration error − 1 cm) above the target: 1 cm covers errors up to
  /// 2 cm, and stays below the 2 cm between the start height and the top of a 3-cm box, whose
  /// edge must count as an obstacle.
  double descent_contact_tolerance_m = 0.01;
  /// Lift after a contact at the bottom before moving on, so the pads do not drag on the table.
  double contact_lift_m = 0.005;
  /// Each retry lowers the hand this much closer to the object centre (§3.2.2 "a bit closer"):
  /// 2 cm, about half a fingertip-pad width plus the calibration error, clears the edge of the
  /// obstacle just hit in one or two steps.
  double retry_step_m = 0.02;
  /// After a descent collision, lower the hand with the fingers straight down for the remaining
  /// descents (PushPlannerConfig::push_tilt_rad set to 0). The tilted hand's palm reaches 7.4 cm
  /// behind the fingertip pads at ~10 cm height, straight down only 3.2 cm, so it fits between
  /// a tall obstacle and the object; the palm then leads the pads by 1.9 cm, a tipping risk for
  /// tall objects accepted only after a collision.
  bool straighten_after_collision = true;
  /// After this many retries the hand slides instead (§3.2.2 "collides with an obstacle several
  /// times"). 4 retries move the descent point 8 cm, about one object radius.
  int max_descent_retries = 4;
  /// A descent point within this horizontal distance of the object centre is "probably above the
  /// object" (§3.2.2): slide instead. 4 cm is the half width of a typical box or can of the YCB
  /// set (gelatin, pudding, sugar box, soup can).
  double slide_radius_m = 0.04;
  /// Speed of the push and slide: quasi-static, so the object moves with the hand and stops when
  /// it stops (5 cm/s).
  double push_speed_m_per_s = 0.05;
  /// The push stops when the wrist force exceeds this: the object is blocked or too heavy. 25 N
  /// is well above the ~1–5 N needed to slide a 0.1–0.5 kg box and far below damage.
  double push_max_force_N = 25.0;
  /// During the slide the hand is commanded this far below the height of the first contact so
  /// that it keeps pressing on the object (stiff position servo: a few N).
  double slide_press_m = 0.004;
  /// Force limit of the slide: 20 N keeps the press from crushing or tipping the object.
  double slide_max_force_N = 20.0;
  /// After the push or slide, open the jaws by release_opening_m (and back off retreat_m against
  /// the push direction) before going up: an object jammed between the open jaws (the 8.5-cm YCB
  /// tuna can in an 8-cm opening) is otherwise carried up and out of the scene with the hand.
  /// 1 cm frees it; opening fully (to 10 cm) and backing off 1 cm also did, but disturbed heap
  /// neighbours enough to cost YCB heap seed 1 its first-attempt lift in the pipeline.
  bool release_before_lift = true;
  double release_opening_m = 0.01;  ///< [m], see release_before_lift
  double retreat_m = 0.0;           ///< [m], see release_before_lift
  /// Final gripper opening while pushing: closed (§3.2.2: fingers together form one pusher).
  double gripper_width_m = 0.0;
  /// The believed hand position is sampled into the trajectory this often (30 Hz, a camera's
  /// frame rate, as in the thesis's Fig. 3.7 recording).
  double trajectory_period_s = 1.0 / 30.0;
  /// Per-move timeout: the longest move (park to above start, ~1 m at 0.25 m/s, or a half turn
  /// of the hand at 1 rad/s) takes ~4 s; 20 s means the robot is stuck.
  double move_timeout_s = 20.0;

  /// Empty if valid, otherwise the first field at fault with its value and constraint.
  std::string validate() const;
};

/// What executePush() did.
struct PushExecutionResult {
  enum class Outcome {
    kPushed,  ///< the hand was lowered beside the object and pushed it (§3.2.2)
    kSlid,    ///< the hand was lowered onto the object and slid over it (§3.2.2)
    kGaveUp,  ///< no push happened (invalid plan, blocked transit, timeout)
  };
  Outcome outcome = Outcome::kGaveUp;
  /// Descents stopped by a collision above the start height (§3.2.2); each but possibly the
  /// last (after max_descent_retries, when the hand slides instead) was repeated closer.
  int descent_retries = 0;
  /// Believed hand positions (origin of G) in W, sampled every trajectory_period_s from leaving
  /// the parking pose to the move up after the push (Fig. 3.7).
  std::vector<Eigen::Vector3d> trajectory_W;
  double peak_force_N = 0.0;  ///< largest tared wrist force of the behaviour's moves (not parking) [N]
  std::string message;        ///< what happened, for logs and reports
};

/// "pushed", "slid" or "gave_up".
const char* toString(PushExecutionResult::Outcome outcome);

/// Executes `plan` on `robot` (§3.2.2): park, close the gripper, above start, down (force
/// limited; retried closer on collision, then slid), push, up, park. Every path, including an
/// exception thrown by the robot, ends with a park() request; each loop is bounded by
/// max_descent_retries and each move by move_timeout_s. An invalid plan gives kGaveUp without
/// moving (after parking). Throws nudge::Error if `config` is invalid.
PushExecutionResult executePush(Robot& robot, const PushPlan& plan,
                                const PushExecutorConfig& config = {});

}  // namespace nudge::robot
