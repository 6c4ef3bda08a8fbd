#pragma once
// Reactive grasp execution (thesis ch. 5, Fig. 5.1, §5.2.2) as a behaviour on the abstract
// robot::Robot and robot::Camera: to the pregrasp pose, then a straight approach to the grasp
// pose with the collision monitor (robot/collision_monitor.hpp: hand tracking, optical flow,
// X-means, wrist F/T) on every camera frame. On a collision:
//   1. retreat retreat_m (2 cm) straight back along the approach (the direction the hand came
//      from), so as not to disturb the object any more;
//   2. compute the corrective offset of the strategy (correctiveOffset()) from the colliding jaw;
//   3. retreat retreat_m more while half of the offset is already applied;
//   4. apply the offset to the grasp pose for good (offsets accumulate: X_WG <- X_WG * offset)
//      and approach the corrected grasp pose again.
// After max_corrections corrections the behaviour gives up (§5.2.2: "a totally different grasp
// is planned"). At the grasp pose the jaws close, the hand lifts lift_m and holds hold_s; the
// grasp held when the jaws still stand apart by more than min_held_width_m (they did not close on
// nothing and the object did not slip out). Uses only proprioception, frames and the tared wrist
// force: it runs unchanged on a real robot.
//
// Choices where the thesis is silent (each a field of the configs below):
// - Which jaw collided when only the wrist F/T sensor fired (vision saw no moving object, or the
//   hand was not in view): the sign of the wrist torque about the hand's x axis. A fingertip at
//   lateral offset y (in G) that meets an object while moving along z_G loads it with a force
//   f along +z_G (robot::Wrench is the load the hand applies, robot.hpp), which gives a torque
//   about x_G of y * |f| (plus the lateral force times the lever along z, small for a pad landing
//   on an object): torque_x < 0 means the thumb (-y), > 0 the finger (+y). In the world the
//   thumb landing on a can with 6.5 N gave torque_x = -0.31 Nm, i.e. y = -4.7 cm (the pad centre
//   sits at -5.2 cm at a 9 cm opening).
// - Rotations of the strategies turn the hand about its x axis through the palm centre (where a
//   real arm's wrist turns the hand), so that the colliding fingertip swings away from the object
//   sideways; a rotation about the grasp centre would only lift it along the approach.
// - Between approaches the monitor is reset and the hand waits settle_s, so that the flow of an
//   object still rocking from the last contact is not taken for a new collision.
// - Random rotation: a uniformly random axis perpendicular to the approach, through the palm
//   centre (the thesis: "a small random rotation"; an axis along the approach would only turn
//   the jaws about themselves).

#include <Eigen/Geometry>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "nudge/grasp/grasp_planner.hpp"
#include "nudge/robot/camera.hpp"
#include "nudge/robot/collision_monitor.hpp"
#include "nudge/robot/hand_geometry.hpp"
#include "nudge/robot/robot.hpp"

namespace nudge {
class Rng;
}

namespace nudge::robot {

/// §5.2.2's reaction strategies.
enum class ReactionStrategy {
  kRandomRotation,  ///< baseline: a random rotation by random_rotation_deg
  kTranslate,       ///< translate_m towards the colliding jaw, perpendicular to the approach
  kRotate,          ///< rotate_deg turning the colliding jaw away from the object
  kCombined,        ///< combined_deg rotation + combined_m translation, both as above
  /// (Beyond the thesis) The hand tracker's own measurement of the calibration error: the grasp
  /// pose becomes planned pose * E_hat, where E_hat = tracked^-1 * believed averaged over the
  /// tracked frames of the approach (the error is a fixed offset, sim_robot.hpp), so that the
  /// true hand reaches the planned pose. The thesis servoed the hand position visually during
  /// the approach (§6.3.2); here the measurement is used only after a collision, so that the
  /// protocol of §6.3.2 still applies. Without tracked frames, or when they show the hand where
  /// it was sent (GraspExecutorConfig::tracked_step_below_m), the collision is the plan's, not
  /// the calibration's: a step of tracked_step_m towards the colliding jaw, kept from then on.
  kTracked,
};
/// "random", "translate", "rotate", "combined" or "tracked".
const char* toString(ReactionStrategy strategy);
/// The inverse of toString(); throws nudge::Error naming the accepted values.
ReactionStrategy parseReactionStrategy(const std::string& name);

/// Sizes of the corrective offsets (§5.2.2's values).
struct ReactionConfig {
  double random_rotation_deg = 25.0;
  double translate_m = 0.025;
  double rotate_deg = 25.0;
  double combined_deg = 15.0;
  double combined_m = 0.010;
  /// The rotations turn the hand about the x axis through this point on G's z axis [m]: the
  /// palm centre of robot::HandGeometry (-0.112 m), where a wrist turns the hand.
  double pivot_z_m = -0.112;
  /// (Beyond the thesis) When the colliding jaw flips between two corrections, the offset
  /// overshot: this and every later offset is scaled by this factor (a bisection on the error).
  /// With §5.2.2's fixed steps (1.0) a lateral error between the clearance and the step makes
  /// the jaws collide in turn for ever: a 1.5 cm error corrected by 2.5 cm leaves -1 cm, the other
  /// jaw collides, +2.5 cm brings back 1.5 cm. 0.5 halves the remaining error at each flip.
  double reversal_scale = 0.5;
  /// kTracked's step when the calibration is not at fault (the pad lands on the object because
  /// the planned shape is off by some millimetres, or a neighbour is in the way) [m]: the
  /// completion's errors are around a centimetre, the calibration error kTranslate's 2.5 cm is
  /// sized for has been measured away.
  double tracked_step_m = 0.01;

