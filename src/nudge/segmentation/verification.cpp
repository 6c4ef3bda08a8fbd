#include "nudge/segmentation/verification.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/geometry/parallel.hpp"

namespace nudge {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
/// Cartesian neighbours examined per point: 8 covers the ring of grid neighbours at stride 1-2,
/// so a point on a colour edge finds its colour on the right side of it.
constexpr int kNeighbours = 8;

/// The weighted colour feature of colored ICP (geometry/colored_icp.cpp, same formula): normalized
/// RGB regularized by +10 per channel, times w_c = color_distance_m / sqrt(2), and brightness
/// times brightness_distance_m.
Eigen::Vector4d colorFeature(const Rgb8& rgb, const VerificationConfig& c) {
  constexpr double kRegularizer = 10.0;
  const double r = rgb[0], g = rgb[1], b = rgb[2];
  const double sum = r + g + b;
  const double scale = c.color_distance_m / std::sqrt(2.0) / (sum + 3.0 * kRegularizer);
  return {scale * (r + kRegularizer), scale * (g + kRegularizer), scale * (b + kRegularizer),
          c.brightness_distance_m * sum / 765.0};
}

/// True if the full-resolution pixel of p_W (seen by camera, X_WC) is flagged in `mask`.
bool inMask(const Eigen::Vector3d& p_W, const CameraModel& camera, const Eigen::Isometry3d& X_WC,
            const cv::Mat& mask) {
  const auto uv = camera.project(X_WC.inverse() * p_W);
  if (!uv || !camera.contains(*uv)) return false;
  const int u = static_cast<int>(std::lround(uv->x()));
  const int v = static_cast<int>(std::lround(uv->y()));
  if (u < 0 || v < 0 || u >= mask.cols || v >= mask.rows) return false;
  return mask.at<unsigned char>(v, u) != 0;
}

void checkMask(const cv::Mat& mask, const CameraModel& camera, const char* what) {
  NUDGE_CHECK(mask.type() == CV_8UC1 && mask.cols == camera.width && mask.rows == camera.height,
              what, " must be CV_8UC1 of the camera's size ", camera.width, "x", camera.height,
              ", got ", mask.cols, "x", mask.rows, " type ", mask.type());
}

}  // namespace

std::string VerificationConfig::validate() const {
  std::ostringstream e;
  if (!(color_distance_m >= 0.0))
    e << "color_distance_m = " << color_distance_m << " must be >= 0";
  else if (!(brightness_distance_m >= 0.0))
    e << "brightness_distance_m = " << brightness_distance_m << " must be >= 0";
  else if (!(match_max_cartesian_m > 0.0))
    e << "match_max_cartesian_m = " << match_max_cartesian_m << " must be > 0";
  else if (!(match_max_color_error >= 0.0 && match_max_color_error <= 1.0))
    e << "match_max_color_error = " << match_max_color_error << " must be in [0, 1]";
  else if (!(max_mean_cartesian_error_m > 0.0))
    e << "max_mean_cartesian_error_m = " << max_mean_cartesian_error_m << " must be > 0";
  else if (!(max_mean_color_error >= 0.0 && max_mean_color_error <= 1.0))
    e << "max_mean_color_error = " << max_mean_color_error << " must be in [0, 1]";
  else if (!(min_matched_fraction >= 0.0 && min_matched_fraction <= 1.0))
    e << "min_matched_fraction = " << min_matched_fraction << " must be in [0, 1]";
  else if (!(min_changed_fraction >= 0.0 && min_changed_fraction <= 1.0))
    e << "min_changed_fraction = " << min_changed_fraction << " must be in [0, 1]";
  else if (!(min_motion_m >= 0.0))
    e << "min_motion_m = " << min_motion_m << " must be >= 0";
  else if (!(candidate_min_distance_m >= 0.0))
    e << "candidate_min_distance_m = " << candidate_min_distance_m << " must be >= 0";
  else if (!(candidate_max_distance_m > candidate_min_distance_m))
    e << "candidate_max_distance_m = " << candidate_max_distance_m
      << " must be > candidate_min_distance_m = " << candidate_min_distance_m;
  return e.str();
}

