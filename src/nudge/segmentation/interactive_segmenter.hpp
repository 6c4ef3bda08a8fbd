#pragma once
// Segmentation by physical interaction over several pushes (thesis §3.3-3.4): the stateful part of
// the pipeline between one push and the next. It holds the object hypotheses being tracked and,
// for each push, is given the frames recorded before it and the frame after it:
//   1. change detection (§3.3.1); an unchanged scene leaves every hypothesis as it was and says so
//      (the caller starts again with new hypotheses);
//   2. every hypothesis with at least half of its points in changed pixels is relocalized
//      (§3.3.3); the others are dropped -- initial ones because they did not move (§3.3.1),
//      tracked ones because they stopped moving (§3.4.2);
//   3. verification of the motion (§3.3.4) and of each point (§3.4.1): a new point is confirmed
//      when it matches the new scene well after the motion and lies in a changed region -- and,
//      beyond the thesis, when it does not match equally well at its old place (support surface
//      next to the object); a point confirmed by an earlier push needs only the good match (the
//      middle of a uniform object moved by less than its size does not change); the motion is re-estimated from
//      the confirmed points only ("only the verified points are used to estimate the object's
//      transformation"), and the tracked hypothesis's candidates of the last push are verified
//      with it;
//   4. extension (§3.4.1): scene points near the confirmed ones, in a changed pixel, whose old
//      position was in a changed pixel too, become candidates -- "near" measured along the
//      surface (grid neighbours without a depth jump), so that a hypothesis covering a corner of
//      an object reaches its far side within one push but does not step onto a neighbour; beyond
//      the thesis and off by default, a candidate that this push already shows moving with the
//      hypothesis (moved back, it matches the frame before the push, and its old place is empty
//      now) can be confirmed at once, the growth going on from it (backward_verification_rounds);
//   5. new hypotheses from the clusters of changed scene points no hypothesis explains (§3.3.1);
//   6. overlapping hypotheses: the one with fewer confirmed points is dropped (§3.4.2, Fig. 3.10),
//      its points joining the other when both moved alike (one object);
//      the selected hypothesis is the one with the most confirmed points after the first push,
//      and stays selected while it is tracked (one object at a time, §3.4.2).
// All hypotheses are processed, so several objects moved by one push are all followed (§3.4.2).
//
// After an update, every tracked hypothesis's points are points of the new frame (the confirmed
// surface resampled on the new frame's grid, then the candidates), so each point knows the pixel
// it is seen at now: the next push's change test and the evaluation's projection (§6.1.1) use them.
//
// Speed: relocalization's global search costs most. Hypotheses are relocalized largest first, and
// each one first tries the motions already verified in this push (several hypotheses on one
// object, or objects moved together, share a motion) -- one ICP run each -- before the search.

#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "nudge/core/rgbd_frame.hpp"
#include "nudge/geometry/clustering.hpp"
#include "nudge/geometry/point_cloud.hpp"
#include "nudge/hypotheses/object_hypothesis.hpp"
#include "nudge/segmentation/change_detector.hpp"
#include "nudge/segmentation/relocalizer.hpp"
#include "nudge/segmentation/verification.hpp"

