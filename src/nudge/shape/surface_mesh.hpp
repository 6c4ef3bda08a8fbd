#pragma once
// A triangle mesh from a completed object point cloud, for the grasp planner (thesis §4.3: "the
// point cloud needs to be triangulated before grasp planning can be performed. For this, the
// method from [Marton et al., 2009] is used").
//
// Two methods, both PCL 1.13:
//   - greedy projection triangulation (pcl::GreedyProjectionTriangulation; Marton, Rusu and Beetz
//     2009, "On Fast Surface Reconstruction Methods for Large and Noisy Point Clouds"), the
//     thesis's: it connects the input points themselves, growing a triangulation over each point's
//     neighbours projected onto its tangent plane. Vertices are input points, so they lie exactly
//     on the data, but wherever the sampling is uneven or crosses a sharp edge it leaves holes:
//     the mesh is rarely closed.
//   - Poisson surface reconstruction (pcl::Poisson, PCL's copy of Kazhdan's PoissonRecon 4 in
//     surface/3rdparty/poisson4; Kazhdan, Bolitho and Hoppe 2006): an indicator function fitted
//     to the oriented points, whose iso-surface is extracted by marching cubes. A closed surface
//     where the normals are consistent, smoothed at the scale of its octree cells and extended
//     over gaps in the data; where normals are misoriented it extends over places without data
//     too (see MeshResult::far_vertex_fraction).
// The default is the one that came out better on completion-like YCB shapes in surface_mesh_test
// (figures below MeshMethod).
//
// Normals: the input's, where it has them, else PCA normals of the k nearest neighbours
// (nudge::estimateKnnNormals), oriented outward by NormalOrientation. The output's triangles are
// wound counter-clockwise seen from the side the normals point to, so a closed mesh of outward
// normals has a positive signed volume.
//
// PCL stays inside surface_mesh.cpp (ARCHITECTURE.md: its headers cost minutes of compile time);
// this header is PCL-free.

#include <Eigen/Core>
#include <optional>
#include <span>
#include <string>

#include "nudge/core/triangle_mesh.hpp"
#include "nudge/geometry/point_cloud.hpp"

namespace nudge::shape {

/// The surface reconstruction method of meshFromPoints().
enum class MeshMethod {
  /// Greedy projection triangulation (Marton et al. 2009), the thesis's method (§4.3).
  kGreedyProjection,
  /// Poisson surface reconstruction (Kazhdan et al. 2006). The default: on 3 mm samples with
  /// 1 mm noise of five completion-like YCB scans (cracker box, soup can, mustard bottle, apple,
  /// banana; surface_mesh_test, SurfaceMesh.YcbComparisonGreedyProjectionVersusPoisson) it was
  /// closed for all five and nearer to the truth (mean mesh -> truth 0.71 vs 0.84 mm, truth ->
  /// mesh 0.70 vs 0.87 mm), at ~3x the time (0.3-0.7 s vs 0.1-0.2 s); greedy projection was
  /// open for all of them, and a grasp planner needs a closed surface to tell inside from
  /// outside. Where the normals are misoriented (the mug's inside, the drill's handle) Poisson
  /// went 3.7-4.4 mm off while greedy projection stayed within 0.9 mm (open);
  /// MeshResult::far_vertex_fraction flags it.
  kPoisson,
};

/// How estimated normals are oriented (given normals are used as they are).
enum class NormalOrientation {
  /// n . (p - c) > 0 for an interior point c (MeshConfig::interior_W, default the centroid):
  /// outward for star-shaped objects, wrong where the surface faces c (inside a mug or bowl).
  kAwayFromInterior,
  /// Propagated over the points' neighbourhood graph (Hoppe et al. 1992, "Surface reconstruction
  /// from unorganized points", §3.3): along a minimum spanning tree of the weights
  /// 1 - |n_i . n_j|, each normal is flipped to agree with its parent; then each connected part
  /// is turned as a whole so that on balance its normals point away from the interior point.
  /// Graph edges only join points that lie near each other's tangent plane (see
  /// MeshConfig::orientation_max_tilt_deg), so the propagation does not jump across a wall from
  /// its outside to its inside. Meant for concave objects, at the risk that one wrong step flips
  /// a whole region.
  kPropagated,
  /// n . (v - p) > 0 for the viewpoint v = MeshConfig::viewpoint_W (required): a single view.
  kTowardsViewpoint,
};

/// Options of meshFromPoints().
struct MeshConfig {
  /// The method; see MeshMethod for the choice of the default.
  MeshMethod method = MeshMethod::kPoisson;

