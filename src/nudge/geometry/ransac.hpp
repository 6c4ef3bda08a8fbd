#pragma once
// RANSAC detection of the geometric primitives of thesis §3.1.2 (Fischler and Bolles 1981): planes
// from 3 points, spheres from 4 points (the determinant solution), and cylinders by the two nested
// loops of Chaperon and Goulette 2001 -- great circles in the Gaussian image of the normals give the
// axis, then 2-D circle RANSAC on the points projected along it gives radius and position. Plus
// the iterative plane extraction of §3.1.2 with clustering of each plane.
//
// Reproducibility (STYLE.md §8): samples are drawn from the caller's seeded Rng, sequentially, in
// batches of 32 before each batch is scored in parallel; the best sample is the one with the most
// inliers, ties going to the earliest. Results are therefore identical for any num_threads.

#include <Eigen/Core>
#include <span>
#include <string>
#include <vector>

#include "nudge/core/rng.hpp"
#include "nudge/geometry/clustering.hpp"
#include "nudge/geometry/point_cloud.hpp"
#include "nudge/geometry/primitives.hpp"

namespace nudge {

/// Outcome of a RANSAC search for one model.
template <typename Model>
struct RansacResult {
  bool found = false;  ///< a model with at least min_inliers inliers was found
  Model model;         ///< the best minimal-sample model
  /// Least-squares refit (primitives.hpp) on the inliers, repeated (refit, re-collect the
  /// inliers) until the inlier set is stable; equal to `model` if the refit failed. Use this one.
  Model refined;
  /// Indices (into the input cloud or point list) of the inliers of `refined`, ascending.
  std::vector<int> inliers;
  int num_sample_inliers = 0;  ///< inliers of `model`
  int iterations = 0;          ///< minimal samples drawn (outer loop for cylinders)
  /// RMS distance of the inliers to `refined` [m]; for a GreatCircle the RMS of |n . axis|.
  double rms_error = 0.0;
  std::string message;  ///< why nothing was found; empty if found
};

/// Options of fitPlaneRansac().
struct PlaneRansacConfig {
  /// Inlier band half-width [m]: 2.5 sigma of Kinect-class depth noise at 1 m (~2 mm), the same
  /// margin that §3.1.2's "inliers within a margin around the plane" needs to hold a whole face.
  double distance_threshold_m = 0.005;
  /// If the cloud has normals, an inlier's normal must also be within this angle of the plane's
  /// (either sign) [deg]; 0 ignores normals. 30 deg tolerates noisy k-NN normals yet keeps the
  /// points of a perpendicular face near the intersection line out. Unknown (zero) normals pass.
  double normal_angle_tol_deg = 30.0;
  /// Upper bound on samples. At 70 % outliers 99.9 % confidence needs 253 samples; 1000 covers
  /// an inlier fraction down to 19 %.
  int max_iterations = 1000;
  /// Stop once the probability of having drawn an all-inlier sample of the best model reaches
  /// this (the standard adaptive bound N = log(1 - p) / log(1 - w^3), w = best inlier fraction).
  double confidence = 0.999;
  /// A plane needs this many inliers to count: 200 points are about a 3 cm square face at 1 m in
  /// a full-resolution 640x480 image (use ~50 for pixel_stride 2).
  int min_inliers = 200;
  /// Threads scoring each batch of samples; 0 = all hardware threads. Results do not depend on
  /// it. 1 by default: a batch of 32 samples over 20 000 points takes ~0.2 ms, about what
  /// waking a team of threads costs on a shared or virtualized machine; use more for clouds of
  /// 100 000 points and up, or none and parallelize over hypotheses instead.
  int num_threads = 1;

  std::string validate() const;  ///< empty if valid, else the field, value and constraint
};

/// Best plane among the points `candidates` (indices into `cloud`), §3.1.2. Throws nudge::Error
/// for an invalid config or index.
RansacResult<Plane> fitPlaneRansac(const PointCloud& cloud, std::span<const int> candidates,
                                   const PlaneRansacConfig& config, Rng& rng);
/// Best plane among all points of `cloud`.
RansacResult<Plane> fitPlaneRansac(const PointCloud& cloud, const PlaneRansacConfig& config,
                                   Rng& rng);

/// Options of fitSphereRansac().
struct SphereRansacConfig {
  double distance_threshold_m = 0.005;  ///< inlier band [m], as PlaneRansacConfig
  /// If the cloud has normals, an inlier's normal must be within this angle of the radial
  /// direction (either sign) [deg]; 0 ignores normals. Unknown (zero) normals pass.
  double normal_angle_tol_deg = 30.0;
  /// Radius range of an acceptable sphere [m]: the balls and fruit a humanoid hand can push and
  /// grasp (2-15 cm); samples outside it are rejected before scoring.
  double min_radius_m = 0.02;
  double max_radius_m = 0.15;
  /// 0: the four sample points are drawn from all candidates, as in §3.1.2. > 0: the first point
  /// is drawn uniformly and the other three among its neighbours within this distance [m] (NAPSAC
  /// sampling), which finds small spheres in large scenes with far fewer samples; 2 *
  /// max_radius_m is the natural choice.
  double sample_radius_m = 0.0;
  /// Upper bound on samples: at 70 % outliers 99.9 % confidence needs 850 4-point samples.
  int max_iterations = 2000;
  double confidence = 0.999;  ///< as PlaneRansacConfig
  int min_inliers = 200;      ///< as PlaneRansacConfig
  int num_threads = 1;        ///< as PlaneRansacConfig

