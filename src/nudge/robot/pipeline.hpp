#pragma once
// The whole interactive pipeline on one scene, as a behaviour on the abstract robot::Robot and
// robot::Camera (it runs unchanged on a real robot):
//   1. segmentation by pushing (§3.2-3.4): runSegmentationEpisode();
//   2. the learned descriptor (§3.5): the confirmed points after each push are the views of an
//      object model (recognition/object_model.hpp);
//   3. shape completion by symmetry (ch. 4) of the final segmentation, the views of earlier
//      pushes fused by the estimated motions (§6.2.3), and a mesh of it (§4.3);
//   4. a grasp planned on the completed points (grasp/grasp_planner.hpp) against what the head
//      camera sees of the rest of the scene, above the surface it stands on in that frame;
//   5. the reactive grasp (ch. 5): executeGrasp() with the collision monitor on every frame,
//      correcting until the grasp succeeds, then the lift.
// Every stage reports its wall time; a stage that fails ends the object's attempt with the reason
// (never a throw for what the robot or perception found), and the pipeline starts again on
// another object of the scene, up to PipelineConfig::max_objects, with the head turned back to
// the view of the heap it started with (lookPoint()).

#include <Eigen/Geometry>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "nudge/core/rgbd_frame.hpp"
#include "nudge/grasp/grasp_planner.hpp"
#include "nudge/hypotheses/height_filter.hpp"
#include "nudge/recognition/object_model.hpp"
#include "nudge/robot/grasp_executor.hpp"
#include "nudge/robot/segmentation_episode.hpp"
#include "nudge/shape/support_planes.hpp"
#include "nudge/shape/surface_mesh.hpp"
#include "nudge/shape/symmetry_completion.hpp"

