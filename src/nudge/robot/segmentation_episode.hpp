#pragma once
// One segmentation episode (thesis §3.2-3.4, §6.1: "each object is pushed 5 times") as a
// behaviour on the abstract robot::Robot and robot::Camera, so it runs unchanged on a real robot:
//   1. with the hand parked, capture a frame and create the initial hypotheses (§3.1);
//   2. per push: record n frames (§3.3.1: 5), choose the hypothesis to push -- the initial one
//      chosen by the push planner at first, later the selected tracked one, the object being
//      segmented (§3.4.2) --, plan (§3.2.1) and execute (§3.2.2) the push, let the scene settle,
//      capture the frame after it, and let InteractiveSegmenter analyse it. The push direction
//      is the planner's (towards the central point) unless the hand's start is obstructed by the
//      scene's points or a push in that direction already failed to move the object; then the
//      least obstructed of 8 directions;
//   3. faults are states, not crashes: a push that moved nothing, before anything is segmented,
//      starts again with new hypotheses from the current frame (§3.3.1), a lost object too; with
//      an object segmented it is tried again from another direction; a push the robot could not
//      execute is recorded; the episode ends when the push budget is spent or nothing pushable is
//      left.
// replaySegmentationEpisode() analyses a recording of such an episode (robot/episode_io.hpp:
// frames before and after each push, the pushes executed) offline, with the same steps 1 and 3
// and the same per-push analysis; only the choice and execution of the pushes are the live
// episode's own.

#include <Eigen/Geometry>
#include <functional>
#include <string>
#include <vector>

#include "nudge/core/rgbd_frame.hpp"
#include "nudge/hypotheses/hypothesis_generator.hpp"
#include "nudge/robot/camera.hpp"
#include "nudge/robot/push_executor.hpp"
#include "nudge/robot/push_planner.hpp"
#include "nudge/robot/robot.hpp"
#include "nudge/segmentation/interactive_segmenter.hpp"

