#pragma once
// Symmetry-based shape completion (thesis ch. 4, after Bohg et al. 2011): the segmented object,
// usually seen from one side only, is mirrored on the most plausible symmetry plane, its sides are
// closed by interpolation between edge points and their mirror images, and a bottom is added on
// the support plane, so that a grasp planner gets a shape as complete as possible.
//
// Steps (each timed in CompletionResult::ms):
// 1. Support planes (§4.1.1, support_planes.hpp): the best 10 planes near the object, or the one
//    the caller gives (CompletionInput::support_R).
// 2. Symmetry plane candidates (§4.1.2): perpendicular to each support plane; the first contains
//    the support normal and the principal axis of the projected object more orthogonal to the view
//    direction; shifted along the projected view axis between the 0.1 and 0.9 quantiles of the
//    object, rotated up to +-45 deg about the support normal (20 positions x 10 orientations).
// 3. Mirroring (§4.1.3, mirrorPoint) and rating (§4.1.4) of every candidate; the best is used.
// 4. Sides (§4.2.1): edge points of horizontal slices (in the camera's image plane), joined to
//    their mirror images by points every d (the mean nearest-neighbour distance).
// 5. Bottom (§4.2.2): the points within 3 d of the support plane, their 2-D convex hull filled on
//    a d grid, bottom points that the camera would have seen removed.
//
// Choices where the thesis is silent or that go beyond it (fields of SymmetryCompletionConfig):
// - Visibility is judged against the whole depth image, not only the object's mask: a mirrored
//   point outside the object's (closed) mask contradicts the view only if the camera saw past it,
//   i.e. the observed surface there is not in front of it. In a heap a neighbour in front of the
//   object hides its flank, and the thesis's test would reject every plane that completes it.
// - In the mask, "in front of / within / behind" compares the point's depth with the object's own
//   depth at that pixel (a z-buffer of the object points), rather than with its nearest
//   neighbour's: the nearest neighbour of a point behind a slanted surface can be nearer to the
//   camera than the surface point on the same ray.
// - Several views (§6.2.3 asks for it; e.g. the views of the pushes, with the object's motion
//   between them): their points are fused in one frame and a mirrored point contradicting any of
//   them counts as contradicting.
// - The gap between the lowest completed points and the support, unseen from above, is closed by
//   vertical lines where no view contradicts them (max_support_gap_m), before the bottom is added.
// - Mirrored and side points that contradict a view, and mirrored points below the support plane,
//   are dropped from the result: they lie in space the camera saw to be free.
// - The rating uses a subsample of the points (max_rating_points): it decides a plane, the
//   mirrored result uses every point.
// - The chosen pair maximizes symmetry rating - support_rating_weight * support rating, so that of
//   two parallel support planes with the same symmetry rating the better supported one wins.
//
// Frames: every point is in one reference frame R, normally the world frame W at the time of the
// principal view (views[0]). A view taken earlier, before the object was pushed, carries X_RW:
// where its world coordinates of the object are now (the segmentation's X_now_first composed with
// that view's inverse).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <vector>

#include "nudge/core/camera_model.hpp"
#include "nudge/geometry/point_cloud.hpp"
#include "nudge/shape/support_planes.hpp"

