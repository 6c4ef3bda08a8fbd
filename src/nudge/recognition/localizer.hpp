#pragma once
// Recognition and localization of a learned object (thesis §3.5, evaluated in §6.1.3): "The
// localization is performed in exactly the same way as the relocalization of an object hypothesis
// after pushing: All image regions with a similar color histogram are determined, and around each
// of them several instances of ICP are started. The result with the smallest mean cartesian and
// color distance is selected, and if the error is below a threshold, it is accepted". Multi-view:
// "Using all of them simultaneously for localization, and choosing the best match as the result,
// allows for multi-view object recognition."
//
// So a view is localized by segmentation/relocalizer.hpp's relocalize() without a prior: the whole
// image counts as changed (no change detector, every window scores by its colour histogram
// alone), there is no push direction, and the view is first moved, by a translation, to where it
// lay in front of its own camera but now in front of the new camera (its projected size and the
// windows' scales then fit the new image, and the vertical axis of the starts stays vertical).
//
// The match error. The ICP's own mean error covers only the pairs it kept (trimmed, within
// 1.5 cm), which a wrong object can make small on a patch of similar colour. The error that is
// thresholded is therefore computed over the whole view at the final pose, with the points that
// the new image cannot show left out: each point is projected into the new camera and compared
// with the scene's depth there --
//   * below the support surface (the table) by more than below_support_margin_m, or with the
//     object's inside there (inside_depth_m behind the point against its normal): in solid
//     matter, a contradiction whether the camera could see it or not: cost = max_match_distance_m;
//   * in front of the observed surface by more than occlusion_margin_m: the view claims matter
//     where the camera sees through free space, a contradiction: cost = max_match_distance_m;
//   * behind it by more than occlusion_margin_m: hidden (by clutter, or by the object itself in
//     its new pose, a face turned away): not counted;
//   * facing away from the new camera (its normal, back_facing_cos): hidden by the object's own
//     body: not counted;
//   * otherwise: its joint (position + colour) distance to the nearest scene point
//     (verification.hpp's matchToScene, the colour weights of colored ICP), truncated at
//     max_match_distance_m.
// The error is the mean cost of the counted points; a pose that hides more than
// 1 - min_visible_fraction of the view is not a match (error = max_match_distance_m).
//
// Resting states. The starts of the search turn a view about the vertical only, but a push often
// topples a tall box or bottle, so a model's views may show it lying and a new scene standing.
// A view is therefore also searched in every other resting state the object was seen in while
// learning (the known transforms between views give them) and, optionally, tipped onto a side;
// the state with the least match error wins.


#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "nudge/core/rgbd_frame.hpp"
#include "nudge/geometry/colored_icp.hpp"
#include "nudge/geometry/kdtree.hpp"
#include "nudge/geometry/point_cloud.hpp"
#include "nudge/recognition/object_model.hpp"
#include "nudge/segmentation/relocalizer.hpp"

