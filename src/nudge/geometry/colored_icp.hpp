#pragma once
// ICP with colour (thesis §3.3.2-3.3.3): Besl-McKay point-to-point ICP whose nearest neighbour is
// searched in a joint space of position, normalized RGB and brightness, so that colour
// disambiguates shapes that match geometrically (a cylinder rotated about its axis, a box on a
// table plane). The rigid step is the closed-form fit of rigid_fit.hpp ([Horn, 1987]).
//
// The distance. The thesis defines it as "the weighted sum of their cartesian distance, their
// distance in normalized RGB space, and difference in brightness". A KD-tree needs a metric of the
// form |f(p) - f(q)|, so nudge stacks the weighted parts into one 7-D feature
//   f = (x, y, z, w_c r_n, w_c g_n, w_c b_n, w_b I)
// and uses its Euclidean distance: the root of the sum of the squared weighted parts rather than
// the sum of the parts. Both agree when one part dominates and differ by at most sqrt(3).
// Here (r_n, g_n, b_n) = (rgb + 10) / (r + g + b + 30) is the normalized RGB of the 8-bit colour,
// regularized so that pixels darker than ~10 levels, whose chromaticity is noise, tend to grey;
// I = (r + g + b) / 765 is the brightness in [0, 1].
//
// Many starts, one tree: the global search of §3.3.3 runs ICP from many initial poses against the
// same scene, so ColoredIcpTarget builds the scene's KD-tree once and align() reuses it.

#include <Eigen/Geometry>
#include <memory>
#include <string>

#include "nudge/geometry/point_cloud.hpp"

namespace nudge {

/// Options of colored ICP. The two colour weights shape the KD-tree's feature space and are fixed
/// when a ColoredIcpTarget is built; the rest may change per align() call.
struct ColoredIcpConfig {
  /// Cartesian distance [m] equivalent to the largest normalized-RGB distance (sqrt(2), pure red
  /// vs pure green): w_c = color_distance_m / sqrt(2). With brightness_distance_m the largest
  /// combined colour distance is sqrt(0.09^2 + 0.045^2) = 10.1 cm, the thesis's 10 cm (§3.3.3;
  /// "values between 5 and 30 cm produced reasonable behaviour"). Both weights 0 = geometric ICP.
  double color_distance_m = 0.09;
  /// Cartesian distance [m] equivalent to the largest brightness difference (black vs white):
  /// w_b = brightness_distance_m. Half the chromaticity weight, because brightness changes with
  /// shading when a pushed object turns, chromaticity much less.
  double brightness_distance_m = 0.045;