namespace nudge {

/// The mirror image of p on the plane through c with normal n (§4.1.3):
/// p' = p - 2 ((p - c) . n / (n . n)) n. n need not be unit length.
inline Eigen::Vector3d mirrorPoint(const Eigen::Vector3d& p, const Eigen::Vector3d& c,
                                   const Eigen::Vector3d& n) {
  return p - 2.0 * ((p - c).dot(n) / n.dot(n)) * n;
}

/// One view of the object: its points and the depth image they were seen in.
struct CompletionView {
  /// The object's points in this view's world frame (colours kept in the result).
  PointCloud object_W;
  /// The whole frame's depth (CV_32FC1, metres along the optical axis, 0 = invalid), for the
  /// visibility tests; may be empty, then only the object's own mask is used (as the thesis).
  cv::Mat depth_m;
  CameraModel camera;                                       ///< intrinsics of that frame
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();  ///< camera pose of that frame
  /// Maps this view's world coordinates of the object into the reference frame R (identity for
  /// the principal view; the object's motion since this view for earlier ones).
  Eigen::Isometry3d X_RW = Eigen::Isometry3d::Identity();
};

/// What completeShape() works on.
struct CompletionInput {
  /// views[0] is the principal view: its camera gives the view direction (§4.1.2) and the image
  /// plane for the sides (§4.2.1). At least one view.
  std::vector<CompletionView> views;
  /// Scene points around the object in R (e.g. the principal frame's cloud; the object's own
  /// points may be included, they are removed), for the support planes.
  std::vector<Eigen::Vector3f> scene_R;
  Eigen::Vector3d gravity_R{0.0, 0.0, -1.0};  ///< direction of gravity in R (any length)
  /// The surface the object stands on, if the caller knows it better than §4.1.1's search can
  /// (a robot that found the plane under the object, robot/pipeline.hpp): the search is then
  /// skipped and the symmetry planes are sought over this plane alone. Its normal may point
  /// either way (it is turned against gravity). In a heap the search's best plane, chosen for the
  /// symmetry it allows, is often a neighbour's face through the object or its top beside it,
  /// and the mirrored points, sides and bottom then follow that plane instead of the table.
  std::optional<Plane> support_R;
};

/// Options of completeShape(). Defaults are the thesis's unless the comment says otherwise.
struct SymmetryCompletionConfig {
  SupportPlaneConfig support;  ///< §4.1.1
  /// Symmetry plane samples per support plane (§4.1.2, §6.2.2: 20 x 10 per plane, 2000 in all,
  /// where the quality saturates).
  int num_positions = 20;
  int num_orientations = 10;
  double max_rotation_deg = 45.0;  ///< rotations about the support normal in [-45, 45) [deg]
  /// The positions span these quantiles of the object along the projected view axis.
  double position_quantile_low = 0.1;
  double position_quantile_high = 0.9;
  /// (Ours) The far end of the positions is moved back by this fraction of the object's width
  /// across the view (0 = thesis): an object seen edge-on (a bottle's narrow side, a block's
  /// edge) shows a thin front whose depth quantiles all lie before its centre. Measured on the
  /// YCB gt-mask evaluation (seeds 1 and 21, 40 views): 0 gives silhouette IoU 0.850 / 0.846,
  /// 0.25 gives 0.848 / 0.854 and keeps every object within 15 mm, 0.5 gives 0.843 / 0.870 but
  /// lets one block through at 21 mm.
  double position_extension = 0.25;
  /// Points used to rate a candidate (a deterministic subsample): 500 rate as well as 3000 (the
  /// rating is a mean) at a sixth of the time.
  int max_rating_points = 500;
  /// Visibility images are kept at 1/visibility_downscale of the frame's resolution: 4 gives
  /// 160x120 cells of ~4 mm at 70 cm, finer than the object's point spacing at stride 2.
  int visibility_downscale = 4;
  /// The projected object mask is closed with a disc of this radius [cells] (§4.1.4 "closing it
  /// using morphological operations"): 2 cells bridge the gaps between points of a stride-2
  /// segmentation and small holes of missing depth.
  int mask_close_cells = 2;
  /// Depth tolerance of "coincides with / in front of" and of "below the support" [m]: depth noise
  /// at 70 cm plus half the point spacing.
  double depth_tolerance_m = 0.008;
  /// Rating (§4.1.4): a point that coincides with or lies behind the original points adds
  /// consistent_score (the thesis gives both the same weight); one in front, beside (and seen
  /// past) or below the support subtracts weight * distance, the distance capped at
  /// max_violation_m so that one stray point cannot outweigh the rest. 100 / m: a point 1 cm off
  /// costs as much as one consistent point gains.
  double consistent_score = 1.0;
  /// What a point behind the original points (or hidden by a nearer surface) adds. The thesis
  /// gives it consistent_score's weight, and so does nudge: 0.5 (preferring planes whose images
  /// overlap the seen surface) measured worse on the YCB gt-mask evaluation, silhouette IoU
  /// 0.827 / 0.831 against 0.848 / 0.854 on seeds 1 / 21.
  double behind_score = 1.0;
  double violation_weight_per_m = 100.0;
  double below_weight_per_m = 100.0;
  double max_violation_m = 0.05;
  /// Weight of the support plane's own rating in the final choice (ours; 0 = thesis).
  double support_rating_weight = 0.5;
  /// Drop mirrored and side points that contradict a view (ours; false = thesis).
  bool drop_contradicted = true;
  bool add_sides = true;   ///< §4.2.1
  bool add_bottom = true;  ///< §4.2.2
  /// Side slices are at least this many d high, edge points within this many d of the extreme
  /// point, bottom points within this many d of the support (§4.2.1: 2 d, d; §4.2.2: 3 d).
  double side_slice_factor = 2.0;
  double side_edge_factor = 1.0;
  double bottom_band_factor = 3.0;
  /// (Ours) When the completed shape's lowest points (1 % quantile) stay more than
  /// bottom_band_factor d above the support but at most this far [m], the gap is closed by vertical
  /// lines every d down from the lowest band, keeping only points no view contradicts; 0 = off
  /// (thesis). The object stands on the support, and a camera above it cannot see the last
  /// centimetres above the table behind a box's front edge or under a ball's bulge: without this,
  /// 6 of 20 YCB objects got no bottom at all. 4 cm: the lowest part of an object seen from 40-50 deg
  /// above; beyond, the object more likely rests on something not found as a support plane.
  double max_support_gap_m = 0.04;
  /// Remove bottom points a view would have seen (§4.2.2).
  bool remove_visible_bottom = true;
  /// Stray points are removed first: the object's points are split into connected components
  /// (links shorter than outlier_link_m) and components smaller than outlier_min_fraction of the
  /// largest are dropped. Depth pixels on an object's outline mix object and background depth
  /// (flying pixels) and a mask that includes them puts points far behind the object, which would
  /// stretch the bottom's hull and the sides. 1 cm links keep a surface seen at a slant together;
  /// 5 % keeps an object split in two by an occluder.
  double outlier_link_m = 0.01;
  double outlier_min_fraction = 0.05;
  /// Fused views are thinned on a voxel grid of this size [m] (one point per cell), so that an
  /// area seen twice does not count twice in the rating; single views are used as they are.
  double fusion_voxel_m = 0.003;
  /// Fewer valid object points than this give kTooFewPoints (a 30-point object cannot show a
  /// symmetry).
  int min_points = 30;
  /// Threads rating the candidates; 0 = all hardware threads. Results do not depend on it.
  int num_threads = 0;
  /// Empty if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// What each point of the completed shape is (§4.2, Figure 4.3).
enum class PointCategory : std::uint8_t { kOriginal = 0, kMirrored = 1, kSide = 2, kBottom = 3 };

/// The colour Figure 4.3 gives a category: original red, mirrored green, sides dark blue, bottom
/// light blue.
Rgb8 categoryColor(PointCategory category);
/// "original", "mirrored", "side", "bottom".
const char* categoryName(PointCategory category);

/// The chosen symmetry plane.
struct SymmetryPlane {
  Eigen::Vector3d point_R = Eigen::Vector3d::Zero();     ///< a point on the plane
  Eigen::Vector3d normal_R = Eigen::Vector3d::UnitX();   ///< unit normal
  int support_index = -1;   ///< index into CompletionResult::support.planes
  double offset_m = 0.0;    ///< shift along the projected view axis from the object centre
  double rotation_deg = 0;  ///< rotation about the support normal from the first candidate
  double rating = 0.0;      ///< §4.1.4 rating, normalized by the number of points
};

/// kNotRun: a result no completion has filled in (a pipeline attempt that ended before it).
enum class CompletionStatus { kNotRun, kCompleted, kTooFewPoints, kNoSupportPlane, kDegenerate };
const char* toString(CompletionStatus status);

/// Milliseconds per step (the columns of Table 6.2).
struct CompletionTimings {
  double support = 0.0;       ///< support planes
  double symmetry = 0.0;      ///< candidates, rating, mirroring
  double sides_bottom = 0.0;  ///< sides and bottom
  double total = 0.0;         ///< everything, input preparation included
};

/// Outcome of completeShape().
struct CompletionResult {
  CompletionStatus status = CompletionStatus::kNotRun;
  std::string message;  ///< why it failed; empty when completed
  /// The completed shape in R: the original points first, then mirrored, sides, bottom.
  std::vector<Eigen::Vector3f> points_R;
  std::vector<PointCategory> categories;  ///< one per point
  std::vector<Rgb8> colors;  ///< the object's colour (mirrored and sides: of their source point)
  SupportPlaneResult support;  ///< the kept support planes
  SymmetryPlane symmetry;      ///< the chosen plane (support_index -1 if none)
  int num_candidates = 0;      ///< symmetry planes rated
  double mean_spacing_m = 0.0;  ///< d, mean nearest-neighbour distance of the original points
  int num_original = 0, num_mirrored = 0, num_side = 0, num_bottom = 0;
  int num_outliers = 0;  ///< input points dropped as stray (outlier_link_m)
  CompletionTimings ms;
  /// The result as a point cloud coloured by category (Figure 4.3), for PLY output.
  PointCloud categoryCloud() const;
  /// The result with the object's colours.
  PointCloud colorCloud() const;
};

/// Completes the object's shape (ch. 4). Throws nudge::Error for an invalid config or input
/// (no views, a depth image of the wrong type or size, an invalid camera); returns a status with
/// a message for data it cannot complete (too few points, no support plane, collinear points).
/// Non-finite object points are skipped.
CompletionResult completeShape(const CompletionInput& input,
                               const SymmetryCompletionConfig& config = {});

/// The §4.1.4 rating of one symmetry plane (point c, normal n) over `support` for `input`, as
/// completeShape() computes it for its candidates (for tests and for inspecting a choice).
double rateSymmetryPlane(const CompletionInput& input, const Plane& support,
                         const Eigen::Vector3d& c, const Eigen::Vector3d& n,
                         const SymmetryCompletionConfig& config = {});

}  // namespace nudge