namespace nudge {

class KdTree3f;

/// Options of InteractiveSegmenter.
struct SegmenterConfig {
  /// Scene clouds of the frames after each push; stride 2 as the hypotheses (§3.1.5), so a point
  /// stands for a 2x2 pixel block and a push is analysed in well under a second.
  CloudConfig cloud = [] {
    CloudConfig c;
    c.pixel_stride = 2;
    return c;
  }();
  ChangeDetectorConfig change;      ///< §3.3.1
  RelocalizerConfig relocalizer;    ///< §3.3.3
  VerificationConfig verification;  ///< §3.3.4, §3.4.1
  /// For a hypothesis with confirmed points, verification (§3.3.4) asks only this fraction of its
  /// moved points to lie in changed pixels (verification.min_changed_fraction for the others):
  /// a large uniformly coloured object moved by less than its size changes only along its border
  /// (a pitcher slid by 3 cm: 47 % of its points in changed pixels).
  double tracked_min_changed_fraction = 0.25;
  /// The motion is estimated (relocalization and its refinement) from at most this many of a
  /// hypothesis's points, evenly thinned; every point is then verified with it. A segmented
  /// object grows to 3 000-7 000 points at stride 2, and each ICP iteration costs one 7-D
  /// nearest-neighbour query per point; 1 500 points fix a rigid motion to well under a
  /// millimetre.
  int max_motion_points = 1500;
  /// Global searches (§3.3.3) per push for hypotheses nothing has confirmed yet, largest first;
  /// the smaller ones only try the motions found so far in the push (each as it is, then one ICP
  /// run from it). A search costs ~0.2-0.35 s; the first push finds 10-20 initial hypotheses in
  /// changed regions, most of them on the pushed object (fitted by its motion) or partly covered
  /// static neighbours.
  /// Confirmed (tracked) hypotheses are always searched.
  int max_global_searches = 3;
  /// A hypothesis is relocalized only when at least this fraction of its points lie in changed
  /// pixels (§3.3.1: "more than half").
  double min_changed_fraction = 0.5;
  /// A point of a moved hypothesis is not confirmed when, unmoved, it still finds a scene point
  /// within this distance [m] of a matching colour: it is support surface or a part of an object
  /// that did not move, which would match after any motion along its own surface. 4 mm is ~2x
  /// the depth noise at 0.6-0.8 m plus the grid spacing, and well below the 2 cm least motion.
  double static_match_max_cartesian_m = 0.004;
  /// A changed scene point of the new frame is confirmed when a confirmed point of the
  /// hypothesis, moved by the verified motion, lies within this distance [m] with a matching
  /// colour: 5 mm is ~2 grid spacings at stride 2 and 0.6-0.8 m (2.1-2.8 mm), so the confirmed
  /// surface is resampled densely on the new frame's grid, and below the verification's match
  /// radius (1 cm), so it does not grow by itself.
  double resample_radius_m = 0.005;
  /// Extension (§3.4.1 "close to one of the verified points"): candidates are grown from the
  /// confirmed points over the surface, up to this path length [m] per push. 8 cm lets a
  /// hypothesis on one face of a 15-20 cm box reach most of it in one push; the candidates are
  /// then verified (or dropped) by the next push.
  double extension_reach_m = 0.08;
  /// ... across links between neighbouring grid cells no longer than this [m]: 6 mm is ~2.5 grid
  /// spacings at stride 2 and 0.6-0.8 m plus depth noise, so the growth follows a surface (and
  /// turns around convex edges) but stops at the depth jump to a neighbouring object, where the
  /// thesis's plain distance criterion would step over a gap of up to its radius.
  double extension_max_step_m = 0.006;
  /// Beyond the thesis, which verifies every candidate by the next push: a candidate is
  /// confirmed by the push that found it when that push already shows it moved with the object
  /// -- the per-point test above run backwards in time. Moved back by the inverse motion, it
  /// matches the last frame before the push (within verification.match_max_cartesian_m, with a
  /// matching colour), and the new frame has no matching point at that old place (within
  /// static_match_max_cartesian_m): the surface was there before and has left. A candidate whose
  /// old place was hidden, or matched nothing, waits for the next push as in the thesis. One
  /// that another motion of the same push (not within 1 cm / 5 deg of this one) explains as
  /// well is dropped: a rotationally symmetric bowl of one colour, shoved along by the pushed
  /// drill, matched the drill's motion by chance. Growth and this test alternate up to this many
  /// rounds per push, each growing from the points the last one confirmed (the last growth gives
  /// the candidates); 0 = the thesis (no candidate is confirmed before the next push).
  /// Off by default. eval segmentation with 3 rounds, F1 after 1 / 2 / 3 pushes: YCB heaps 1-20
  /// 0.781 / 0.850 / 0.875 (0.736 / 0.878 / 0.914 without), heaps 21-40 0.721 / 0.781 / 0.830
  /// (0.687 / 0.821 / 0.830). By the second push the next-push verification has confirmed the
  /// same parts, and the wider first extension lets in more of a neighbour moved alongside
  /// (precision 0.89 instead of 0.94 after 3 pushes on heaps 1-20). Worth it when only one push
  /// can be made.
  int backward_verification_rounds = 0;
  /// Beyond the thesis, which verifies a motion by the match and the change only (§3.3.4): with a
  /// support plane set (setSupportPlane()), a motion is rejected when it moves more than
  /// max_into_support_fraction of the hypothesis's material into the support -- each point taken
  /// support_inside_depth_m behind the surface along the camera ray, and counted when the motion
  /// puts it more than support_margin_m below the plane (fractionMovedIntoSupport()). A rigid
  /// object pushed over a table cannot sink into it, but colour ICP can lay its seen top onto a
  /// table patch of like colour inside the region it left (YCB heap 9: a lying bleach bottle
  /// moved 5 cm down onto the table, then abandoned as flat). 1.5 cm as the recognizer's
  /// inside_depth_m; the 5 mm margin is 2-3 sigma of the depth noise at 0.6-0.8 m plus the
  /// plane's fit; a correct pose leaves only the points within about 1 cm of the object's bottom
  /// edge low. A negative margin disables the test.
  double support_inside_depth_m = 0.015;
  double support_margin_m = 0.005;
  double max_into_support_fraction = 0.3;
  /// Two hypotheses overlap when this fraction of the smaller one's points are also points of the
  /// larger one (the same scene points after the snap); the one with fewer confirmed points is
  /// then dropped (§3.4.2).
  double merge_overlap = 0.5;
  /// A tracked hypothesis with fewer confirmed points than this after a push is dropped: a rigid
  /// fit on fewer is noise.
  int min_confirmed_points = 30;
  /// Clustering of the unexplained changed scene points into new hypotheses (§3.3.1).
  ClusterConfig new_hypothesis_clustering = [] {
    ClusterConfig c;
    c.tolerance_m = 0.01;
    c.min_size = 60;
    c.neighbor_radius_cells = 2;
    return c;
  }();
  /// New hypotheses from changed regions are kept only when their bounding box is at least this
  /// large along its largest side [m] (the hypothesis generator's min_extent_m) ...
  double new_hypothesis_min_extent_m = 0.02;
  /// ... and at most this large (max_extent_m there).
  double new_hypothesis_max_extent_m = 0.30;
  /// At most this many new hypotheses per push, largest first.
  int max_new_hypotheses = 8;
  /// Threads of the relocalization and verification; 0 = all. Results do not depend on it.
  int num_threads = 0;
  /// Seed of the relocalizer's random subsets; each push draws from a generator split off it.
  std::uint64_t seed = 1;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// One hypothesis followed over the pushes.
struct TrackedHypothesis {
  int id = 0;  ///< unique within the segmenter, never reused
  /// Where it came from: the initial hypothesis's cue ("color_region", "plane", ...) or
  /// "changed_region" for one made from an unexplained changed region (§3.3.1).
  std::string origin;
  int initial_id = -1;  ///< ObjectHypothesis::id of the initial hypothesis, -1 if none
  /// Its points in W where the object is now; the first num_confirmed are confirmed (§3.4.1), the
  /// rest candidates to be verified by the next push. Pixels are those of the latest frame.
  PointCloud points;
  int num_confirmed = 0;
  int times_moved = 0;      ///< pushes whose motion of it was verified
  int last_moved_push = -1;  ///< index of the last such push, -1 if none
  /// Motion since it was first seen: X_now_first maps its points of that frame to now (W to W).
  Eigen::Isometry3d X_now_first = Eigen::Isometry3d::Identity();