  std::string validate() const;  ///< empty if valid, else the field at fault
};

/// The corrective offset X_GG' of one reaction (§5.2.2), to compose on the right of the grasp
/// pose (X_WG' = X_WG * offset). kTracked (which needs the tracker) gives kTranslate's offset
/// with tracked_step_m. `colliding_jaw`: 0 thumb (at -y of G), 1 finger (+y); -1
/// (unknown) falls back to a random jaw for the informed strategies. `rng` drives the random
/// rotation and the fallback. Throws nudge::Error for an invalid config.
Eigen::Isometry3d correctiveOffset(ReactionStrategy strategy, int colliding_jaw,
                                   const ReactionConfig& config, Rng& rng);

/// The offsets of the successive corrections of one grasp (§5.2.2 with reversal_scale, above).
class CorrectionSequence {
 public:
  /// Throws nudge::Error for an invalid config.
  CorrectionSequence(ReactionStrategy strategy, const ReactionConfig& config, std::uint64_t seed);
  ~CorrectionSequence();
  /// The offset of the next correction for a collision of `colliding_jaw` (as correctiveOffset).
  Eigen::Isometry3d next(int colliding_jaw);
  /// The factor applied to the last offset (1 until the first flip of the colliding jaw).
  double scale() const { return scale_; }

 private:
  ReactionStrategy strategy_;
  ReactionConfig config_;
  std::unique_ptr<Rng> rng_;
  int last_jaw_ = -1;
  double scale_ = 1.0;
};

/// The jaw a wrist wrench points to (header comment): 0 thumb, 1 finger, -1 if the torque about
/// x_G is below min_torque_Nm.
int jawFromWrench(const Wrench& wrench, const Eigen::Isometry3d& X_WG, double min_torque_Nm = 0.02);

/// The planner's gripper model from the robot's CAD of its hand (same numbers, same frame G).
grasp::GripperModel toGripperModel(const HandGeometry& hand);

/// A grasp to execute: the planner's output (grasp/grasp_planner.hpp) in robot terms.
struct GraspTarget {
  Eigen::Isometry3d X_WG = Eigen::Isometry3d::Identity();           ///< grasp pose (believed)
  Eigen::Isometry3d X_WG_pregrasp = Eigen::Isometry3d::Identity();  ///< start of the approach
  double width_m = 0.08;          ///< jaw opening during the approach
  double object_extent_m = 0.12;  ///< largest object extent: the monitor's window size (§5.1.3)

  /// How far before the grasp pose (along the approach) the gripper can first touch the object
  /// [m]; infinity = anywhere. A visual collision reported while the hand is still further than
  /// this plus GraspExecutorConfig::position_uncertainty_m from the grasp pose cannot be the
  /// object's and is ignored (the wrist F/T is always believed).
  double first_contact_m = std::numeric_limits<double>::infinity();
  /// The object's points the grasp was planned on (optional): after every collision the robot
  /// checks them against a new frame, and gives up with kObjectLost when most of those in view
  /// lie in front of the surface now seen there (the object was knocked away or over).
  std::vector<Eigen::Vector3f> object_W;

