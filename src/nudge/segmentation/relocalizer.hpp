#pragma once
// Relocalization of a pushed object hypothesis (thesis §3.3.3). ICP with colour
// (geometry/colored_icp.hpp) finds a small object cloud in a large scene only from a nearby
// start, so:
//   1. ICP is first started at the old pose (identity). A good match with a small motion means
//      the object stayed where it was: the result is returned at once and verification (§3.3.4)
//      discards it for too small a motion.
//   2. Otherwise a global search: a hue-saturation histogram of the hypothesis is compared
//      (Bhattacharyya coefficient) with that of image windows over the new frame, at several
//      scales around the hypothesis's projected size, scored higher where the scene changed
//      (the object's new place must have changed, §3.3.4). ICP starts at the 3-D centre of the
//      best windows in several orientations about the vertical axis, plus starts moved along the
//      push direction (a bias, not a restriction: "the caused object motion is rather
//      unpredictable"). The starts run in parallel, each into its own slot; the best by mean joint
//      (position + colour) error wins, ties by start index, so the result does not depend on the
//      number of threads.
//   3. Refinement of the best few distinct results: points whose joint nearest-neighbour distance
//      stays large are dropped and (trimmed) ICP re-run on the rest; the refined pose with the
//      least truncated mean joint distance over all points wins ("If the hypothesis contains points
//      that do not belong to the object ... this last step leads to an alignment that is not
//      affected by them").

#include <Eigen/Geometry>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "nudge/core/rng.hpp"
#include "nudge/geometry/colored_icp.hpp"
#include "nudge/geometry/kdtree.hpp"
#include "nudge/geometry/point_cloud.hpp"

namespace nudge {

/// Options of relocalize().
struct RelocalizerConfig {
  /// ICP options of the first (old pose) and the refinement runs. Its colour weights must be those
  /// `target_new` was built with (ColoredIcpTarget checks).
  ColoredIcpConfig icp;
  /// Iteration limit of each global-search start: 30 is enough to converge from within a few cm
  /// and ~30 deg (colored_icp_test), and bounds the cost of ~100 starts.
  int search_max_iterations = 30;
  /// Coarse to fine: every start first runs this many iterations; only the search_keep best (by
  /// mean joint error) go on to search_max_iterations. A start in the wrong place already has a
  /// clearly larger error after 8 iterations, while the right one is still converging.
  int search_coarse_iterations = 8;
  /// Starts that continue after the coarse iterations.
  int search_keep = 16;
  /// The coarse iterations align against the scene thinned to every k-th cell of its grid in
  /// both directions (1 = the whole scene): they only rank the starts, and most starts are far
  /// from any matching surface, where a KD-tree query costs most. 3 (6-7 mm spacing at 0.6-0.8 m
  /// and stride 2) made the search ~2.5x cheaper with the same motions found on YCB heap 1.
  int search_coarse_stride = 3;
  /// The coarse iterations may search approximate nearest neighbours (ColoredIcpConfig::nn_eps):
  /// they only rank the starts, and from several cm off a neighbour up to sqrt(1 + eps) times as
  /// far as the nearest pulls much the same way; the fine iterations and the refinement search
  /// exactly. 0 = exact throughout, the default here; the localizer uses 0.5, which makes the
  /// coarse iterations ~2.5x cheaper (LocalizerConfig::search).
  double search_coarse_nn_eps = 0.0;
  /// Hypothesis points used by each global-search start (a random subset drawn from the Rng
  /// before the parallel loop): 600 points rank the starts as well as 3 000 at 1/5 of the cost;
  /// the refinement uses all points.
  int search_max_points = 600;

  /// Run ICP from the old pose first (§3.3.3, "first the old object position is checked"): it
  /// ends the search when the object did not move, and competes with the starts otherwise. The
  /// localizer (recognition/localizer.hpp) turns it off: a learned view has no old pose in a new
  /// scene, and the ICP over all its points from that arbitrary place, in every resting and
  /// tipped state, took 28 % of a view's localization (localizer_bench: 577 -> 416 ms).
  bool check_old_pose = true;
  /// The old-pose ICP counts as "object still there" when its mean cartesian error is below this
  /// [m] (~2x the 1.3-2 mm depth noise at 0.6-0.8 m) ...
  double static_max_cartesian_error_m = 0.004;
  /// ... its mean colour error (fraction of the largest) below this (sensor colour noise gives
  /// ~0.03-0.05) ...
  double static_max_color_error = 0.08;
  /// ... and the hypothesis's centroid moved less than this [m] (half of §3.3.4's motion threshold
  /// of nudge, 2 cm: a smaller ICP shift is noise or sliding along a surface).
  double static_max_motion_m = 0.01;