  // --- Normals (estimated only where the input has none) ---
  /// Neighbours of a PCA normal (the point itself included). 20: KnnNormalConfig's default,
  /// ~7 deg median error at 1 mm noise and 2 mm spacing.
  int normal_k = 20;
  /// How estimated normals are oriented. Default: away from the centroid, right for the
  /// star-shaped completions of chapter 4, and wrong only on surfaces that face the centroid;
  /// kPropagated fixed the drill's handle but flipped a soup can's recessed lid in the YCB runs
  /// of surface_mesh_test, and neither orients a thin-walled mug or bowl right at 3 mm spacing.
  NormalOrientation orientation = NormalOrientation::kAwayFromInterior;
  /// The viewpoint of NormalOrientation::kTowardsViewpoint (e.g. the camera centre); only with it.
  std::optional<Eigen::Vector3d> viewpoint_W;
  /// The interior point of kAwayFromInterior and of kPropagated's seed; unset = the centroid of
  /// the points. Not with kTowardsViewpoint.
  std::optional<Eigen::Vector3d> interior_W;
  /// kPropagated: neighbours per point in the graph (the point itself included). 10: enough to
  /// keep a 3 mm sample connected, few enough that edges stay local.
  int orientation_k = 10;
  /// kPropagated: two points are joined only if each lies within this angle of the other's
  /// tangent plane [deg]. 30: neighbours on the same surface lie near the tangent plane (noise of
  /// a third of the spacing tilts them by ~20 deg), while the points on the far side of a wall
  /// as thick as the spacing lie ~45-90 deg off it.
  double orientation_max_tilt_deg = 30.0;
  /// Threads of the normal estimation; 0 = all hardware threads. 1: callers parallelize over
  /// objects, and a completed object (~1000-5000 points) takes a few ms.
  int num_threads = 1;

  // --- Greedy projection triangulation (PCL's greedy_projection tutorial values) ---
  /// Largest edge length and neighbourhood radius [m]; 0 = gp3_radius_factor times the cloud's
  /// spacing (median nearest-neighbour distance).
  double gp3_search_radius_m = 0.0;
  /// The automatic search radius in units of the spacing. 6: with mu = 2.5 a point's own radius
  /// is 2.5 times its nearest-neighbour distance; the cap of 6 spacings lets sparser patches
  /// (the sides between seen and mirrored points, §4.2.1) still connect. Not tuned further:
  /// greedy projection is not the default.
  double gp3_radius_factor = 6.0;
  /// Multiplier of a point's nearest-neighbour distance giving its neighbourhood radius
  /// (setMu). Tutorial: 2.5.
  double gp3_mu = 2.5;
  /// Neighbours considered per point (setMaximumNearestNeighbors). Tutorial: 100.
  int gp3_max_nearest_neighbors = 100;
  /// Neighbours whose normal deviates more are not connected (setMaximumSurfaceAngle) [deg].
  /// Tutorial: 45 (M_PI / 4).
  double gp3_max_surface_angle_deg = 45.0;
  /// Preferred smallest triangle angle (setMinimumAngle) [deg]. Tutorial: 10 (M_PI / 18).
  double gp3_min_angle_deg = 10.0;
  /// Largest triangle angle (setMaximumAngle) [deg]. Tutorial: 120 (2 M_PI / 3).
  double gp3_max_angle_deg = 120.0;