namespace nudge {

/// Options of localize().
struct LocalizerConfig {
  /// The scene cloud: stride 2 as the segmenter's (§3.1.5; ~4 mm spacing at 0.7 m, 4x fewer points
  /// for the KD-tree).
  CloudConfig cloud = [] {
    CloudConfig c;
    c.pixel_stride = 2;
    return c;
  }();
  /// The global search per view (relocalize()). Changed from the relocalizer's defaults:
  /// no rotation prior (a learned object may lie in any orientation; the prior favours the
  /// orientation it was learned in), no old pose and no push offsets (the view's place in the
  /// learning scene means nothing in the new one), and 400 instead of 600 points per start:
  /// the ~65 starts' ICP is 3/4 of the cost of a view (localizer_bench: 860 -> 600 ms per view on
  /// one loaded core, the pose unchanged), and the localizer refines the best starts anyway;
  /// approximate neighbours in the coarse iterations (search_coarse_nn_eps 0.5). Without the old
  /// pose and with the approximation, the eval's frames give F1 0.847 / 0.860 / 0.867 with 1 / 2 /
  /// 3 views instead of 0.854 / 0.860 / 0.873 (one banana of 190 scenes had been found from its
  /// old place in the image only), at 416 instead of 577 ms per view (localizer_bench).
  RelocalizerConfig search = [] {
    RelocalizerConfig c;
    c.rotation_prior_m_per_rad = 0.0;
    c.search_max_points = 400;
    c.push_offsets_m.clear();
    c.check_old_pose = false;
    c.search_coarse_nn_eps = 0.5;
    // The whole scene in the coarse iterations, as the figures above were measured; the
    // segmenter's thinned scene (search_coarse_stride 3) is not evaluated for recognition yet.
    c.search_coarse_stride = 1;
    return c;
  }();
  /// Truncation of a point's joint distance in the match error [m]: the relocalizer's
  /// refinement radius (1.5 cm, ~8 sigma of the depth noise), so that correct and wrong poses are
  /// measured on the same scale.
  double max_match_distance_m = 0.015;
  /// Brightness weight of the match error [m per full brightness range] (colored ICP's
  /// brightness_distance_m, 4.5 cm, applies to the search). The error compares a view with a
  /// scene under other lighting -- the simulator draws light direction and intensity per scene,
  /// as a robot meets other rooms and times of day -- and brightness follows the light, while
  /// normalized RGB (the chromaticity weight, kept) hardly does.
  double match_brightness_distance_m = 0.0;
  /// A point counts as hidden or as contradicting free space when it lies this far behind or in
  /// front of the observed depth [m]: 1 cm is 5-8 sigma of the rgbd depth noise at 0.6-0.8 m plus
  /// the 2-4 mm grid spacing (as VerificationConfig::match_max_cartesian_m).
  double occlusion_margin_m = 0.01;
  /// Below this fraction of counted (not hidden) view points the pose is no match: a wrong pose
  /// can bury most of the view behind a surface. 0.3: an object turned by 90 deg still shows
  /// about half of a view's faces, partly occluded by clutter.
  double min_visible_fraction = 0.3;
  /// A point more than this below the scene's support surface (the table, found as the
  /// pushability filter finds it, frameSupportPlane()) is inside solid material: it counts as a
  /// contradiction, like one in free space, although the camera cannot see it [m]. Without this a
  /// view laid flat onto the table -- the top of a can, a face of a box -- matches the table's
  /// own surface and hides the rest of the object below it. Negative disables the test.
  double below_support_margin_m = 0.01;
  /// The test takes each point this far inside the object, behind its surface against its
  /// normal (estimated on the view, facing the camera it was learned by) [m]: a face laid onto
  /// the table with its outside up has its inside below, while a side standing on the table
  /// keeps its inside level with it. 1.5 cm: a face up must lie 5 mm above the table to pass,
  /// which the flattest YCB object lying down (the scissors, ~1 cm) does. 0 tests the points.
  double inside_depth_m = 0.015;
  /// A view point whose normal makes a cosine below this with the direction to the new camera
  /// faces away from it: hidden by the object's own body, not counted (unless in free space).
  /// A face put upside down onto a surface of its colour -- a box's side onto a table of its
  /// wood -- then shows nothing and fails min_visible_fraction. -0.2 (101 deg) leaves the sides
  /// seen edge-on, whose normals scatter about 90 deg, counted.
  double back_facing_cos = -0.2;
  /// Estimate the view's normals (k nearest neighbours, facing the camera it was learned by) for
  /// the inside and back-facing tests; without them the tests use the points alone.
  bool view_normals = true;
  /// A view is recognized when its match error is at most this [m]. The right object at the
  /// right pose gives 2-6 mm (depth noise, grid spacing, faces the view shows differently; up to
  /// 10 mm for large boxes seen from other sides), the best wrong match 2-15 mm; the frames of
  /// `nudge eval recognition` (19 learned YCB objects, 5 scenes with and 5 without each) have
  /// their best F1 at 4.75-5 mm with 1-5 views (0.873 with 3; 0.860 at 5.5 mm). The default
  /// sits a little above, as a bottle found lying in the state of a standing view, or the other
  /// way round, gives 5.1-5.3 mm (localizer_test, other scenes); a user may sweep it.
  double accept_max_error_m = 0.0055;
  /// Try each view also in the other resting states the object was seen in while learning: a
  /// tall box or bottle that fell over during a push has views of it lying, which the search
  /// (turns about the vertical only) cannot align with the object standing, and the other way
  /// round. The known transforms between views (ObjectView::X_MV) give those states; each costs
  /// one more search.
  bool try_resting_states = true;
  /// Two states are one when their up directions differ by less than this [rad] (30 deg: the
  /// starts about the vertical converge from within ~30 deg, colored_icp_test).
  double min_resting_state_tilt_rad = 0.5236;
  /// Try each view also tipped onto a side (+-90 deg about each of its horizontal principal
  /// axes): the first push often topples a tall box or bottle, so that every view shows it lying
  /// while a new scene has it standing, or the other way round. The tipped views are searched in
  /// the tipped_windows best colour windows only.
  bool try_tipped_states = true;
  int tipped_windows = 2;
  /// Views with more points are thinned to about this many (every k-th point, in grid order, so
  /// evenly over the view) for the search and its refinement; the match error uses all points.
  /// The refinement's ICP runs on every point of the view, and a large box seen from 0.7 m has
  /// 5 000+ points at stride 2: thinned to 1 500 (an ~8 mm spacing, twice the cloud's) the pose
  /// is the same within 1 mm (localizer_test) at a third of the cost (localizer_bench).
  int max_view_points = 1500;
  /// Views with fewer points are skipped (the relocalizer needs min_inliers pairs).
  int min_view_points = 30;
  /// Seed of the search subsets (each view draws from its own generator: results do not depend
  /// on which views are tried).
  std::uint64_t seed = 1;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// A new frame prepared for localization: its cloud and the two KD-trees (joint position-colour
/// for ICP, cartesian for the match error), built once for all views and models.
class LocalizationScene {
 public:
  /// Builds the cloud of `frame` with config.cloud and the trees. Throws nudge::Error for an
  /// invalid config or frame.
  LocalizationScene(const RgbdFrame& frame, const LocalizerConfig& config);
  const OrganizedCloud& cloud() const { return cloud_; }       ///< the scene cloud (in W)
  const ColoredIcpTarget& target() const { return *target_; }  ///< for colored ICP
  const KdTree3f& tree() const { return *tree_; }              ///< over cloud().cloud.points_W
  /// Camera-frame depth of the scene at grid cell (col, row) [m]; 0 where invalid.
  float depthAt(int col, int row) const {
    return depth_[static_cast<std::size_t>(row) * cloud_.width + col];
  }
  /// The support plane (n, d) with n^T p_W + d = height above it, or zero if the frame showed
  /// none (SupportPlaneFit::plane_W).
  const Eigen::Vector4d& supportPlane() const { return support_plane_W_; }