  /// Hue bins of the window histograms: 12 (30 deg) separates the YCB label colours while a
  /// pushed object's shading change (a few deg of hue) stays within a bin or its neighbour.
  int hue_bins = 12;
  /// Saturation bins (above min_saturation): 3 coarse levels, saturation changes with shading.
  int saturation_bins = 3;
  /// Brightness bins of the grey/dark pixels (those without a reliable hue).
  int grey_bins = 4;
  /// Below this saturation a pixel is grey (hue undefined); 0.15 as in the change detector.
  double min_saturation = 0.15;
  /// Below this value V a pixel is dark (hue undefined); 0.15 as in the change detector.
  double min_value = 0.15;
  /// Window sizes relative to the hypothesis's projected bounding box ("windowing on different
  /// scales"): the object may turn (a 2:1 box seen along the other side) or show another part.
  std::vector<double> window_scales{0.7, 1.0, 1.4};
  /// Window step as a fraction of the window's smaller side: 1/3 puts some window within 1/6 of
  /// its size of every object centre.
  double window_step_fraction = 1.0 / 3.0;
  /// Windows with fewer valid-depth cells than this fraction are skipped (no 3-D centre).
  double min_window_valid_fraction = 0.3;
  /// Score of a window: Bhattacharyya coefficient times (w + (1 - w) f_changed) with this w. 0.2
  /// ranks a changed window far above an unchanged one of the same colour, yet keeps unchanged
  /// windows eligible when the change mask missed part of the object.
  double unchanged_window_weight = 0.2;
  /// Best windows kept after non-maximum suppression (centres closer than half a window merge).
  int max_windows = 8;
  /// Orientations about the vertical (world z) per start position: 8 = 45 deg apart, within the
  /// ~30 deg from which colored ICP converges (colored_icp_test).
  int num_orientations = 8;
  /// Extra start positions: the old centroid moved along the horizontal push direction by these
  /// distances [m] (§3.2.1 pushes 8 cm; objects move 0-15 cm).
  std::vector<double> push_offsets_m{0.03, 0.07, 0.12};

  /// The best few distinct search results (by mean joint error on the search subset) are each
  /// refined on all points and compared by their truncated mean joint distance: the subset's
  /// ranking of nearly equal poses (a box turned by 180 deg whose label differs little) is noisy.
  int num_finalists = 3;
  /// Refinement: points whose joint (position + colour) distance to the nearest scene point at the
  /// best pose exceeds this are dropped [m]; 1.5 cm is ~8 sigma of the depth noise, while points
  /// of another object that did not move end up several cm from any matching surface.
  double refine_max_distance_m = 0.015;
  /// Trimmed ICP in the refinement (ColoredIcpConfig::trim_fraction): a turned object shows
  /// other faces than before, and the hypothesis's points on faces now hidden still find a
  /// nearest neighbour within refine_max_distance_m and pull the pose (a sugar box turned by
  /// 40 deg: 4.4 deg error untrimmed from the true pose, 1.5 deg at 0.8, relocalizer_test).
  double refine_trim_fraction = 0.8;
  /// Finalists are compared by their truncated mean joint distance [m] plus this much per radian
  /// of their rotation: 1 mm per rad adds 3.1 mm to a 180 deg turn, which decides between a
  /// nearly symmetric box and the same box turned round (on YCB heap seed 2 the search chose the
  /// turned sugar box without it), and 0.7 mm to a true 40 deg turn, within the ~1-2 mm by which
  /// a correct alignment beats a wrong one.
  double rotation_prior_m_per_rad = 0.001;
  /// Refinement rounds (drop, re-run ICP); 2 suffices: the second round rarely drops more.
  int refine_rounds = 2;
  /// The result is `found` only with at least this many inliers (a rigid fit on fewer is noise).
  int min_inliers = 30;
  /// Threads over the starts; 0 = all hardware threads. The result does not depend on it.
  int num_threads = 0;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// Outcome of relocalize().
struct RelocalizationResult {
  bool found = false;  ///< an alignment with >= min_inliers inliers was obtained
  /// Maps the hypothesis's old points to their new place, both in the world frame W.
  Eigen::Isometry3d X_new_old = Eigen::Isometry3d::Identity();
  double mean_cartesian_error_m = 0.0;  ///< of the final ICP's kept pairs [m]
  double mean_color_error = 0.0;        ///< of the final ICP's kept pairs, fraction of largest
  int num_inliers = 0;                  ///< pairs kept by the final ICP
  int starts_tried = 0;                 ///< ICP starts run (old pose included)
  std::string message;                  ///< what happened, or why nothing was found
};

/// Relocalizes `hypothesis_old` (points in W before the push) in the new scene (§3.3.3).
/// `target_new` must be built from `scene_new.cloud`; `changed_mask` is the change detector's
/// full-resolution CV_8UC1 mask (non-zero = changed); `push_direction_W` biases the search (its
/// horizontal part is used; zero = no bias). `rng` draws the search subset. Throws nudge::Error
/// for an invalid config, mismatched sizes or an empty hypothesis. `scene_tree_new`, if given, is
/// a cartesian KD-tree over scene_new.cloud.points_W (the refinement's matches; built here
/// otherwise) for callers that relocalize many times in one scene. `at_old_pose`, if given, is
/// the result of target_new.align(hypothesis_old, Identity, config.icp), for a caller that ran
/// it already (to check the old pose itself); used only with config.check_old_pose.
RelocalizationResult relocalize(const PointCloud& hypothesis_old, const OrganizedCloud& scene_new,
                                const ColoredIcpTarget& target_new, const cv::Mat& changed_mask,
                                const Eigen::Vector3d& push_direction_W,
                                const RelocalizerConfig& config, Rng& rng,
                                const KdTree3f* scene_tree_new = nullptr,
                                const ColoredIcpResult* at_old_pose = nullptr);

}  // namespace nudge
