#include "nudge/shape/support_planes.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/geometry/kdtree.hpp"
#include "nudge/geometry/normals.hpp"
#include "nudge/geometry/ransac.hpp"

namespace nudge {

std::string SupportPlaneConfig::validate() const {
  std::ostringstream e;
  auto positive = [&](const char* name, double v) {
    if (!(v > 0.0) || !std::isfinite(v)) e << name << " = " << v << " must be positive; ";
  };
  auto non_negative = [&](const char* name, double v) {
    if (!(v >= 0.0) || !std::isfinite(v)) e << name << " = " << v << " must be >= 0; ";
  };
  positive("neighborhood_radii", neighborhood_radii);
  non_negative("object_exclusion_m", object_exclusion_m);
  if (max_neighborhood_points < 10)
    e << "max_neighborhood_points = " << max_neighborhood_points << " must be >= 10; ";
  positive("distance_threshold_m", distance_threshold_m);
  if (max_iterations < 1) e << "max_iterations = " << max_iterations << " must be >= 1; ";
  if (!(min_plane_fraction >= 0.0 && min_plane_fraction < 1.0))
    e << "min_plane_fraction = " << min_plane_fraction << " must be in [0, 1); ";
  if (min_plane_points < 3) e << "min_plane_points = " << min_plane_points << " must be >= 3; ";
  if (max_planes < 1) e << "max_planes = " << max_planes << " must be >= 1; ";
  if (!(max_tilt_deg > 0.0 && max_tilt_deg <= 90.0))
    e << "max_tilt_deg = " << max_tilt_deg << " must be in (0, 90]; ";
  non_negative("tilt_weight_per_rad", tilt_weight_per_rad);
  non_negative("below_weight", below_weight);
  non_negative("gap_weight_per_m", gap_weight_per_m);
  non_negative("below_tolerance_m", below_tolerance_m);
  if (!(gap_quantile >= 0.0 && gap_quantile < 1.0))
    e << "gap_quantile = " << gap_quantile << " must be in [0, 1); ";
  if (max_kept < 1) e << "max_kept = " << max_kept << " must be >= 1; ";
  if (!(surface_max_normal_angle_deg >= 0.0 && surface_max_normal_angle_deg <= 90.0))
    e << "surface_max_normal_angle_deg = " << surface_max_normal_angle_deg
      << " must be in [0, 90]; ";
  if (surface_normal_k < 3) e << "surface_normal_k = " << surface_normal_k << " must be >= 3; ";
  std::string s = e.str();
  if (!s.empty()) s.resize(s.size() - 2);
  return s;
}

SupportPlane rateSupportPlane(const Plane& plane, const std::vector<Eigen::Vector3f>& object_W,
                              const Eigen::Vector3d& gravity_W, const SupportPlaneConfig& config) {
  NUDGE_CHECK(!object_W.empty(), "rateSupportPlane: the object has no points");
  NUDGE_CHECK(gravity_W.allFinite() && gravity_W.norm() > 1e-9,
              "rateSupportPlane: gravity must be a finite non-zero vector");
  const double norm = plane.normal.norm();
  NUDGE_CHECK(norm > 1e-9 && plane.normal.allFinite() && std::isfinite(plane.d),
              "rateSupportPlane: the plane needs a finite non-zero normal and a finite offset");
  const Eigen::Vector3d up = -gravity_W.normalized();
  SupportPlane s;
  s.plane = Plane{plane.normal / norm, plane.d / norm};
  if (s.plane.normal.dot(up) < 0.0) s.plane = Plane{-s.plane.normal, -s.plane.d};
  s.tilt_deg = std::acos(std::clamp(s.plane.normal.dot(up), -1.0, 1.0)) * 180.0 / M_PI;
  std::vector<double> heights(object_W.size());
  int below = 0;
  for (std::size_t i = 0; i < object_W.size(); ++i) {
    heights[i] = s.plane.signedDistance(object_W[i].cast<double>());
    if (heights[i] < -config.below_tolerance_m) ++below;
  }
  s.below_fraction = static_cast<double>(below) / static_cast<double>(object_W.size());
  const auto nth = heights.begin() + static_cast<std::ptrdiff_t>(
                                         config.gap_quantile * static_cast<double>(heights.size() - 1));
  std::nth_element(heights.begin(), nth, heights.end());
  s.gap_m = std::max(0.0, *nth);
  s.rating = config.tilt_weight_per_rad * s.tilt_deg * M_PI / 180.0 +
             config.below_weight * s.below_fraction + config.gap_weight_per_m * s.gap_m;
  return s;
}

SupportPlaneResult findSupportPlanes(const std::vector<Eigen::Vector3f>& object_W,
                                     const std::vector<Eigen::Vector3f>& scene_W,
                                     const Eigen::Vector3d& gravity_W,
                                     const SupportPlaneConfig& config) {
  const std::string error = config.validate();
  NUDGE_CHECK(error.empty(), "SupportPlaneConfig: ", error);
  NUDGE_CHECK(!object_W.empty(), "findSupportPlanes: the object has no points");
  NUDGE_CHECK(gravity_W.allFinite() && gravity_W.norm() > 1e-9,
              "findSupportPlanes: gravity must be a finite non-zero vector");

  SupportPlaneResult result;
  // Object centre and radius r_obj. The largest distance from the centroid stands in for half
  // the largest diameter: equal for symmetric shapes, and at most the diameter for any shape.
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  for (const auto& p : object_W) center += p.cast<double>();
  center /= static_cast<double>(object_W.size());
  double radius = 0.0;
  for (const auto& p : object_W) radius = std::max(radius, (p.cast<double>() - center).norm());
  result.object_center_W = center;
  result.object_radius_m = radius;

  // Neighbourhood: scene within neighborhood_radii * r_obj, without the object's own points.
  const double reach = config.neighborhood_radii * std::max(radius, 0.01);
  const KdTree3f object_tree(object_W);
  std::vector<Eigen::Vector3f> near;
  for (const auto& q : scene_W)
    if (q.allFinite() && (q.cast<double>() - center).norm() <= reach) near.push_back(q);
  // Thin to twice the RANSAC's share before the (KD-tree) object test: the object covers at
  // most about half of its neighbourhood.
  const std::size_t pre_max = 2 * static_cast<std::size_t>(config.max_neighborhood_points);
  if (near.size() > pre_max) {
    const double step = static_cast<double>(near.size()) / static_cast<double>(pre_max);
    std::vector<Eigen::Vector3f> thinned;
    thinned.reserve(pre_max);
    for (std::size_t i = 0; i < pre_max; ++i)
      thinned.push_back(near[static_cast<std::size_t>(static_cast<double>(i) * step)]);
    near.swap(thinned);
  }
  if (config.object_exclusion_m > 0.0) {
    const float r2 = static_cast<float>(config.object_exclusion_m * config.object_exclusion_m);
    std::erase_if(near, [&](const Eigen::Vector3f& q) { return object_tree.nearest(q).sq_dist < r2; });
  }
  result.neighborhood_points = static_cast<int>(near.size());
  if (near.size() > static_cast<std::size_t>(config.max_neighborhood_points)) {
    // Deterministic thinning: every k-th point keeps the spatial spread of the scan order.
    const double step = static_cast<double>(near.size()) / config.max_neighborhood_points;
    std::vector<Eigen::Vector3f> thinned;
    thinned.reserve(static_cast<std::size_t>(config.max_neighborhood_points));
    for (int i = 0; i < config.max_neighborhood_points; ++i)
      thinned.push_back(near[static_cast<std::size_t>(i * step)]);
    near.swap(thinned);
  }
  const int min_inliers = std::max(
      config.min_plane_points,
      static_cast<int>(std::ceil(config.min_plane_fraction * static_cast<double>(near.size()))));
  if (static_cast<int>(near.size()) < min_inliers) {
    result.message = "the neighbourhood holds " + std::to_string(near.size()) +
                     " scene points, fewer than a plane needs (" + std::to_string(min_inliers) +
                     ")";
    return result;
  }

  // Iterative RANSAC (§4.1.1): the plane with most support, removed, repeated.
  PlaneExtractionConfig extraction;
  extraction.ransac.distance_threshold_m = config.distance_threshold_m;
  extraction.ransac.normal_angle_tol_deg = 0.0;  // the neighbourhood carries no normals
  extraction.ransac.max_iterations = config.max_iterations;
  extraction.ransac.min_inliers = min_inliers;
  extraction.max_planes = config.max_planes;
  extraction.split_clusters = false;
  Rng rng(config.seed);
  const PointCloud neighborhood = PointCloud::fromPoints(std::move(near));
  const PlaneExtractionResult planes = extractPlanes(neighborhood, extraction, rng);
  result.planes_found = static_cast<int>(planes.planes.size());

  // Where each plane's surface was seen: its inliers whose own normal lies along it
  // (SupportPlaneConfig::surface_max_normal_angle_deg).
  std::vector<Eigen::Vector3f> surface_normals;
  if (!planes.planes.empty() && config.surface_max_normal_angle_deg < 90.0) {
    KnnNormalConfig knn;
    knn.k = config.surface_normal_k;
    knn.max_radius_m = 0.015;
    knn.num_threads = 1;
    surface_normals = estimateKnnNormals(neighborhood, knn).normals_W;
  }
  const double min_cos = std::cos(config.surface_max_normal_angle_deg * M_PI / 180.0);

  // Rating (§4.1.1): tilt to gravity, share of object points below, and (ours) the gap.
  for (const ExtractedPlane& extracted : planes.planes) {
    SupportPlane s = rateSupportPlane(extracted.plane, object_W, gravity_W, config);
    if (s.tilt_deg > config.max_tilt_deg) continue;
    s.num_inliers = static_cast<int>(extracted.inliers.size());
    s.inliers_W.reserve(extracted.inliers.size());
    for (const int i : extracted.inliers) {
      const auto k = static_cast<std::size_t>(i);
      if (!surface_normals.empty() &&
          std::abs(surface_normals[k].cast<double>().dot(s.plane.normal)) < min_cos)
        continue;  // zero (unknown) normals fail too
      s.inliers_W.push_back(neighborhood.points_W[k]);
    }
    result.planes.push_back(s);
  }
  std::stable_sort(result.planes.begin(), result.planes.end(),
                   [](const SupportPlane& a, const SupportPlane& b) { return a.rating < b.rating; });
  if (static_cast<int>(result.planes.size()) > config.max_kept)
    result.planes.resize(static_cast<std::size_t>(config.max_kept));
  if (result.planes.empty())
    result.message = planes.planes.empty()
                         ? "no plane with " + std::to_string(min_inliers) +
                               " inliers in the object's neighbourhood"
                         : "no plane within " + std::to_string(config.max_tilt_deg) +
                               " deg of horizontal in the object's neighbourhood";
  return result;
}

double distanceOutsideSurface(const Plane& plane, const std::vector<Eigen::Vector3f>& surface_W,
                              const Eigen::Vector3d& point_W, double radius_m) {
  const double norm = plane.normal.norm();
  NUDGE_CHECK(norm > 1e-9 && plane.normal.allFinite(),
              "distanceOutsideSurface: the plane needs a finite non-zero normal");
  NUDGE_CHECK(point_W.allFinite(), "distanceOutsideSurface: the point is not finite");
  NUDGE_CHECK(radius_m >= 0.0, "distanceOutsideSurface: the radius must be >= 0, got ", radius_m);
  // Coordinates in the plane: any two unit vectors perpendicular to the normal and each other.
  const Eigen::Vector3d n = plane.normal / norm;
  const Eigen::Vector3d u = n.unitOrthogonal();
  const Eigen::Vector3d v = n.cross(u);
  std::vector<cv::Point2f> in_plane;
  in_plane.reserve(surface_W.size());
  for (const Eigen::Vector3f& p : surface_W) {
    if (!p.allFinite()) continue;
    const Eigen::Vector3d q = p.cast<double>() - point_W;
    const double a = q.dot(u), b = q.dot(v);
    if (a * a + b * b > radius_m * radius_m) continue;
    in_plane.emplace_back(static_cast<float>(a), static_cast<float>(b));
  }
  if (in_plane.size() < 3) return std::numeric_limits<double>::infinity();
  std::vector<cv::Point2f> hull;
  cv::convexHull(in_plane, hull);
  if (hull.size() < 3 || std::abs(cv::contourArea(hull)) < 1e-12)
    return std::numeric_limits<double>::infinity();
  // pointPolygonTest: positive inside, negative outside, the distance to the nearest edge.
  return std::max(0.0, -cv::pointPolygonTest(hull, cv::Point2f(0.0F, 0.0F), true));
}

std::string StandingSurfaceConfig::validate() const {
  std::ostringstream e;
  if (!(max_tilt_deg > 0.0 && max_tilt_deg <= 90.0))
    e << "max_tilt_deg = " << max_tilt_deg << " must be in (0, 90]; ";
  if (!(below_tolerance_m >= 0.0 && std::isfinite(below_tolerance_m)))
    e << "below_tolerance_m = " << below_tolerance_m << " must be >= 0; ";
  if (!(max_below_fraction >= 0.0 && max_below_fraction < 1.0))
    e << "max_below_fraction = " << max_below_fraction << " must be in [0, 1); ";
  if (!(min_center_height_m >= 0.0 && std::isfinite(min_center_height_m)))
    e << "min_center_height_m = " << min_center_height_m << " must be >= 0 and finite; ";
  std::string s = e.str();
  if (!s.empty()) s.resize(s.size() - 2);
  return s;
}

int standingSurface(const std::vector<Plane>& candidates, const std::vector<Eigen::Vector3f>& object_W,
                    const Eigen::Vector3d& gravity_W, const StandingSurfaceConfig& config) {
  const std::string error = config.validate();
  NUDGE_CHECK(error.empty(), "StandingSurfaceConfig: ", error);
  NUDGE_CHECK(!object_W.empty(), "standingSurface: the object has no points");
  NUDGE_CHECK(gravity_W.allFinite() && gravity_W.norm() > 1e-9,
              "standingSurface: gravity must be a finite non-zero vector");
  const Eigen::Vector3d up = -gravity_W.normalized();
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  for (const auto& p : object_W) center += p.cast<double>();
  center /= static_cast<double>(object_W.size());
  const double cos_max_tilt = std::cos(config.max_tilt_deg * M_PI / 180.0);
  const std::size_t max_below =
      static_cast<std::size_t>(config.max_below_fraction * static_cast<double>(object_W.size()));
  int best = -1;
  double best_height = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    Plane plane = candidates[k];
    const double norm = plane.normal.norm();
    if (!(norm > 1e-9) || !plane.normal.allFinite() || !std::isfinite(plane.d)) continue;
    plane.normal /= norm;
    plane.d /= norm;
    if (plane.normal.dot(up) < 0.0) {
      plane.normal = -plane.normal;
      plane.d = -plane.d;
    }
    if (plane.normal.dot(up) < cos_max_tilt) continue;
    const double height = plane.signedDistance(center);  // of the centroid above the plane
    if (!(height >= config.min_center_height_m) || height >= best_height) continue;
    std::size_t below = 0;
    for (const auto& p : object_W)
      if (plane.signedDistance(p.cast<double>()) < -config.below_tolerance_m && ++below > max_below)
        break;
    if (below > max_below) continue;
    best = static_cast<int>(k);
    best_height = height;
  }
  return best;
}

}  // namespace nudge