 private:
  OrganizedCloud cloud_;
  std::unique_ptr<ColoredIcpTarget> target_;
  std::unique_ptr<KdTree3f> tree_;
  std::vector<float> depth_;
  Eigen::Vector4d support_plane_W_ = Eigen::Vector4d::Zero();
};

/// Outcome for one view.
struct ViewMatch {
  int view = -1;         ///< index into ObjectModel::views
  bool aligned = false;  ///< the search produced an alignment (relocalize()'s found)
  /// Maps the view's points (learning scene's W) into the new scene's W.
  Eigen::Isometry3d X_W_V = Eigen::Isometry3d::Identity();
  double error_m = 0.0;         ///< match error (file comment) [m]; max_match_distance_m if none
  double visible_fraction = 0;  ///< counted (not hidden) points / view points
  double icp_cartesian_error_m = 0;  ///< relocalize()'s mean cartesian error of kept pairs [m]
  double icp_color_error = 0;        ///< and its mean colour error (fraction of the largest)
  int icp_inliers = 0;               ///< pairs kept by the final ICP
  std::string message;               ///< relocalize()'s message
};

/// Outcome of localize().
struct LocalizationResult {
  bool found = false;  ///< the best view's error is at most accept_max_error_m
  int best_view = -1;  ///< the view with the least error, -1 if none could be tried
  double error_m = 0;  ///< its match error [m]
  /// Pose of the model frame M (ObjectView::X_MV) in the new scene: maps model points to W. For
  /// a best view without a known transform, the pose of that view (X_W_V).
  Eigen::Isometry3d X_W_M = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d X_W_V = Eigen::Isometry3d::Identity();  ///< of the best view
  std::vector<ViewMatch> views;  ///< one per view tried, in the order tried
  std::string message;
};

/// Localizes one view (file comment) in `scene`. Throws nudge::Error for an invalid config.
ViewMatch localizeView(const ObjectModel& model, int view, const LocalizationScene& scene,
                       const LocalizerConfig& config);

/// Localizes `model` in `scene` with the views `views` (indices; empty = all) and returns the
/// best match (§3.5 multi-view recognition). Throws nudge::Error for an invalid config, an
/// invalid model or a view index out of range.
LocalizationResult localize(const ObjectModel& model, const LocalizationScene& scene,
                            const LocalizerConfig& config, const std::vector<int>& views = {});

/// Match error of `points_W` (already at their place in the scene), see the file comment;
/// `visible_fraction` receives the counted fraction if non-null.
double matchError(const PointCloud& points_W, const LocalizationScene& scene,
                  const LocalizerConfig& config, double* visible_fraction = nullptr);

}  // namespace nudge