double fractionMovedIntoSupport(const PointCloud& hypothesis_old, const Eigen::Isometry3d& X_new_old,
                                const Eigen::Vector4d& support_W, const Eigen::Vector3d& camera_W,
                                double inside_depth_m, double margin_m) {
  const Eigen::Vector3d n = support_W.head<3>();
  int above = 0, sunk = 0;
  for (const Eigen::Vector3f& pf : hypothesis_old.points_W) {
    const Eigen::Vector3d p = pf.cast<double>();
    const Eigen::Vector3d ray = p - camera_W;
    const double length = ray.norm();
    const Eigen::Vector3d inside = length > 0.0 ? p + (inside_depth_m / length) * ray : p;
    // A point of the support itself (a hypothesis may hold some) has its material below the
    // plane before any motion: it tells nothing about this one.
    if (n.dot(inside) + support_W.w() < -margin_m) continue;
    ++above;
    if (n.dot(X_new_old * inside) + support_W.w() < -margin_m) ++sunk;
  }
  return above > 0 ? static_cast<double>(sunk) / static_cast<double>(above) : 0.0;
}

std::vector<PointMatch> matchToScene(const PointCloud& points_W, const PointCloud& scene,
                                     const KdTree3f& tree, double max_radius_m,
                                     const VerificationConfig& config, int num_threads) {
  NUDGE_CHECK(tree.size() == scene.size(), "matchToScene: tree has ", tree.size(),
              " points, scene ", scene.size());
  const double max_color_m = std::hypot(config.color_distance_m, config.brightness_distance_m);
  std::vector<PointMatch> out(points_W.size());
  const double sq_reach = max_radius_m * max_radius_m;
  detail::parallelFor(
      static_cast<int>(points_W.size()), num_threads, 256, [&](int begin, int end, int) {
        std::vector<KdNeighbor> nn;
        for (int i = begin; i < end; ++i) {
          PointMatch m;
          m.cartesian_m = m.joint_m = std::numeric_limits<double>::infinity();
          m.color = 1.0;
          tree.knn(points_W.points_W[i], kNeighbours, nn);
          const Eigen::Vector4d fi = colorFeature(points_W.colors[i], config);
          for (const KdNeighbor& n : nn) {
            if (n.index < 0 || n.sq_dist > sq_reach) continue;
            const double dc = (fi - colorFeature(scene.colors[n.index], config)).norm();
            const double joint = std::sqrt(static_cast<double>(n.sq_dist) + dc * dc);
            if (joint < m.joint_m) {
              m.joint_m = joint;
              m.cartesian_m = std::sqrt(static_cast<double>(n.sq_dist));
              m.color = max_color_m > 0.0 ? dc / max_color_m : 0.0;
            }
          }
          out[i] = m;
        }
      });
  return out;
}

VerificationResult verifyMotion(const PointCloud& hypothesis_old,
                                const Eigen::Isometry3d& X_new_old, const OrganizedCloud& scene_new,
                                const cv::Mat& changed_mask, const VerificationConfig& config) {
  const KdTree3f tree(scene_new.cloud.points_W);
  return verifyMotion(hypothesis_old, X_new_old, scene_new, tree, changed_mask, config);
}

