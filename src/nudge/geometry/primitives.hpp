#pragma once
// The geometric primitives of thesis §3.1.2 (planes, spheres, cylinders, and the 2-D circles of the
// cylinder search), their minimal-sample solutions as the thesis gives them, and least-squares
// refits on a set of inliers. RANSAC over these lives in ransac.hpp.

#include <Eigen/Core>
#include <cmath>
#include <optional>
#include <span>

namespace nudge {

/// Plane n^T x + d = 0 with |n| = 1, so n^T x + d is the signed distance of x (§3.1.2).
struct Plane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< unit normal
  double d = 0.0;                                     ///< offset [m]
  double signedDistance(const Eigen::Vector3d& p) const { return normal.dot(p) + d; }
};

/// Sphere |x - center| = radius.
struct Sphere {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< [m]
  double radius = 0.0;                               ///< [m]
  double signedDistance(const Eigen::Vector3d& p) const { return (p - center).norm() - radius; }
};

/// Circle |q - center| = radius in a plane.
struct Circle2D {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();  ///< [m]
  double radius = 0.0;                               ///< [m]
  double signedDistance(const Eigen::Vector2d& q) const { return (q - center).norm() - radius; }
};

/// Infinite circular cylinder: the points at distance `radius` from the line through `point`
/// along `axis`.
struct Cylinder {
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  ///< unit axis direction (sign arbitrary)
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< a point on the axis [m]
  double radius = 0.0;                              ///< [m]
  /// Distance of p from the axis minus the radius [m].
  double signedDistance(const Eigen::Vector3d& p) const;
  /// Unit vector from the axis to p, orthogonal to the axis (zero if p is on the axis).
  Eigen::Vector3d radialDirection(const Eigen::Vector3d& p) const;
};

/// A great circle of the unit sphere (the Gaussian image of a cylinder, §3.1.2): the unit vectors
/// orthogonal to `axis`, i.e. the unit sphere cut by the plane through its centre with normal
/// `axis`. For a cylinder, `axis` is the cylinder axis.
struct GreatCircle {
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  ///< unit normal of the cutting plane
  /// |sin| of the angle between the unit vector n and the great circle's plane.
  double distance(const Eigen::Vector3d& n) const { return std::abs(axis.dot(n)); }
};

// ---- Minimal samples (§3.1.2) -------------------------------------------------------------------

/// The plane through three points: n = (p2 - p1) x (p3 - p1), normalized, d = -n^T p1 (§3.1.2).
/// nullopt if the points are (numerically) collinear.
std::optional<Plane> planeFromPoints(const Eigen::Vector3d& p1, const Eigen::Vector3d& p2,
                                     const Eigen::Vector3d& p3);

/// The sphere through four points by the determinant equation |M| = 0 of §3.1.2, M being the 5x5
/// matrix with rows (x^T x, x^T, 1) and (p_i^T p_i, p_i^T, 1):
///   c = 1/2 (|M12|/|M11|, -|M13|/|M11|, |M14|/|M11|),  r^2 = c^T c - |M15|/|M11|,
/// M1j being M without row 1 and column j. (The thesis prints "r = c^T c - ...": that expression
/// is r^2, as expanding |M| along its first row shows.) The four points are first shifted to their
/// centroid, which leaves the formula exact and removes the cancellation of coordinates ~1 m
/// against radii of centimetres. nullopt if |M11| = 0 (the points are coplanar).
std::optional<Sphere> sphereFromPoints(const Eigen::Vector3d& p1, const Eigen::Vector3d& p2,
                                       const Eigen::Vector3d& p3, const Eigen::Vector3d& p4);

/// The circle through three points (§3.1.2), with delta = x1 (y3 - y2) + x2 (y1 - y3) + x3 (y2 - y1):
///   x_c = [(y3 - y2) s1 + (y1 - y3) s2 + (y2 - y1) s3] / (2 delta),
///   y_c = [(x2 - x3) s1 + (x3 - x1) s2 + (x1 - x2) s3] / (2 delta),  s_i = x_i^2 + y_i^2,
///   r = |(x1, y1) - (x_c, y_c)|.
/// (The thesis prints y_c's numerator with the opposite sign, (x3 - x2) s1 + ...; that gives the
/// centre's mirror image in y, e.g. (1, -1) instead of (1, 1) for (2, 1), (1, 2), (0, 1).)
/// Computed relative to the centroid for accuracy. nullopt if the points are collinear.
std::optional<Circle2D> circleFromPoints(const Eigen::Vector2d& q1, const Eigen::Vector2d& q2,
                                         const Eigen::Vector2d& q3);

/// The great circle through two unit normals: axis = n1 x n2, normalized (§3.1.2, "a plane
/// through the origin from two normals"). nullopt if the normals are within `min_angle_rad` of
/// being parallel or antiparallel, where the axis is dominated by noise.
std::optional<GreatCircle> greatCircleFromNormals(const Eigen::Vector3d& n1,
                                                  const Eigen::Vector3d& n2,
                                                  double min_angle_rad = 0.0);

// ---- Least-squares refits -----------------------------------------------------------------------

/// Total-least-squares plane (PCA: normal = eigenvector of the smallest eigenvalue of the points'
/// covariance). nullopt for fewer than 3 points or collinear points.
std::optional<Plane> fitPlaneLeastSquares(std::span<const Eigen::Vector3f> points);

/// Sphere minimizing the sum of squared geometric distances (|p - c| - r)^2: an algebraic
/// (linear) fit to start, then Gauss-Newton. nullopt for fewer than 4 points or a degenerate set.
std::optional<Sphere> fitSphereLeastSquares(std::span<const Eigen::Vector3f> points);

/// Circle minimizing the sum of squared geometric distances: algebraic (Kasa) start, then
/// Gauss-Newton. nullopt for fewer than 3 points or collinear points.
std::optional<Circle2D> fitCircleLeastSquares(std::span<const Eigen::Vector2d> points);

/// Cylinder minimizing the sum of squared geometric distances (distance to axis - r)^2 over axis
/// direction, axis position and radius, by Gauss-Newton from `initial` (e.g. a RANSAC model).
/// The returned `point` is the foot of the points' centroid on the axis. nullopt for fewer than 5
/// points or if the iteration breaks down.
std::optional<Cylinder> fitCylinderLeastSquares(std::span<const Eigen::Vector3f> points,
                                                const Cylinder& initial);

/// Least-squares great circle through unit normals: axis = eigenvector of the smallest eigenvalue
/// of sum n n^T. nullopt for fewer than 2 normals or if they are all (anti)parallel.
std::optional<GreatCircle> fitGreatCircleLeastSquares(std::span<const Eigen::Vector3f> normals);

}  // namespace nudge