  int numCandidates() const { return static_cast<int>(points.size()) - num_confirmed; }
  /// The confirmed points only (what the evaluation of §6.1.1 projects).
  PointCloud confirmed() const;
};

/// What happened to one hypothesis in one push.
struct HypothesisUpdate {
  enum class Status {
    kMoved,         ///< relocalized and verified: confirmed points and candidates updated
    kNotInChange,   ///< fewer than min_changed_fraction of its points changed: dropped (kept
                    ///< unchanged when no hypothesis at all moved in the push)
    kNotFound,      ///< relocalization found no alignment: dropped
    kRejected,      ///< relocalized, but verification (§3.3.4) failed: dropped
    kTooFewPoints,  ///< verified, but too few points were confirmed: dropped
    kOverlapped,    ///< moved, but overlapped one with more confirmed points: dropped
  };
  int id = 0;
  Status status = Status::kNotInChange;
  std::string reason;            ///< one line: why, with the numbers
  double changed_fraction = 0;   ///< of its points before the push
  Eigen::Isometry3d X_new_old = Eigen::Isometry3d::Identity();  ///< the estimated motion (W)
  double translation_m = 0.0;    ///< of its centroid
  double rotation_deg = 0.0;
  int num_confirmed = 0;         ///< after the push
  int num_candidates = 0;        ///< after the push
  /// Of num_confirmed, the candidates grown in this push and confirmed by it (backward
  /// verification, SegmenterConfig::backward_verification_rounds).
  int num_confirmed_backward = 0;
  bool from_previous_motion = false;  ///< the motion of another hypothesis of this push fitted
  bool from_old_pose = false;         ///< ICP from the old pose found the motion; no global search
};

const char* toString(HypothesisUpdate::Status status);

/// Milliseconds per step of one push's analysis.
struct SegmenterTimings {
  double cloud_ms = 0.0;       ///< the new frame's cloud and ICP target (KD-tree)
  double change_ms = 0.0;      ///< change detection
  double relocalize_ms = 0.0;  ///< relocalization of all hypotheses (§3.3.3)
  double refine_ms = 0.0;      ///< verification, re-estimation, extension, new hypotheses, merging
  double total_ms = 0.0;
};

/// Outcome of InteractiveSegmenter::update().
struct PushUpdate {
  int push_index = 0;  ///< 0 for the first push analysed
  ChangeResult change;
  /// False when the whole scene is unchanged (§3.3.1): nothing was updated.
  bool scene_changed = false;
  std::vector<HypothesisUpdate> updates;  ///< one per hypothesis tracked before the push
  int num_new_hypotheses = 0;             ///< made from unexplained changed regions
  int selected_id = -1;                   ///< see InteractiveSegmenter::selected(); -1 = none
  SegmenterTimings ms;
  std::string message;  ///< one-line summary
};

/// The tracked hypotheses and the per-push analysis (see the file comment).
class InteractiveSegmenter {
 public:
  /// Throws nudge::Error if `config` is invalid.
  explicit InteractiveSegmenter(const SegmenterConfig& config = {});

