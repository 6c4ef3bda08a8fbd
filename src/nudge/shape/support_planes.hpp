#pragma once
// Hypotheses for the surface an object stands on (thesis §4.1.1). The scene around the object
// (within 3 r_obj of its centre, the object itself removed) is searched for planes by iterative
// RANSAC; each plane is rated by its angle to gravity and by the share of object points below it,
// and the best ones are kept for the symmetry search (§4.1.2).
//
// Beyond the thesis (each a field of SupportPlaneConfig, 0 turns it off):
// - A gap term: the height of the object's lowest points above the plane. Without it the floor,
//   or the table seen past a neighbour in a heap, rates as well as the table the object stands
//   on: both are horizontal and have no object point below them.
// - Planes tilted more than max_tilt_deg from horizontal are not support candidates at all (a
//   box's side face is a plane of the neighbourhood too).

#include <Eigen/Core>
#include <string>
#include <vector>

#include "nudge/geometry/point_cloud.hpp"
#include "nudge/geometry/primitives.hpp"

namespace nudge {

/// Options of findSupportPlanes().
struct SupportPlaneConfig {
  /// The neighbourhood is the scene within this many object radii of the object centre
  /// (§4.1.1: 3 r_obj, r_obj = half the object's largest diameter).
  double neighborhood_radii = 3.0;
  /// Scene points closer than this to an object point are the object itself and removed [m]:
  /// twice the ~4 mm point spacing of a stride-2 cloud at 70 cm.
  double object_exclusion_m = 0.008;
  /// The neighbourhood is thinned to at most this many points (deterministic stride) before the
  /// RANSAC: a plane of the table needs a few hundred points, not 20 000.
  int max_neighborhood_points = 6000;
  /// RANSAC inlier band [m]: 2.5 sigma of Kinect-class depth noise at 70 cm.
  double distance_threshold_m = 0.006;
  /// RANSAC samples per plane (the adaptive bound stops earlier for dominant planes).
  int max_iterations = 500;
  /// A plane needs at least this share of the (thinned) neighbourhood, and at least
  /// min_plane_points, to count (§4.1.1 "until no more planes with a minimal number of inliers").
  double min_plane_fraction = 0.04;
  int min_plane_points = 60;
  /// Planes searched at most (the iteration stops earlier when no plane has enough inliers).
  int max_planes = 12;
  /// Planes whose normal is further than this from the vertical are no support [deg].
  double max_tilt_deg = 35.0;
  /// Rating weights (lower rating = better): per radian of tilt, per unit share of object points
  /// below the plane (§4.1.1), and per metre of gap between plane and object bottom (ours). A
  /// 10 deg tilt (0.17), 10 % of the points below (0.2) and a 4 cm gap (0.2) weigh about alike.
  double tilt_weight_per_rad = 1.0;
  double below_weight = 2.0;
  double gap_weight_per_m = 5.0;
  /// An object point counts as below a plane when more than this under it [m] (depth noise).
  double below_tolerance_m = 0.006;
  /// The gap is measured from this quantile of the object points' heights above the plane (the
  /// lowest few per cent are noise or segmentation spill onto the table).
  double gap_quantile = 0.03;
  /// The best this many planes are kept (§4.1.1: 10).
  int max_kept = 10;
  /// SupportPlane::inliers_W keeps only the inliers whose own surface lies along the plane: its
  /// normal (k-NN PCA over the neighbourhood, surface_normal_k neighbours within 1.5 cm) within
  /// this angle of the plane's [deg]. The plane's inlier band also slices every curved or
  /// sloped surface that crosses its height -- above all the object's own points that the
  /// segmentation missed: a horizontal ring round the lower half of a sphere, which surrounds
  /// the object's centre like a surface under it (YCB heap 15: a plane through a lying gelatin
  /// box's top, 3.3 cm above the table, passed distanceOutsideSurface() on such a ring round
  /// an orange, which was then completed and grasped above its equator and slipped out). 30 deg:
  /// PCA over ~1 cm at Kinect-class noise is good to ~10 deg on a flat surface, and a sphere's
  /// surface is steeper than 30 deg below 87 % of its height above its equator. 90 keeps all.
  double surface_max_normal_angle_deg = 30.0;
  int surface_normal_k = 12;
  std::uint64_t seed = 1;  ///< RANSAC's generator; the same seed gives the same planes
  /// Empty if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// One support plane hypothesis.
struct SupportPlane {
  Plane plane;                ///< unit normal pointing up (against gravity), offset d
  int num_inliers = 0;        ///< RANSAC inliers in the (thinned) neighbourhood
  double tilt_deg = 0.0;      ///< angle between the normal and the vertical
  double below_fraction = 0;  ///< share of object points more than below_tolerance_m under it
  double gap_m = 0.0;         ///< height of the object's gap_quantile point above the plane
  double rating = 0.0;        ///< weighted sum of the above; lower is better
  /// The inliers that lie on a surface along the plane (findSupportPlanes,
  /// SupportPlaneConfig::surface_max_normal_angle_deg; empty from rateSupportPlane): where the
  /// surface was seen, for distanceOutsideSurface().
  std::vector<Eigen::Vector3f> inliers_W;
};

/// Outcome of findSupportPlanes().
struct SupportPlaneResult {
  std::vector<SupportPlane> planes;  ///< best first, at most max_kept
  /// Scene points of the neighbourhood, object removed (after a first thinning to twice
  /// max_neighborhood_points).
  int neighborhood_points = 0;
  int planes_found = 0;              ///< planes the RANSAC found before the tilt filter
  double object_radius_m = 0.0;      ///< r_obj
  Eigen::Vector3d object_center_W = Eigen::Vector3d::Zero();
  std::string message;               ///< why no plane was kept; empty if some were
};

/// Support plane hypotheses for the object `object_W` in the scene `scene_W` (both in the same
/// frame; the scene may contain the object, its points are removed). `gravity_W` points down.
/// Throws nudge::Error for an invalid config, an empty object or a zero gravity vector.
SupportPlaneResult findSupportPlanes(const std::vector<Eigen::Vector3f>& object_W,
                                     const std::vector<Eigen::Vector3f>& scene_W,
                                     const Eigen::Vector3d& gravity_W,
                                     const SupportPlaneConfig& config = {});

/// One plane rated as findSupportPlanes() rates each of its planes (tilt to gravity, share of
/// the object's points below it, gap under the object; num_inliers 0), its normal turned against
/// gravity. Throws nudge::Error for an empty object, a zero gravity vector or a plane without a
/// finite non-zero normal.
SupportPlane rateSupportPlane(const Plane& plane, const std::vector<Eigen::Vector3f>& object_W,
                              const Eigen::Vector3d& gravity_W, const SupportPlaneConfig& config = {});

/// How far `point_W`, projected on `plane`, lies outside the convex hull of the points of
/// `surface_W` (the points seen on the plane, projected too) within radius_m of it [m]: 0
/// inside, +inf when fewer than 3 of them (or only collinear ones) are that near. An object
/// rests only on a surface that reaches under its centre of mass, and the camera sees that
/// surface around the object's base: with radius_m a little more than the object's own
/// radius, a plane passes when it was seen on several sides of the object close by. The top of
/// a lying box beside an apple in a heap is a horizontal plane under the apple's centroid (YCB
/// heap 4: 3 cm above the table), and its inliers, with the slices of every side face that
/// crosses its height, surround the apple farther out -- but near the apple they lie on one
/// side only. The object hides the surface right under it: compare with a margin. Throws
/// nudge::Error for a plane without a finite non-zero normal, a non-finite point or a negative
/// radius.
double distanceOutsideSurface(const Plane& plane, const std::vector<Eigen::Vector3f>& surface_W,
                              const Eigen::Vector3d& point_W, double radius_m);

/// Options of standingSurface().
struct StandingSurfaceConfig {
  /// Planes tilted more than this from horizontal are not considered [deg]: a table is level to
  /// within a degree or two and a head camera's pose adds about as much, while the tilted faces
  /// of neighbours in a heap that the §4.1.1 rating can prefer are 10 deg and more.
  double max_tilt_deg = 5.0;
  /// An object point is under a plane when more than this below it [m]: depth noise at 70 cm and
  /// the plane fit's misfit across the object.
  double below_tolerance_m = 0.01;
  /// A plane with more than this share of the object's points under it cuts through the object.
  double max_below_fraction = 0.05;
  /// The seen object's centroid lies at least this above a surface it stands on [m]: the camera
  /// sees an object from above, so even a 2-cm flat box has its seen centroid near its top. A
  /// plane closer under the centroid runs through the object -- a face of its own or a
  /// neighbour's level with its top (YCB heap 29: a lying bleach bottle, seen 8 mm above such a
  /// plane, had every grasp colliding with it).
  double min_center_height_m = 0.01;
  /// Empty if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// The surface the object `object_W` (its seen points) stands on, for keeping a hand above it:
/// of `candidates`, the near-horizontal plane (max_tilt_deg) that the object does not cut
/// (max_below_fraction, min_center_height_m) and that is nearest under the object's centroid -- the highest plane
/// under the object. So a neighbouring box's top beside the object is not taken (the object
/// reaches below it), the floor below the table is not (the table is higher), and a box the
/// object lies on is. Normals may point either way. Returns the index in `candidates`, or -1 if
/// none qualifies. Throws nudge::Error for an invalid config, an empty object or a zero gravity.
int standingSurface(const std::vector<Plane>& candidates, const std::vector<Eigen::Vector3f>& object_W,
                    const Eigen::Vector3d& gravity_W, const StandingSurfaceConfig& config = {});

}  // namespace nudge