  // --- Poisson reconstruction (PCL's defaults unless said otherwise) ---
  /// Octree depth; 0 = automatic: the smallest depth whose finest cell (poisson_scale x the
  /// bounding cube / 2^depth) is at most poisson_cell_factor x the spacing, within [5, 10].
  int poisson_depth = 0;
  /// The automatic depth's finest cell in units of the spacing. 2: one cell per ~4 points on a
  /// surface, so each cell's indicator gradient is an average, which smooths the noise of a
  /// sensor cloud instead of following it (in the YCB runs 1 was as accurate, within 0.02 mm on
  /// average, at up to 2.5x the time).
  double poisson_cell_factor = 2.0;
  /// Minimum points per octree node (setSamplesPerNode). PCL: 1; PCL's documentation of it
  /// recommends 1-5 for noise-free samples and 15-20 for noisy ones. 2: the YCB runs of
  /// surface_mesh_test (1 mm noise, 3 mm spacing) gave the same accuracy for 1, 2 and 4, and 2
  /// was up to 6x faster than 1 on the cracker box.
  double poisson_samples_per_node = 2.0;
  /// Ratio of the reconstruction cube to the points' bounding cube (setScale). PCL: 1.1.
  double poisson_scale = 1.1;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// Outcome of meshFromPoints().
struct MeshResult {
  /// The surface in W: vertices, per-vertex unit normals, triangles wound counter-clockwise seen
  /// from the normals' side. Greedy projection: the input points that are used (unreferenced ones
  /// dropped) with their normals. Poisson: new vertices with area-weighted face normals.
  TriangleMesh mesh;
  bool closed = false;        ///< isClosed(mesh): every edge shared by exactly two triangles
  double spacing_m = 0.0;     ///< median nearest-neighbour distance of the input points [m]
  int input_points = 0;       ///< points given
  int duplicate_points = 0;   ///< repeats (equal coordinates) removed before meshing
  int estimated_normals = 0;  ///< normals estimated (the rest came with the input)
  int unused_points = 0;      ///< greedy projection: points in no triangle; Poisson: 0
  int poisson_depth = 0;      ///< Poisson: the octree depth used; 0 for greedy projection
  /// Poisson: holes of at most 8 edges that PCL's Poisson left (a triangle it drops where octree
  /// depths meet) and that were closed by a fan; 0 for greedy projection.
  int filled_holes = 0;
  /// Fraction of the mesh's vertices farther than 4 spacing_m from every input point: 0 for
  /// greedy projection (its vertices are input points); for Poisson a sign that the surface left
  /// the data (misoriented normals, walls thinner than its cells). On noisy 3 mm samples of YCB
  /// scans (surface_mesh_test) it was <= 0.002 where the mesh was right and 0.07-0.18 where it
  /// was millimetres off (the mug, the bowl, the drill under kAwayFromInterior).
  double far_vertex_fraction = 0.0;
  double ms = 0.0;      ///< wall time of the call [ms]
  std::string message;  ///< one line: method, vertices, faces, closed or not
};

/// Triangulates `points_W` (thesis §4.3). `normals_W` is empty or one normal per point; a zero or
/// non-finite one marks a point whose normal is estimated (PointCloud's convention), a given one
/// is used as it is (its orientation is the caller's). Throws nudge::Error one line for an invalid
/// config, fewer than 3 distinct points, a non-finite point (naming its index), a normals_W of
/// the wrong length, points that are collinear or coincide, points for which no normal can be
/// estimated, or a reconstruction that yields no triangle. Thread-safe (PCL's Poisson keeps
/// process-global state; its calls are serialized).
MeshResult meshFromPoints(std::span<const Eigen::Vector3f> points_W,
                          std::span<const Eigen::Vector3f> normals_W = {},
                          const MeshConfig& config = {});

/// As above with the points and (if any) normals of a PointCloud.
MeshResult meshFromPoints(const PointCloud& cloud, const MeshConfig& config = {});

}  // namespace nudge::shape