VerificationResult verifyMotion(const PointCloud& hypothesis_old,
                                const Eigen::Isometry3d& X_new_old, const OrganizedCloud& scene_new,
                                const KdTree3f& scene_tree, const cv::Mat& changed_mask,
                                const VerificationConfig& config, int num_threads) {
  const std::string err = config.validate();
  NUDGE_CHECK(err.empty(), "VerificationConfig: ", err);
  checkMask(changed_mask, scene_new.camera, "verifyMotion: changed_mask");
  VerificationResult r;
  const int n = static_cast<int>(hypothesis_old.size());
  if (n == 0) {
    r.reason = "empty hypothesis";
    return r;
  }

  // Motion: centroid displacement, rotation angle, mean point displacement.
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double motion_sum = 0.0;
  for (const auto& p : hypothesis_old.points_W) {
    const Eigen::Vector3d q = p.cast<double>();
    centroid += q;
    motion_sum += (X_new_old * q - q).norm();
  }
  centroid /= n;
  r.translation_m = (X_new_old * centroid - centroid).norm();
  r.rotation_deg = Eigen::AngleAxisd(X_new_old.linear()).angle() * kRadToDeg;
  r.motion_m = motion_sum / n;

  // Match the moved points to the new scene; project them into the changed mask.
  const PointCloud moved = hypothesis_old.transformed(X_new_old);
  const std::vector<PointMatch> match = matchToScene(
      moved, scene_new.cloud, scene_tree, config.match_max_cartesian_m, config, num_threads);
  int matched = 0, in_changed = 0;
  double sum_cart = 0.0, sum_color = 0.0;
  for (int i = 0; i < n; ++i) {
    const bool changed =
        inMask(moved.points_W[i].cast<double>(), scene_new.camera, scene_new.X_WC, changed_mask);
    in_changed += changed ? 1 : 0;
    const PointMatch& m = match[i];
    const bool good =
        m.cartesian_m <= config.match_max_cartesian_m && m.color <= config.match_max_color_error;
    if (good) {
      ++matched;
      sum_cart += m.cartesian_m;
      sum_color += m.color;
      if (changed) r.confirmed.push_back(i);  // §3.4.1: matches well AND lies in a changed region
    }
  }
  r.matched_fraction = static_cast<double>(matched) / n;
  r.changed_fraction = static_cast<double>(in_changed) / n;
  r.mean_cartesian_error_m = matched > 0 ? sum_cart / matched : 0.0;
  r.mean_color_error = matched > 0 ? sum_color / matched : 0.0;

  // The criteria of §3.3.4, cheapest explanation first.
  std::ostringstream why;
  if (r.matched_fraction < config.min_matched_fraction) {
    why << "no good match: " << matched << " of " << n << " points matched (" << r.matched_fraction
        << " < min_matched_fraction " << config.min_matched_fraction << ")";
  } else if (r.mean_cartesian_error_m > config.max_mean_cartesian_error_m) {
    why << "no good match: mean cartesian error " << r.mean_cartesian_error_m << " m > "
        << config.max_mean_cartesian_error_m;
  } else if (r.mean_color_error > config.max_mean_color_error) {
    why << "no good match: mean colour error " << r.mean_color_error << " > "
        << config.max_mean_color_error;
  } else if (r.motion_m < config.min_motion_m) {
    why << "motion too small: mean point displacement " << r.motion_m << " m < min_motion_m "
        << config.min_motion_m;
  } else if (r.changed_fraction < config.min_changed_fraction) {
    why << "new place not in a changed region: " << r.changed_fraction
        << " of the points < min_changed_fraction " << config.min_changed_fraction;
  } else {
    r.verified = true;
    why << "verified: moved " << r.translation_m << " m, " << r.rotation_deg << " deg; "
        << r.confirmed.size() << " of " << n << " points confirmed";
  }
  r.reason = why.str();
  return r;
}

std::vector<int> candidatePoints(const PointCloud& confirmed_new_W,
                                 const Eigen::Isometry3d& X_new_old,
                                 const OrganizedCloud& scene_new, const cv::Mat& changed_mask,
                                 const CameraModel& camera_old, const Eigen::Isometry3d& X_WC_old,
                                 const VerificationConfig& config) {
  const std::string err = config.validate();
  NUDGE_CHECK(err.empty(), "VerificationConfig: ", err);
  checkMask(changed_mask, scene_new.camera, "candidatePoints: changed_mask");
  checkMask(changed_mask, camera_old, "candidatePoints: changed_mask (old camera)");
  std::vector<int> out;
  if (confirmed_new_W.empty()) return out;

  // Only scene points inside the confirmed points' box grown by the reach can qualify.
  Eigen::Vector3f lo = confirmed_new_W.points_W[0], hi = lo;
  for (const auto& p : confirmed_new_W.points_W) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const auto reach = static_cast<float>(config.candidate_max_distance_m);
  lo.array() -= reach;
  hi.array() += reach;
  const KdTree3f tree(confirmed_new_W.points_W);
  const Eigen::Isometry3d X_old_new = X_new_old.inverse();
  const double sq_min = config.candidate_min_distance_m * config.candidate_min_distance_m;
  const double sq_max = config.candidate_max_distance_m * config.candidate_max_distance_m;
  const PointCloud& scene = scene_new.cloud;
  for (int i = 0; i < static_cast<int>(scene.size()); ++i) {
    const Eigen::Vector3f& p = scene.points_W[i];
    if ((p.array() < lo.array()).any() || (p.array() > hi.array()).any()) continue;
    // In a changed pixel of the new frame (its own pixel, or its projection if unorganized).
    const Eigen::Vector2i px = scene.pixels[i];
    const bool changed_new =
        px.x() >= 0 ? changed_mask.at<unsigned char>(px.y(), px.x()) != 0
                    : inMask(p.cast<double>(), scene_new.camera, scene_new.X_WC, changed_mask);
    if (!changed_new) continue;
    // Near a confirmed point but not coinciding with one.
    const KdNeighbor nn = tree.nearest(p);
    if (nn.index < 0 || nn.sq_dist < sq_min || nn.sq_dist > sq_max) continue;
    // Its old position was in a changed region too.
    if (!inMask(X_old_new * p.cast<double>(), camera_old, X_WC_old, changed_mask)) continue;
    out.push_back(i);
  }
  return out;
}

}  // namespace nudge