  /// Iteration limit. From a start within a few cm ICP converges in 10-30 iterations; 50 bounds
  /// the cost of the many starts of the global search (§3.3.3).
  int max_iterations = 50;
  /// Converged when an iteration moves the source by less than this rotation [rad] (1e-4 rad =
  /// 0.006 deg: 10 um at 10 cm, below any sensor's noise) ...
  double rotation_eps_rad = 1e-4;
  /// ... and less than this translation [m] (10 um).
  double translation_eps_m = 1e-5;
  /// ... or when the mean joint distance of the kept pairs fell by less than this [m] (thesis
  /// §3.3.2: "until the reduction of d(C1, C2) is below a threshold"). 0 = off, the default: where
  /// the shape lets the source slide (a cylinder about its axis, a box face along a plane) the
  /// error falls by far less than 1 um per iteration while colour still pulls the pose by
  /// millimetres (colored_icp_test: stopping at 1e-6 m left a striped can 3 deg off); the step
  /// criterion above is the reliable one.
  double min_error_decrease_m = 0.0;
  /// Fraction of the correspondences, those with the smallest joint distance, used for the rigid
  /// fit (trimmed ICP, Chetverikov et al. 2002). 1 = all, the thesis's plain ICP: while ICP still
  /// converges, the pairs with the largest distances are the ones that pull (the points whose
  /// colour does not match yet), and trimming them stalls it (a striped can rotated 30 deg moved
  /// only 9 of them at 0.8). The refinement of §3.3.3 ("all those points are left out that still
  /// have a large distance") runs a second ICP with e.g. 0.8 from the converged pose.
  double trim_fraction = 1.0;
  /// Pairs with a joint distance above this are never used [m]; 0 = no limit. Off by default so
  /// that a start several cm off still pulls in; the relocalization's refinement (§3.3.3, "points
  /// left out that still have a large distance") sets it.
  double max_correspondence_distance_m = 0.0;
  /// Approximate nearest neighbours: each one found lies at most sqrt(1 + nn_eps) times as far
  /// (joint distance) as the true nearest one (nanoflann's eps, which bounds squared distances).
  /// 0 = exact, the default. Far from convergence, where a start is still several cm off, an
  /// approximate neighbour pulls much as the exact one does; the localizer's coarse iterations
  /// use 0.5, which makes them about 2.5x cheaper (RelocalizerConfig::search_coarse_nn_eps).
  double nn_eps = 0.0;
  /// Threads for the nearest-neighbour step; 0 = all hardware threads. 1 by default: the global
  /// search parallelizes over its starts instead. The result does not depend on it.
  int num_threads = 1;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// Outcome of colored ICP.
struct ColoredIcpResult {
  /// Pose of the source in the target frame: p_target ~ X_target_source * p_source.
  Eigen::Isometry3d X_target_source = Eigen::Isometry3d::Identity();
  bool converged = false;               ///< a convergence criterion was met before max_iterations
  int iterations = 0;                   ///< iterations run (nearest-neighbour + fit steps)
  double mean_cartesian_error_m = 0.0;  ///< mean |p_target - X p_source| of the kept pairs [m]
  /// Mean colour-and-brightness distance of the kept pairs as a fraction of the largest possible
  /// one (0 = same colours, 1 = the largest difference; uses the config's weights; 0 when both
  /// colour weights are 0).
  double mean_color_error = 0.0;
  double mean_joint_error_m = 0.0;  ///< mean joint 7-D distance of the kept pairs [m]
  int num_inliers = 0;              ///< pairs kept by trimming and max_correspondence_distance_m
  /// Empty when converged; otherwise why not: no convergence within max_iterations, or why no
  /// alignment was attempted or a fit failed (empty cloud, too few pairs, degenerate points).
  std::string message;
};

/// A target (scene) cloud with its joint position-colour KD-tree, built once and aligned against
/// many times (§3.3.3 starts ICP from many initial poses). align() is const and thread-safe.
class ColoredIcpTarget {
 public:
  /// Builds the tree over `target` with the colour weights of `config` (validated; throws
  /// nudge::Error for an invalid config or non-finite points). An empty target is allowed: align()
  /// then returns a result with a message.
  explicit ColoredIcpTarget(const PointCloud& target, const ColoredIcpConfig& config = {});
  ~ColoredIcpTarget();
  ColoredIcpTarget(ColoredIcpTarget&&) noexcept;             ///< movable
  ColoredIcpTarget& operator=(ColoredIcpTarget&&) noexcept;  ///< movable
  ColoredIcpTarget(const ColoredIcpTarget&) = delete;
  ColoredIcpTarget& operator=(const ColoredIcpTarget&) = delete;

  std::size_t size() const;  ///< target points

  /// Aligns `source` to the target starting from X_target_source = `initial`. Throws nudge::Error
  /// if `config` is invalid or its colour weights differ from those the tree was built with;
  /// empty or too small clouds give a result with converged = false and a message.
  ColoredIcpResult align(const PointCloud& source, const Eigen::Isometry3d& initial,
                         const ColoredIcpConfig& config) const;
  /// As above with the config the target was built with.
  ColoredIcpResult align(const PointCloud& source, const Eigen::Isometry3d& initial) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// One-shot colored ICP (builds a ColoredIcpTarget and aligns once; for many starts against the
/// same target, build the ColoredIcpTarget yourself).
ColoredIcpResult alignColoredIcp(const PointCloud& source, const PointCloud& target,
                                 const Eigen::Isometry3d& initial,
                                 const ColoredIcpConfig& config = {});

}  // namespace nudge