namespace nudge::robot {

/// The stages of runPipeline(), in order.
enum class PipelineStage { kSegment, kLearn, kComplete, kMesh, kPlan, kGrasp };
const char* toString(PipelineStage stage);  ///< "segment", "learn", "complete", ...

/// Options of runPipeline().
struct PipelineConfig {
  /// Segmentation (§3.2-3.4): 5 pushes, starting on an initial hypothesis of at most 9 cm
  /// radius -- the 10-cm gripper holds objects up to ~8 cm across (10 cm less 1 cm clearance per
  /// jaw), and a start on a larger hypothesis segments a box or pitcher it cannot grasp. An
  /// object whose confirmed points are wider than 8.5 cm in every horizontal direction is
  /// abandoned during the episode (EpisodeConfig::max_object_width_m) and another segmented: a
  /// small hypothesis on a pitcher or a lying cereal box grows to the whole object.
  EpisodeConfig episode = [] {
    EpisodeConfig c;
    c.initial_max_object_radius_m = 0.09;
    c.max_object_width_m = 0.085;
    return c;
  }();
  SymmetryCompletionConfig completion;    ///< ch. 4
  /// Completes the object over the surface it stands on in the last push's frame (the planes
  /// below, grasp_standing; CompletionInput::support_R) instead of §4.1.1's own choice among the
  /// planes near it, which in a heap is often a neighbour's top or tilted face: the mirrored
  /// points, sides and bottom then follow that plane, and the completed object floats above the
  /// table or reaches through it. The completion searches itself when no plane qualifies.
  bool complete_on_standing_surface = true;
  /// When the completed points give no grasp, the planner tries, in this order, the vertices of
  /// the completion's mesh near its points (with the mesh's normals: the Poisson surface averages
  /// the layers that fused views leave where an estimated motion is a few millimetres off, which
  /// tilt the points' own normals out of the friction cone), the completion from the last push's
  /// view alone (a view a centimetre off, or of an object a push toppled, spoils the fused one),
  /// and the completion over its own support plane; the first that plans is kept
  /// (ObjectAttempt::completion and the mesh follow it) and the plan stage names it. Offline on
  /// 8 attempts of YCB heaps 13-20 whose completed points had no grasp, the mesh planned 4, the
  /// last view alone 2 of those, the completion's own support plane none.
  bool plan_alternatives = true;
  /// Mesh vertices farther than this from every completed point are not planned on [m].
  double mesh_vertex_max_distance_m = 0.01;
  bool fuse_push_views = true;            ///< §6.2.3: complete from the views of all pushes
  shape::MeshConfig mesh;                 ///< §4.3 (Poisson by default)
  grasp::GraspPlannerConfig planner;
  /// The surface the planner keeps the hand above: of the planes the grasp frame shows -- those
  /// around the object (findSupportPlanes, §4.1.1's search) and the frame's dominant
  /// near-horizontal one (computeHeightMap, on which the initial hypotheses measure heights) --
  /// the highest near-horizontal plane under the seen object (standingSurface). Not the
  /// completion's support plane: that is the best of ten for the symmetry search, and in a heap
  /// it is often a neighbour's tilted face through the object (22 of 90 attempts on 30 YCB heaps
  /// ended with every grasp colliding with it). Nor the frame's dominant plane alone: with the
  /// head on the object, a box's top beside it can fill enough of the image to be taken for the
  /// table. The completion's plane is the fallback when no candidate qualifies.
  SupportPlaneConfig grasp_planes;
  HeightFilterConfig grasp_table;
  StandingSurfaceConfig grasp_standing;
  /// Of the planes around the object, one that does not reach under it is not what it stands
  /// on, unless no plane under the object is lower: the object's centroid, projected on the
  /// plane, more than standing_max_outside_m outside the convex hull of the plane's inliers
  /// within the object's horizontal radius plus standing_reach_m of it (distanceOutsideSurface)
  /// [m]. The dominant plane, the table, always qualifies. The camera sees the surface an object
  /// stands on around its base; the object hides what is right under it, hence the margin. The
  /// lowest plane is kept because a heap often leaves the table seen only in front of an object,
  /// and a surface taken too low is harmless (the true one's points stay obstacles). Without the
  /// test, YCB heap 4's apple stood on the top of the gelatin box lying beside it, 3 cm above the
  /// table: the grasp was planned 2 cm above the apple's equator and it slipped out.
  double standing_reach_m = 0.02;
  double standing_max_outside_m = 0.015;
  /// Scene points within this of a completed point are the object's own, not obstacles: the
  /// segmentation misses parts of the object's surface, which the completion covers within a
  /// few millimetres (eval shape: 3-4 mm mean, 15 mm on the worst object).
  double object_clearance_m = 0.015;
  /// Time the head is given to turn to the object before the grasp frame [s].
  double look_settle_s = 1.0;
  /// The reactive grasp: the tracked strategy (the best of nudge eval grasp).
  GraspExecutorConfig executor = [] {
    GraspExecutorConfig c;
    c.strategy = ReactionStrategy::kTracked;
    return c;
  }();
  CollisionMonitorConfig monitor;
  /// Grasp candidates executed at most: when the executor gives up (max_corrections reached)
  /// or closes the jaws beside the object, the hand has touched the object at most with its stop
  /// force (after kNotLifted the hand set it down where it stood), and the next planned candidate that differs from every one tried (approach or
  /// closing axis more than distinct_grasp_angle_deg apart, or centre more than
  /// distinct_grasp_distance_m) is executed. Of 74 attempts on 30 YCB heaps at 0840f8c, 17 gave
  /// up after 5 corrections (mostly real contacts of a pad with a rim 1 cm wider than the
  /// completion, the mug and the master chef can) and 8 closed beside the object.
  int max_grasp_candidates = 3;
  double distinct_grasp_angle_deg = 30.0;
  double distinct_grasp_distance_m = 0.03;
  /// Objects tried at most: when an attempt ends without a lift (no segmentation, no grasp, the
  /// grasp failed), the next one starts a new episode on the current scene, excluding the objects
  /// tried before (EpisodeConfig::excluded_W). 3: in 20 YCB heaps 3, 7 and 9 scenes lifted an
  /// object within 1, 2 and 3 objects tried (eval pipeline; 113 s per scene on a shared machine).
  static constexpr int kDefaultMaxObjects = 3;
  int max_objects = kDefaultMaxObjects;
  /// Empty if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// One finished stage.
struct StageReport {
  PipelineStage stage = PipelineStage::kSegment;
  bool ok = false;
  double seconds = 0;
  std::string message;  ///< one line
};

/// One object's pass through the stages; the fields of stages not reached stay empty.
struct ObjectAttempt {
  std::vector<StageReport> stages;  ///< in order, the last one the failed one if any
  EpisodeResult episode;
  ObjectModel model;               ///< the learned descriptor: one view per push
  CompletionInput completion_input;  ///< in R = W at the time of the last push's frame after
  CompletionResult completion;
  shape::MeshResult mesh;
  grasp::GripperModel gripper;     ///< the hand's collision model the grasp was planned with
  RgbdFrame grasp_frame;           ///< the frame the grasp was planned in (head on the object)
  grasp::GraspInput grasp_input;
  grasp::GraspPlan plan;
  GraspExecutionResult grasp;      ///< of the last candidate executed
  int grasp_candidates_tried = 0;  ///< candidates executed (PipelineConfig::max_grasp_candidates)
  RgbdFrame lift_frame;            ///< the frame after the lift
  bool lifted = false;             ///< the robot's own test: the jaws still hold it after the hold
  std::string message;             ///< one line: the outcome