  /// Replaces all tracked hypotheses by the initial ones of §3.1 (none confirmed yet).
  void setInitialHypotheses(const std::vector<ObjectHypothesis>& hypotheses);
  /// Adds a frame recorded before the next push (§3.3.1: n = 5). Throws nudge::Error for a frame
  /// of another size than the first or without a camera pose.
  void addBackground(const RgbdFrame& frame);
  int numBackgroundFrames() const { return detector_.numBackgroundFrames(); }

  /// Analyses the frame after a push whose horizontal direction was `push_direction_W` (zero if
  /// unknown) against the background frames added since the last update, which are then
  /// forgotten. Throws nudge::Error with too few background frames or a frame of another size.
  PushUpdate update(const RgbdFrame& after, const Eigen::Vector3d& push_direction_W);

  /// The plane the objects rest on (n_x, n_y, n_z, d; n^T p + d = height above it), for the
  /// support test of SegmenterConfig::support_margin_m; zero = none (the test is off). Kept
  /// across setInitialHypotheses().
  void setSupportPlane(const Eigen::Vector4d& support_W) { support_W_ = support_W; }
  /// Objects not to segment (a pipeline's earlier attempts; empty = none): a tracked hypothesis
  /// whose points, taken back to where it was first seen (X_now_first^-1), have at least `share`
  /// of them within `radius_m` of `points_W` is never selected. Kept across
  /// setInitialHypotheses().
  void setExcluded(const std::vector<Eigen::Vector3f>& points_W, double radius_m, double share);
  /// Excludes a tracked hypothesis from now on (e.g. an object found too wide to grasp): its
  /// points where first seen and where it is now join the excluded points. No-op if `id` is not
  /// tracked; needs setExcluded() to have set radius and share.
  void exclude(int id);
  /// Whether `t` lies on the excluded points (see setExcluded()).
  bool isExcluded(const TrackedHypothesis& t) const;
  /// Whether points seen now (e.g. an initial hypothesis's) lie on them.
  bool isExcluded(const std::vector<Eigen::Vector3f>& points_W) const;

  const std::vector<TrackedHypothesis>& hypotheses() const { return tracks_; }
  /// The hypothesis being segmented: the one selected after the last update while it is still
  /// tracked (§3.4.2: "the robot only wants to segment and learn one object at a time"), else the
  /// one with the most confirmed points (ties: the lower id); never an excluded one; nullptr if
  /// none has any.
  const TrackedHypothesis* selected() const;
  /// A tracked hypothesis as an ObjectHypothesis for push planning: all its points, confirmed
  /// and candidates (the candidates cover the parts of the object the confirmed points do not
  /// yet, so the push starts clear of the whole object).
  static ObjectHypothesis toObjectHypothesis(const TrackedHypothesis& t);
  int pushesAnalysed() const { return num_updates_; }
  const SegmenterConfig& config() const { return config_; }

 private:
  SegmenterConfig config_;
  ChangeDetector detector_;
  std::vector<TrackedHypothesis> tracks_;
  int next_id_ = 0;
  int focus_id_ = -1;  ///< the selected hypothesis after the last update, -1 = none yet
  Eigen::Vector4d support_W_ = Eigen::Vector4d::Zero();  ///< setSupportPlane(); zero = none
  std::vector<Eigen::Vector3f> excluded_points_W_;
  std::shared_ptr<const KdTree3f> excluded_;  ///< over excluded_points_W_; null = none
  double excluded_radius_m_ = 0.0, excluded_share_ = 1.0;
  int num_updates_ = 0;
  Rng rng_;
  /// The first background frame's camera (pixels of the tracked points refer to it).
  CameraModel background_camera_;
  Eigen::Isometry3d background_X_WC_ = Eigen::Isometry3d::Identity();
  /// The last background frame added (a deep copy): the scene before the push, for the
  /// backward verification of candidates; kept only when that is on.
  RgbdFrame last_background_;
};

}  // namespace nudge