namespace nudge::robot {

/// Options of runSegmentationEpisode().
struct EpisodeConfig {
  /// Pushes to execute (§6.1: 5). Failed executions count: the budget bounds the episode.
  int num_pushes = 5;
  /// Frames recorded before each push for the change detector (§3.3.1: n = 5).
  int background_frames = 5;
  /// Time the scene is left to come to rest after a push before the frame after it [s]: a pushed
  /// can rolls or rocks for a few tenths of a second.
  double settle_s = 0.6;
  /// Restarts with new hypotheses when a push changed nothing or the object was lost (§3.3.1).
  int max_restarts = 3;
  /// The largest radius (PushPlan::object_radius_m) of an initial hypothesis chosen to be pushed;
  /// 0 = planner.max_object_radius_m. Once pushed, a tracked hypothesis may grow up to the
  /// planner's limit. A pipeline that grasps what it segments sets this to what its gripper
  /// can hold (robot/pipeline.hpp), so that it does not start on a box wider than the hand.
  double initial_max_object_radius_m = 0.0;
  /// Points of objects not to start on or segment (W): an initial hypothesis with at least
  /// excluded_share of its points within excluded_radius_m of them is not chosen, and a tracked
  /// hypothesis whose points were there when first seen is neither pushed nor selected
  /// (InteractiveSegmenter::setExcluded) — a push of its neighbour may move it too. A pipeline
  /// that failed to grasp one object passes its points so that the next episode segments another.
  std::vector<Eigen::Vector3f> excluded_W;
  double excluded_radius_m = 0.02;
  double excluded_share = 0.3;
  /// Object width the robot can use (0 = any): when the selected hypothesis's confirmed points
  /// are already wider than this in every horizontal direction (narrowestHorizontalWidth), the
  /// object is abandoned — excluded like excluded_W — and the episode segments another one. The
  /// confirmed points only grow with the pushes, so a partial view that is too wide stays so. A
  /// pipeline that grasps sets this to what its gripper can close around.
  double max_object_width_m = 0.0;
  /// Height an object must rise above the support plane (the episode's first frame's,
  /// frameSupportPlane) [m]: a selected hypothesis whose confirmed points lie lower — 90 % of
  /// them below this — is a patch of the table that changed colour under the pushed object (or
  /// its shadow) and was matched again, not an object; it is abandoned like one too wide. 0 =
  /// off. 1.5 cm is above the table's noise (Kinect-like, ~5 mm at 70 cm) and below the lowest
  /// YCB object lying down (the gelatin box, 2.8 cm).
  double min_object_height_m = 0.015;
  /// Pushes spent on abandoned objects that do not count towards num_pushes, at most.
  int max_abandoned_pushes = 3;
  HypothesisConfig hypotheses;
  SegmenterConfig segmenter;
  /// Push planning (§3.2.1) with a longer push than the planner's free-standing default: in a
  /// heap the pushed object meets its neighbours and moves less than the hand (seed 1 of the YCB
  /// heaps: 2-4 cm at 0.15 m), and a move of under ~5 cm leaves the middle of a uniformly
  /// coloured object inside its old silhouette, where nothing changes and no point can be
  /// confirmed (§3.3.1). 0.22 m moves heap objects by 5-12 cm, still in view.
  PushPlannerConfig planner = [] {
    PushPlannerConfig c;
    c.push_length_m = 0.22;
    // A tracked hypothesis grows to the whole object: YCB's pitcher and drill reach 0.15-0.17 m
    // from their centroid, and the one being segmented must stay pushable.
    c.max_object_radius_m = 0.20;
    return c;
  }();
  /// Push execution (§3.2.2) with the jaws open to 8 cm: two contacts 8 cm apart push a heap
  /// object along rather than spinning it about a single fingertip contact, so that more of what
  /// one push confirmed is still visible after the next (a turned object shows new faces, on
  /// which nothing is confirmed yet); a narrow object is caged between the jaws and pushed along.
  /// The push's force limit is 40 N instead of the executor's 25 N: in a heap the pushed object
  /// drags its neighbours along, and at 25 N the hand stopped short again and again on some YCB
  /// heaps (seeds 5, 6, 8: 36-120 mm of the 220 mm push); YCB seeds 1-8, F1 after 3 pushes: 0.77
  /// at 25 N, 0.84 at 40 N.
  PushExecutorConfig executor = [] {
    PushExecutorConfig c;
    c.gripper_width_m = 0.08;
    c.push_max_force_N = 40.0;
    return c;
  }();

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// Everything about one push of an episode.
struct PushRecord {
  int index = 0;                  ///< 0-based push number within the episode
  std::string target;             ///< what was pushed: "initial <id>" or "tracked <id>"
  PushPlan plan;
  /// Better-ranked hypotheses that could not be pushed, with the planner's reason.
  std::vector<std::string> skipped;
  PushExecutionResult execution;
  /// New hypotheses were made from the latest frame just before this push, because nothing
  /// tracked was pushable (a restart of §3.3.1 that is not a push).
  bool new_hypotheses_before = false;
  RgbdFrame before;               ///< the first background frame of the push
  /// All background frames of the push (§3.3.1: n = 5), in capture order, for recording
  /// (robot/episode_io.hpp). Filled only while the PushObserver is called: the episode then
  /// releases them (n x 2.1 MB per push at 640x480), keeping `before`. Empty in a replay.
  std::vector<RgbdFrame> background;
  RgbdFrame after;                ///< the frame after the push
  PushUpdate update;              ///< the segmenter's analysis (§3.3-3.4)
  /// The tracked hypotheses after the analysis (points in W, first num_confirmed confirmed).
  std::vector<TrackedHypothesis> hypotheses;
  int selected_id = -1;  ///< the segmentation: the hypothesis with the most confirmed points
  bool restarted = false;  ///< the push moved nothing or lost the object: new hypotheses made
  /// After this push the selected object was abandoned (EpisodeConfig::max_object_width_m,
  /// min_object_height_m): its
  /// id (-1 = none) and why; selected_id is then the next best or -1.
  int abandoned_id = -1;
  std::string abandoned_reason;
  double seconds = 0.0;    ///< wall time of the push and its analysis
};

/// Outcome of runSegmentationEpisode().
struct EpisodeResult {
  RgbdFrame initial_frame;          ///< the frame the first hypotheses were made from
  HypothesisResult initial;         ///< §3.1 on it
  std::vector<PushRecord> pushes;   ///< in order
  int restarts = 0;
  /// The final segmentation (a copy of the selected tracked hypothesis); empty points if none.
  TrackedHypothesis segmentation;
  bool segmented = false;           ///< some hypothesis was confirmed by the last push
  std::string message;              ///< one-line summary or why the episode ended early
};

/// The narrowest horizontal extent of `points` [m]: the least, over directions 5 deg apart in
/// the x-y plane, of the spread between their 2nd and 98th percentiles (a stray point does not
/// widen it). 0 for fewer than 10 points.
double narrowestHorizontalWidth(const std::vector<Eigen::Vector3f>& points);

/// The height above `support_W` (n_x, n_y, n_z, d; n^T p + d = height) below which `share` of
/// `points` lie [m], e.g. share = 0.9 for all but the highest tenth. NaN for no points.
double heightQuantile(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector4d& support_W,
                      double share);

/// Called after each push's analysis (progress output, ground-truth capture in evaluations).
using PushObserver = std::function<void(const PushRecord&)>;

/// Runs an episode with `robot` and `camera`. Throws nudge::Error only for an invalid config;
/// robot and perception faults end up in the result.
EpisodeResult runSegmentationEpisode(Robot& robot, Camera& camera, const EpisodeConfig& config,
                                     const PushObserver& observer = {});

/// A push some robot executed, as replaySegmentationEpisode() needs it.
struct ExecutedPush {
  std::string target;     ///< what was pushed ("initial 3", "tracked 12"; free text)
  /// The push: start_W, end_W and direction_W (zero if unknown) set, valid = true;
  /// hypothesis_id -1 if unknown. Only direction_W reaches the analysis (§3.3.3's first guess).
  PushPlan plan;
  PushExecutionResult execution;  ///< outcome and message as recorded
  /// As PushRecord::new_hypotheses_before: new hypotheses from the frame after the previous
  /// push (or the initial frame) before this push's background frames.
  bool new_hypotheses_before = false;
  int num_background_frames = 0;  ///< frames before the push (>= the change detector's minimum)
};

/// Loads a frame of a recording when the replay needs it (a 20-push recording holds 121
/// frames, 2.1 MB each in memory at 640x480): push -1 is the initial frame; for push p >= 0,
/// index 0..n-1 are its background frames and n = num_background_frames the frame after it.
/// Throws nudge::Error naming the file for a frame that cannot be used.
using RecordedFrameLoader = std::function<RgbdFrame(int push, int index)>;

/// Analyses a recorded episode offline (see the file comment): initial hypotheses from the
/// initial frame, then per push its background frames, the frame after it and the push's
/// direction through the same analysis as runSegmentationEpisode(), restarts included.
/// config.num_pushes is not used (the recording has its own pushes). Throws nudge::Error for an
/// invalid config and whatever `load` throws.
EpisodeResult replaySegmentationEpisode(const std::vector<ExecutedPush>& pushes,
                                        const RecordedFrameLoader& load,
                                        const EpisodeConfig& config,
                                        const PushObserver& observer = {});

}  // namespace nudge::robot