  /// The target of a planned grasp on `object_W` (the points it was planned on): the extent is
  /// the largest side of their bounding box, first_contact_m the approach travel left when the
  /// pads' front or the palm first reaches one of them (gripper envelope widened by 1 cm).
  static GraspTarget fromCandidate(const grasp::GraspCandidate& c,
                                   const std::vector<Eigen::Vector3f>& object_W,
                                   const grasp::GripperModel& gripper);
};

/// Options of executeGrasp().
struct GraspExecutorConfig {
  ReactionStrategy strategy = ReactionStrategy::kRotate;
  ReactionConfig reaction;
  /// Corrections before giving up (§5.2.2 "after a certain number of corrections").
  int max_corrections = 5;
  /// Transit moves (park to pregrasp, lift): a humanoid arm's unhurried pace, force-limited.
  double transit_speed_m_per_s = 0.25;
  double transit_max_force_N = 15.0;
  /// The monitored approach: 3 cm/s is 1 mm per frame at 30 frames/s, so that a collision is
  /// seen within a few millimetres of contact (collision_eval uses the same speed range).
  double approach_speed_m_per_s = 0.03;
  /// Safety limit of the approach, above the monitor's own F/T threshold (4 N): the move stops
  /// even if the monitor were not called.
  double approach_max_force_N = 12.0;
  /// Each of the two retreats of a reaction (§5.2.2: 2 cm).
  double retreat_m = 0.02;
  double retreat_speed_m_per_s = 0.05;
  /// Wait after a reaction before the next approach (header comment).
  double settle_s = 0.3;
  /// Lift and hold (issue: 10 cm, 2 s).
  double lift_m = 0.10;
  double lift_speed_m_per_s = 0.05;
  double hold_s = 2.0;
  /// The jaws closed on nothing (or lost the object) when their opening is at most this [m].
  double min_held_width_m = 0.004;
  /// (Beyond the thesis) The lift check: jaws that stay apart do not prove that the object rose
  /// with the hand -- they may hold an object a neighbour pins down, or a corner that turns
  /// while the rest stays on the table. After the hold, a frame is compared with the object's
  /// points (GraspTarget::object_W) where they were and where the hand's lift took them
  /// (checkLift()); when more than lift_max_stayed_share of the points that tell the two apart
  /// stayed, the hand sets the object down, opens and backs off: kNotLifted. Needs vision and the
  /// object's points; with fewer than lift_min_points decisive points the jaws decide. An object
  /// that swings about the closing axis passes this test, since its points near the jaws rose --
  /// YCB heap 3's lying sugar box, gripped at one end, hung from the jaws with its centre 2.7 cm
  /// higher (9 of 497 decisive points stayed), heap 5's bleach bottle 4.5 cm (43 of 414); the
  /// ground truth calls both not lifted (eval pipeline: rise >= half the lift). The lagged points
  /// (gone from both places: they moved less than the hand) do not tell them apart either: 112
  /// of 609 decisive-or-lagged points on heap 3 and 402 of 816 on heap 5, but 546 of 1567 on
  /// heap 13, whose bleach bottle rose 10.6 cm turned in the jaws (heap 4's box: 10 of 1111);
  /// they are reported, not used. The contact test below catches the swings.
  /// 0.5: most of the evidence says the object stayed.
  bool verify_lift = true;
  double lift_fit_m = 0.01;   ///< a point fits the surface seen within this along the view [m]
  double lift_gone_m = 0.02;  ///< a point is gone when the surface seen lies this far behind [m]
  /// Points this close above the object's lowest point are not used: where the object stood,
  /// the support is there whether or not it rose [m].
  double lift_support_band_m = 0.015;
  double lift_max_stayed_share = 0.5;
  int lift_min_points = 20;
  /// (Beyond the thesis) The contact test, after the stayed test: an object that turns or slides
  /// in the jaws until its far end rests on the table again (YCB heaps 3 and 5, above) rose near
  /// the jaws only. In the frame after the hold, the surface is grown from the held object's
  /// points between the jaws (within half the held width plus lift_gone_m of the jaws' centre,
  /// and within lift_fit_m of the object's points moved by the lift)
  /// over links of at most lift_contact_max_step_m between neighbouring cells -- the way the
  /// segmentation's extension follows one surface and stops at the depth jump to another
  /// (SegmenterConfig::extension_max_step_m) -- for up to twice the object's extent
  /// (liftContact()). An object lifted clear of its support is bounded by depth jumps all
  /// round; when the growth reaches lift_min_points cells no higher than
  /// lift_support_band_m above where the object's lowest point was, the object still touches
  /// its support, and it is set down: kNotLifted.
  bool verify_lift_contact = true;
  double lift_contact_max_step_m = 0.006;
  /// The growth keeps to the object: a cell joins only when the lift changed its depth (by more
  /// than lift_fit_m, against a frame taken when the jaws had closed) or it lies within
  /// lift_contact_member_m of the object's points lifted and turned about the closing axis
  /// through the jaws by at most lift_contact_max_turn_deg (5-deg steps) -- so it does not run
  /// down a neighbour the held object touches (YCB heap 22: a foam brick lifted beside a
  /// standing box led the growth to the table), and still follows a swung object whose far end
  /// the planned points miss (heap 3: the sugar box's, 2 cm of it in the swept poses alone).
  double lift_contact_max_turn_deg = 60.0;
  double lift_contact_member_m = 0.02;
  /// ... and when the grown surface's low point rose less than this fraction of the hand's lift
  /// above where the object's lowest point was, the object turned or slid in the jaws and rests
  /// on something -- a neighbour, if not the table -- or hangs far below the jaws: set down too.
  /// Measured (the low point's rise as a fraction of the 10-cm lift): heap 3's sugar box,
  /// resting on a neighbour with the jaws at its other end (truth: centre 2.7 cm higher), 0.61:
  /// set down (the next object lifts); heap 13's bleach bottle, turned in the jaws but clear of
  /// the table (10.6 cm), 0.85; heap 22's foam brick lifted beside a standing box, 0.86; heap 5's
  /// bleach bottle, which had swung (4.5 cm), is set down twice and lifted by the third
  /// candidate, 0.99. Before the growth kept to changed or reachable cells it went on to
  /// heap 3's neighbour (0.50) and down heap 22's (a false not-lifted). A rigid lift raises the
  /// low point by the whole lift; 0.7 lets the far end of a turned object drop 3 cm.
  double lift_min_low_rise_fraction = 0.7;
  /// How far the true hand may be from where proprioception puts it [m] (calibration and
  /// kinematic error): widens GraspTarget::first_contact_m. 3 cm: above the 2 cm of the forced
  /// evaluation and the 1 cm of the default world.
  double position_uncertainty_m = 0.03;
  /// Object check after a collision (GraspTarget::object_W): a point is contradicted when the
  /// surface seen along its line of sight lies more than object_gone_m behind it (2 cm: beyond
  /// the depth noise and a nudge of a few mm); the object is lost when more than
  /// object_lost_share of the points in view are contradicted.
  double object_gone_m = 0.02;
  double object_lost_share = 0.5;
  /// A visual collision (without F/T) counts only when this many consecutive frames report it:
  /// an object the hand runs into keeps moving while the hand keeps moving, a flicker of the
  /// flow does not (1 = the thesis's immediate reaction). 2 costs one frame (1 mm at 3 cm/s);
  /// nudge eval grasp --strategy tracked (25 forced trials): success after 1 / 2 corrections
  /// 0.72 / 0.80 with 1, 0.88 / 0.96 with 2, the failures with 1 being reactions to false alarms.
  int vision_confirm_frames = 2;
  /// (Beyond the thesis; the tracked strategy only) the hand tracker also corrects an approach
  /// that met nothing: before the jaws close, the calibration error it measured over the last
  /// frames of the approach (as a tracked reaction measures it) moves the hand onto the planned
  /// grasp pose, when the hand is more than close_correction_min_m or close_correction_min_deg
  /// off it. Without it the hand closes wherever the error put it -- 1 cm and 3 deg in the
  /// default world, enough to pinch an apple above its equator or a box by its edge, which slip
  /// out on the lift. A correction larger than close_correction_max_m is not trusted (the
  /// tracker measures about 1 mm and 1 deg). The move runs at the approach speed under
  /// approach_max_force_N and is reported in GraspExecutionResult::close_correction.
  bool correct_before_close = true;
  double close_correction_min_m = 0.002;
  double close_correction_min_deg = 1.0;
  double close_correction_max_m = 0.04;
  /// The tracked strategy after a collision: when the tracker's correction would move the hand
  /// less than this (and turn it less than tracked_step_below_deg), the hand was where it was
  /// sent and the same approach would collide again (the YCB wood block of heap 27: five
  /// corrections of 0.1-0.4 mm, then gave up); the reaction steps instead
  /// (ReactionConfig::tracked_step_m).
  double tracked_step_below_m = 0.003;
  double tracked_step_below_deg = 1.5;
  /// Camera frames per second of the monitored approach.
  double frame_period_s = 1.0 / 30.0;
  /// Run the visual collision detection (false: F/T only, for comparison).
  bool vision = true;
  /// Per-move timeout [s].
  double move_timeout_s = 20.0;
  std::uint64_t seed = 1;  ///< random stream of the random strategy and jaw fallbacks