  const StageReport* stage(PipelineStage s) const;  ///< nullptr if not reached
  double seconds() const;                           ///< sum over the stages
};

/// Everything runPipeline() did: one attempt per object tried, in order.
struct PipelineResult {
  std::vector<ObjectAttempt> attempts;
  bool lifted = false;  ///< the last attempt lifted its object
  std::string message;  ///< one line: the outcome
  /// The last attempt: the one that lifted its object, if any. Requires an attempt (there is
  /// always one after runPipeline()).
  const ObjectAttempt& final() const { return attempts.back(); }
  double seconds() const;  ///< over all attempts
};

/// Called after each stage (progress output) with the attempt it belongs to (0-based); the
/// episodes' pushes go to the push observer.
using StageObserver =
    std::function<void(const StageReport&, const ObjectAttempt&, int attempt)>;

/// The completion input of an episode's final segmentation: the principal view is the
/// segmentation in the last push's frame after; with `fuse`, every earlier push that confirmed
/// points on the same hypothesis adds its view, mapped into the last frame by the motion since
/// (X_final_first * X_k_first^-1). Empty views if nothing was segmented.
CompletionInput completionInputFromEpisode(const EpisodeResult& episode, bool fuse = true);

/// The object model (§3.5) of an episode's segmentation: one view per push, the selected
/// hypothesis's confirmed points and its motion.
ObjectModel objectModelFromEpisode(const EpisodeResult& episode, const std::string& name);

/// Two grasps differ when their approach directions (z_G) or their closing axes (y_G, either
/// sign: the gripper is symmetric) are more than angle_deg apart, or their centres more than
/// distance_m (PipelineConfig::max_grasp_candidates).
bool distinctGrasps(const grasp::GraspCandidate& a, const grasp::GraspCandidate& b, double angle_deg,
                    double distance_m);

/// The point the camera of `frame` looks at: on its optical axis at the median depth of the
/// (2 half_window_px + 1)^2 pixels around the principal point; nullopt without valid depth there.
/// runPipeline() turns the head back to it, the overview of the first frame, before each object
/// after the first (the grasp turned the head to the last one: YCB heap 9's third object found
/// no hypothesis in a close view of two fallen boxes).
std::optional<Eigen::Vector3d> lookPoint(const RgbdFrame& frame, int half_window_px = 10);

/// Runs the pipeline (header comment) with `robot` and `camera`; `hand` is the robot's hand.
/// Throws nudge::Error only for an invalid config.
PipelineResult runPipeline(Robot& robot, Camera& camera, const HandGeometry& hand,
                           const PipelineConfig& config, const PushObserver& push_observer = {},
                           const StageObserver& stage_observer = {});

}  // namespace nudge::robot