  std::string validate() const;  ///< empty if valid, else the field, value and constraint
};

/// Best sphere among `candidates` from 4-point samples solved by sphereFromPoints() (§3.1.2).
RansacResult<Sphere> fitSphereRansac(const PointCloud& cloud, std::span<const int> candidates,
                                     const SphereRansacConfig& config, Rng& rng);
/// Best sphere among all points of `cloud`.
RansacResult<Sphere> fitSphereRansac(const PointCloud& cloud, const SphereRansacConfig& config,
                                     Rng& rng);

/// Options of fitCircleRansac().
struct CircleRansacConfig {
  double distance_threshold_m = 0.005;  ///< inlier band [m], as PlaneRansacConfig
  double min_radius_m = 0.0;            ///< radius range of an acceptable circle [m]
  double max_radius_m = 1e9;            ///< (no limit by default) [m]
  int max_iterations = 1000;            ///< 70 % outliers need 253 3-point samples at 99.9 %
  double confidence = 0.999;            ///< as PlaneRansacConfig
  int min_inliers = 3;                  ///< the minimal sample
  int num_threads = 1;                  ///< as PlaneRansacConfig

  std::string validate() const;  ///< empty if valid, else the field, value and constraint
};

/// Best 2-D circle among `points` from 3-point samples solved by circleFromPoints() (§3.1.2, the
/// inner loop of the cylinder search). Inliers index `points`.
RansacResult<Circle2D> fitCircleRansac(std::span<const Eigen::Vector2d> points,
                                       const CircleRansacConfig& config, Rng& rng);

/// Options of fitGreatCircleRansac().
struct GreatCircleRansacConfig {
  /// A normal is on the great circle if within this angle of its plane, |n . axis| <=
  /// sin(angle_tol_deg) [deg]. 20 deg: k-NN normals of a surface with 2 mm noise scatter by
  /// ~5-10 deg, and the band must hold nearly all of them.
  double angle_tol_deg = 20.0;
  /// Sample pairs of normals closer than this to (anti)parallel are skipped [deg]: their cross
  /// product, the axis, would be mostly noise. 10 deg is twice the typical normal noise.
  double min_pair_angle_deg = 10.0;
  /// At 70 % outliers 99.9 % confidence needs 73 pairs; 500 also covers partial views.
  int max_iterations = 500;
  double confidence = 0.999;  ///< as PlaneRansacConfig
  int min_inliers = 3;        ///< two normals define the circle; a third must agree
  int num_threads = 1;        ///< as PlaneRansacConfig