  std::string validate() const;  ///< empty if valid, else the field at fault
};

/// One detected collision and the reaction to it.
struct GraspCollisionEvent {
  int approach = 0;  ///< 0 = the first approach
  collision::CollisionSource source = collision::CollisionSource::kNone;
  int colliding_jaw = -1;      ///< as used for the reaction (after the F/T fallback)
  bool jaw_from_vision = false;  ///< the jaw came from the visual localization (§5.2.1)
  Eigen::Isometry3d X_WG_believed = Eigen::Isometry3d::Identity();  ///< where the hand stopped
  Eigen::Isometry3d offset = Eigen::Isometry3d::Identity();         ///< the corrective offset
  /// kTracked: the calibration error measured by the tracker (identity otherwise) and over how
  /// many frames it was averaged.
  Eigen::Isometry3d measured_error = Eigen::Isometry3d::Identity();
  int measured_frames = 0;
  /// kTracked: the reaction stepped towards the colliding jaw (ReactionConfig::tracked_step_m)
  /// because the tracker saw the hand where it was sent, or saw no hand.
  bool stepped = false;
  double offset_scale = 1.0;  ///< CorrectionSequence::scale() of this offset
  double wrist_force_n = 0;
  /// The monitor's result of the frame that fired; its detector_input images (flow, masks) are
  /// copies of their own.
  MonitorResult monitor;
  /// The colour frame that fired (BGR), for reports.
  cv::Mat frame_bgr;
};

/// What executeGrasp() did.
struct GraspExecutionResult {
  enum class Outcome {
    kHeld,            ///< the jaws closed on the object and still hold it after the lift
    kClosedOnNothing, ///< the jaws closed to (almost) zero at the grasp pose
    kDropped,         ///< closed on something, but lost it during the lift or hold
    kGaveUp,          ///< max_corrections reached, or a transit move was blocked
    kObjectLost,      ///< after a collision the object is no longer where it was planned
    kNotLifted,       ///< held, but the object did not rise with the hand (the lift check)
  };
  Outcome outcome = Outcome::kGaveUp;
  int corrections = 0;                       ///< corrective reactions executed
  std::vector<GraspCollisionEvent> collisions;
  Eigen::Isometry3d X_WG_final = Eigen::Isometry3d::Identity();  ///< corrected grasp pose
  double closed_width_m = 0;  ///< jaw opening after closing
  double held_width_m = 0;    ///< jaw opening after the hold
  /// The lift check (GraspExecutorConfig::verify_lift): points that stayed / rose / lagged
  /// (LiftEvidence); -1 if the check did not run.
  int lift_stayed_points = -1, lift_rose_points = -1, lift_lagged_points = -1;
  /// The contact test (GraspExecutorConfig::verify_lift_contact): cells of the held surface
  /// grown from the jaws, and of them the ones at the support (LiftContact); -1 if it did not run.
  int lift_contact_grown = -1, lift_contact_support = -1;
  double lift_low_rise_m = std::numeric_limits<double>::quiet_NaN();  ///< LiftContact::low_rise_m
  int frames = 0;             ///< frames the monitor checked
  int ignored_far = 0;        ///< visual collisions ignored before first contact was possible
  int unconfirmed = 0;        ///< visual detections not confirmed by the next frame(s)
  /// GraspExecutorConfig::correct_before_close: the move applied before closing (identity if
  /// none) and over how many tracked frames its error was averaged.
  Eigen::Isometry3d close_correction = Eigen::Isometry3d::Identity();
  int close_correction_frames = 0;
  double monitor_ms_mean = 0;  ///< mean CollisionMonitor::update() time
  std::string message;        ///< what happened, one line
  bool held() const { return outcome == Outcome::kHeld; }
};
/// Share of `object_W` (points in view with valid depth) that `frame` contradicts: the surface
/// seen at their pixel lies more than gone_m behind them. -1 if none is in view.
double contradictedShare(const RgbdFrame& frame, const std::vector<Eigen::Vector3f>& object_W,
                         double gone_m);

/// The mean of rigid transforms (translations averaged, rotations by the normalized sum of
/// same-hemisphere quaternions); identity for none.
Eigen::Isometry3d meanPose(const std::vector<Eigen::Isometry3d>& poses);
/// "held", "closed_on_nothing", "dropped", "gave_up", "object_lost", "not_lifted".
const char* toString(GraspExecutionResult::Outcome outcome);

/// The lift check's evidence (GraspExecutorConfig::verify_lift) for an object whose points were
/// at `object_W` before a lift that moved the hand by `lift_W`: each point not within
/// support_band_m of the lowest one is tested in `after` at both places -- it fits where the
/// surface seen at its pixel lies within fit_m of it along the view, is gone where that surface
/// lies more than gone_m behind it (in front: occluded, no evidence). A point stayed when it
/// fits where it was and is gone where the lift took it, rose for the converse, lagged when it
/// is gone from both.
struct LiftEvidence {
  int stayed = 0, rose = 0;
  /// Points gone from where they were but not where the lift took them either: they moved less
  /// (or otherwise) than the hand -- a part of an object that turns about the jaws.
  int lagged = 0;
  /// stayed / (stayed + rose); -1 when no point tells the two apart.
  double stayedShare() const { return stayed + rose > 0 ? static_cast<double>(stayed) / (stayed + rose) : -1.0; }
};
LiftEvidence checkLift(const RgbdFrame& after, const std::vector<Eigen::Vector3f>& object_W,
                       const Eigen::Vector3d& lift_W, double fit_m, double gone_m,
                       double support_band_m);

/// The contact test's evidence (GraspExecutorConfig::verify_lift_contact) in the frame `after`
/// a lift that moved the hand by `lift_W`, for an object whose points were at `object_W`: the
/// seeds are the frame's points (stride-2 grid) within seed_radius_m of the jaws' centre
/// `jaws_W` and within fit_m of a point of object_W moved by lift_W; from them the surface is
/// grown breadth-first over 8-neighbour links no longer than max_step_m up to a path length of
/// reach_m, a reached cell joining only when the lift changed it -- its depth in `after` and in
/// `before` (the frame when the jaws had closed; nullptr: none) differ by more than fit_m -- or
/// it lies within member_m of object_W moved by lift_W and turned about `axis_W` through jaws_W
/// by some angle in [-max_turn_deg, max_turn_deg] (5-deg steps). `grown` counts the cells reached (seeds included), `at_support` those no higher
/// than support_band_m above the lowest point of object_W (the growth does not go on from them).
struct LiftContact {
  int seeds = 0, grown = 0, at_support = 0;
  /// Height of the grown surface's low point (its 5th lowest cell) above the lowest point of
  /// object_W [m]; NaN when nothing was grown.
  double low_rise_m = std::numeric_limits<double>::quiet_NaN();
};
LiftContact liftContact(const RgbdFrame& after, const RgbdFrame* before,
                        const std::vector<Eigen::Vector3f>& object_W, const Eigen::Vector3d& lift_W, const Eigen::Vector3d& jaws_W,
                        const Eigen::Vector3d& axis_W, double max_turn_deg, double member_m,
                        double seed_radius_m, double fit_m, double max_step_m, double reach_m,
                        double support_band_m);

/// Executes `target` (header comment). The hand is left lifted and holding on success; on every
/// other outcome the jaws are opened and the hand raised from the object. Every loop is bounded
/// (max_corrections, move timeouts). Throws nudge::Error for an invalid config or a non-finite
/// target; a target the robot cannot reach ends as kGaveUp with a message.
GraspExecutionResult executeGrasp(Robot& robot, Camera& camera, const HandGeometry& hand,
                                  const GraspTarget& target,
                                  const GraspExecutorConfig& config = {},
                                  const CollisionMonitorConfig& monitor_config = {});

}  // namespace nudge::robot
