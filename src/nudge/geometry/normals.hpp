#pragma once
// Surface normal estimation: the Gaussian image of thesis §3.1.2 ("the surface normal at every 3D
// point using its nearest neighbors") that cylinder detection needs, and the normal checks of the
// plane and sphere RANSAC. Two estimators: a fast one on the image grid of an OrganizedCloud and a
// KD-tree one for unorganized clouds. Both fit a plane to a neighbourhood by PCA (the normal is the
// eigenvector of the smallest eigenvalue of the neighbourhood's covariance).

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "nudge/geometry/point_cloud.hpp"

namespace nudge {

/// Normals of a cloud, one per point, in the cloud's order.
struct NormalResult {
  /// Unit normals in W, zero where no normal could be estimated (assign to PointCloud::normals_W).
  std::vector<Eigen::Vector3f> normals_W;
  /// Surface variation l0 / (l0 + l1 + l2) of the neighbourhood (0 = flat, 1/3 = isotropic);
  /// 0 where the normal is unknown.
  std::vector<float> curvature;
  int num_valid = 0;  ///< points with a normal
};

/// Options of estimateOrganizedNormals().
struct OrganizedNormalConfig {
  /// Half-width of the square neighbourhood, in metres on the surface; converted per pixel to
  /// round(radius_m * fx / (z * stride)) grid cells, so the metric support is the same at every
  /// depth. 1 cm: with 1 mm depth noise the normal is then within ~1 deg (about 100 points
  /// averaged over a 2 cm patch), yet 2 cm is small against the 3-15 cm radii of the spheres and
  /// cylinders sought in §3.1.2.
  double radius_m = 0.01;
  /// Upper limit of the half-width in grid cells: bounds the window at close range, where the
  /// metric radius would cover many pixels without adding information (15 = 31x31 window).
  int max_half_window = 15;
  /// A window that the border distance shrinks below min(min_half_window, its metric size) cells
  /// gives no normal: a 3x3 window spans only ~4 mm at 1 m, where 1 mm depth noise tilts the
  /// normal by ~15 deg; 2 (5x5) keeps that near 5 deg and costs one more ring of cells at edges.
  int min_half_window = 2;
  /// Two 4-neighbour cells lie on different surfaces (a depth discontinuity) when their depths
  /// differ by more than max_depth_slope * (z * stride / fx) + depth_noise_m_at_1m * z^2
  /// (z in metres). The slope 4 admits surfaces inclined up to 76 deg to the viewing direction
  /// (a table seen at a grazing angle); the noise term (5 mm at 1 m, growing with z^2 like
  /// structured-light depth noise) absorbs 3.5 sigma of the difference of two pixels with
  /// sigma = 1 mm.
  double max_depth_slope = 4.0;
  double depth_noise_m_at_1m = 0.005;  ///< see max_depth_slope [m]
  /// Fewer points than this in a (clipped) window give no normal: 5 is the fewest for which a
  /// plane fit is over-determined enough to mean something.
  int min_points = 5;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// Normals of an organized cloud from integral images of the points' first and second moments
/// over the image grid (the approach of Holzer et al. 2012, PCL's IntegralImageNormalEstimation in
/// covariance mode): the covariance of any window costs O(1), so the cost does not depend on
/// radius_m. Depth discontinuities: cells that are invalid or jump in depth to a neighbour are
/// borders, and each cell's window is shrunk to stay inside its distance to the nearest border
/// (a Chebyshev distance transform), so no window ever straddles two surfaces; cells within
/// min_half_window cells of a border therefore get no normal. The covariances are solved in SIMD
/// batches (eigen33.hpp). Normals point towards the camera (n . (c_W - p_W) > 0).
/// Single-threaded: ~14 ms at 640x480 on one core (bench/geometry_bench.cpp). Throws
/// nudge::Error for an invalid config.
NormalResult estimateOrganizedNormals(const OrganizedCloud& cloud,
                                      const OrganizedNormalConfig& config = {});

/// Options of estimateKnnNormals().
struct KnnNormalConfig {
  /// Neighbours per point (the point itself included). 20 spans ~1 cm at 2 mm point spacing and
  /// gives ~7 deg median error at 1 mm noise (normals_test); when the noise is as large as the
  /// spacing, k = 40 is needed for the same.
  int k = 20;
  /// Neighbours farther than this are ignored [m]; 0 = no limit. Keeps a sparse region's normal
  /// from mixing distant surfaces.
  double max_radius_m = 0.0;
  /// Normals are flipped to face this point (the camera centre in W), if given; otherwise their
  /// sign is arbitrary.
  std::optional<Eigen::Vector3d> viewpoint_W;
  /// Threads for the per-point loop; 0 = all hardware threads. Results do not depend on it.
  int num_threads = 0;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// PCA normals of an unorganized cloud from its k nearest neighbours (KdTree3f). A point gets no
/// normal (zero) if fewer than 3 neighbours are within max_radius_m or they are collinear.
/// Throws nudge::Error for an invalid config.
NormalResult estimateKnnNormals(const PointCloud& cloud, const KnnNormalConfig& config = {});

}  // namespace nudge