  std::string validate() const;  ///< empty if valid, else the field, value and constraint
};

/// Best great circle of the Gaussian image `normals` (unit vectors; zero = unknown, skipped):
/// the axis of a cylinder whose surface produced most of them (§3.1.2, Figure 3.2). `refined` is
/// the least-squares great circle of the inliers. Inliers index `normals`.
RansacResult<GreatCircle> fitGreatCircleRansac(std::span<const Eigen::Vector3f> normals,
                                               const GreatCircleRansacConfig& config, Rng& rng);

/// Options of fitCylinderRansac().
struct CylinderRansacConfig {
  double distance_threshold_m = 0.005;  ///< inlier band around the surface [m]
  /// Normal tolerance [deg]: of the great-circle test in the outer loop, and of the final inlier
  /// test (normal within this angle of the radial direction). See GreatCircleRansacConfig.
  double normal_angle_tol_deg = 20.0;
  double min_pair_angle_deg = 10.0;  ///< see GreatCircleRansacConfig
  /// Radius range of an acceptable cylinder [m]: cans, bottles, cups and tubes a humanoid hand
  /// handles (1-15 cm); circles outside it are rejected before scoring.
  double min_radius_m = 0.01;
  double max_radius_m = 0.15;
  /// 0: pairs of normals drawn from all candidates. > 0: the second of each pair is drawn among
  /// the first's neighbours within this distance [m] (NAPSAC sampling; 2 * max_radius_m).
  double sample_radius_m = 0.0;
  int axis_iterations = 500;  ///< outer loop (pairs of normals), see GreatCircleRansacConfig
  /// The best `axis_candidates` great circles (mutually more than normal_angle_tol_deg apart)
  /// each get an inner circle search; the cylinder with most inliers wins. Several are needed
  /// because a plane's normals lie on every great circle through its normal, so in a scene with
  /// planes the top great circle need not be the cylinder's (Figure 3.2).
  int axis_candidates = 3;
  int circle_iterations = 500;  ///< inner loop (3-point circles), see CircleRansacConfig
  /// A circle whose inliers cover less of its circumference than this [deg] (in 10 deg bins)
  /// is rejected: a plane, a cylinder of infinite radius, touches any circle along a short arc
  /// near the tangent point, and would otherwise pass for a large cylinder. A visible cylinder
  /// shows about half its circumference (§3.1.2, Figure 3.2); 90 leaves room for occlusion.
  double min_arc_deg = 90.0;
  double confidence = 0.999;    ///< adaptive stopping of both loops, as PlaneRansacConfig
  int min_inliers = 200;        ///< as PlaneRansacConfig
  int num_threads = 1;          ///< as PlaneRansacConfig

  std::string validate() const;  ///< empty if valid, else the field, value and constraint
};

/// Best cylinder among `candidates` (§3.1.2): great-circle RANSAC on the candidates' normals for
/// axis candidates, each refined by a least-squares great circle; for each, circle RANSAC on the
/// great-circle inliers projected onto the plane orthogonal to the axis (with their projected
/// normals checked against the radial direction, and circles covering less than min_arc_deg
/// dropped and searched again); the best cylinder is refined by geometric least squares
/// (fitCylinderLeastSquares) on its inliers. An inlier is within distance_threshold_m of the
/// surface with its normal within normal_angle_tol_deg of the radial direction. Large planes
/// should be removed first (extractPlanes(), as §3.1.2 removes each plane's inliers): they crowd
/// the Gaussian image. Requires normals (throws nudge::Error otherwise); candidates with unknown
/// (zero) normals are skipped. `iterations` counts the outer loop's samples.
RansacResult<Cylinder> fitCylinderRansac(const PointCloud& cloud, std::span<const int> candidates,
                                         const CylinderRansacConfig& config, Rng& rng);
/// Best cylinder among all points of `cloud`.
RansacResult<Cylinder> fitCylinderRansac(const PointCloud& cloud,
                                         const CylinderRansacConfig& config, Rng& rng);

/// Options of extractPlanes().
struct PlaneExtractionConfig {
  /// RANSAC of each plane; its min_inliers is the "minimal support" that ends the extraction.
  PlaneRansacConfig ransac;
  /// At most this many planes: a cluttered table-top scene has the table, a wall or two and
  /// ~10-15 object faces large enough to pass min_inliers.
  int max_planes = 20;
  /// Split each plane into connected components (§3.1.2: "clustering is performed on the planes
  /// to split them up if necessary").
  bool split_clusters = true;
  ClusterConfig clustering;  ///< options of that clustering

  std::string validate() const;  ///< empty if valid, else the field, value and constraint
};

/// One plane found by extractPlanes().
struct ExtractedPlane {
  Plane plane;               ///< least-squares plane of the inliers
  std::vector<int> inliers;  ///< indices into the cloud, ascending
  /// The inliers' connected components of at least clustering.min_size points, largest first
  /// (empty if split_clusters is off). Each is a candidate object surface.
  std::vector<std::vector<int>> clusters;
  double rms_error_m = 0.0;  ///< RMS distance of the inliers to `plane`
};

/// Outcome of extractPlanes().
struct PlaneExtractionResult {
  std::vector<ExtractedPlane> planes;  ///< in the order found (decreasing support, roughly)
  std::vector<int> remaining;          ///< points in no plane, ascending
};

/// Iterative plane extraction (§3.1.2): find the plane with maximal support, remove its inliers,
/// repeat until no plane has min_inliers or max_planes are found; then cluster each plane with
/// euclideanClusters() (KD-tree).
PlaneExtractionResult extractPlanes(const PointCloud& cloud, const PlaneExtractionConfig& config,
                                    Rng& rng);
/// As above on an organized cloud, clustering by pixel adjacency (euclideanClustersOrganized(),
/// several times faster).
PlaneExtractionResult extractPlanes(const OrganizedCloud& cloud,
                                    const PlaneExtractionConfig& config, Rng& rng);

}  // namespace nudge
