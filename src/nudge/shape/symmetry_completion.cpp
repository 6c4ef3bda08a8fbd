#include "nudge/shape/symmetry_completion.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <unordered_set>

#include "nudge/core/check.hpp"
#include "nudge/geometry/clustering.hpp"
#include "nudge/geometry/kdtree.hpp"
#include "nudge/geometry/parallel.hpp"

namespace nudge {

std::string SymmetryCompletionConfig::validate() const {
  std::ostringstream e;
  const std::string support_error = support.validate();
  if (!support_error.empty()) e << "support: " << support_error << "; ";
  auto positive = [&](const char* name, double v) {
    if (!(v > 0.0) || !std::isfinite(v)) e << name << " = " << v << " must be positive; ";
  };
  auto non_negative = [&](const char* name, double v) {
    if (!(v >= 0.0) || !std::isfinite(v)) e << name << " = " << v << " must be >= 0; ";
  };
  if (num_positions < 1) e << "num_positions = " << num_positions << " must be >= 1; ";
  if (num_orientations < 1) e << "num_orientations = " << num_orientations << " must be >= 1; ";
  if (!(max_rotation_deg >= 0.0 && max_rotation_deg <= 90.0))
    e << "max_rotation_deg = " << max_rotation_deg << " must be in [0, 90]; ";
  if (!(position_quantile_low >= 0.0 && position_quantile_low <= position_quantile_high &&
        position_quantile_high <= 1.0))
    e << "position_quantile_low = " << position_quantile_low << " and position_quantile_high = "
      << position_quantile_high << " must satisfy 0 <= low <= high <= 1; ";
  if (max_rating_points < 10)
    e << "max_rating_points = " << max_rating_points << " must be >= 10; ";
  if (visibility_downscale < 1 || visibility_downscale > 16)
    e << "visibility_downscale = " << visibility_downscale << " must be in [1, 16]; ";
  if (mask_close_cells < 0 || mask_close_cells > 20)
    e << "mask_close_cells = " << mask_close_cells << " must be in [0, 20]; ";
  positive("depth_tolerance_m", depth_tolerance_m);
  non_negative("consistent_score", consistent_score);
  non_negative("behind_score", behind_score);
  non_negative("violation_weight_per_m", violation_weight_per_m);
  non_negative("below_weight_per_m", below_weight_per_m);
  positive("max_violation_m", max_violation_m);
  non_negative("support_rating_weight", support_rating_weight);
  positive("side_slice_factor", side_slice_factor);
  non_negative("side_edge_factor", side_edge_factor);
  positive("bottom_band_factor", bottom_band_factor);
  non_negative("fusion_voxel_m", fusion_voxel_m);
  non_negative("outlier_link_m", outlier_link_m);
  if (!(outlier_min_fraction >= 0.0 && outlier_min_fraction <= 1.0))
    e << "outlier_min_fraction = " << outlier_min_fraction << " must be in [0, 1]; ";
  if (min_points < 3) e << "min_points = " << min_points << " must be >= 3; ";
  if (num_threads < 0) e << "num_threads = " << num_threads << " must be >= 0; ";
  std::string s = e.str();
  if (!s.empty()) s.resize(s.size() - 2);
  return s;
}

Rgb8 categoryColor(PointCategory category) {
  switch (category) {
    case PointCategory::kOriginal: return {220, 40, 40};
    case PointCategory::kMirrored: return {40, 180, 60};
    case PointCategory::kSide: return {30, 50, 170};
    case PointCategory::kBottom: return {110, 190, 240};
  }
  return {128, 128, 128};
}

const char* categoryName(PointCategory category) {
  switch (category) {
    case PointCategory::kOriginal: return "original";
    case PointCategory::kMirrored: return "mirrored";
    case PointCategory::kSide: return "side";
    case PointCategory::kBottom: return "bottom";
  }
  return "unknown";
}

const char* toString(CompletionStatus status) {
  switch (status) {
    case CompletionStatus::kNotRun: return "not_run";
    case CompletionStatus::kCompleted: return "completed";
    case CompletionStatus::kTooFewPoints: return "too_few_points";
    case CompletionStatus::kNoSupportPlane: return "no_support_plane";
    case CompletionStatus::kDegenerate: return "degenerate";
  }
  return "unknown";
}

PointCloud CompletionResult::categoryCloud() const {
  PointCloud cloud;
  cloud.reserve(points_R.size());
  for (std::size_t i = 0; i < points_R.size(); ++i)
    cloud.push_back(points_R[i], categoryColor(categories[i]));
  return cloud;
}

PointCloud CompletionResult::colorCloud() const {
  PointCloud cloud;
  cloud.reserve(points_R.size());
  for (std::size_t i = 0; i < points_R.size(); ++i) cloud.push_back(points_R[i], colors[i]);
  return cloud;
}

namespace {

using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// What one view tells about a point in R, on a grid of 1/scale of the frame (§4.1.4): the
/// object's closed mask, the object's nearest depth per cell, the nearest observed depth per cell
/// and the distance of each cell to the mask.
class Visibility {
 public:
  Visibility(const std::vector<Eigen::Vector3f>& object_R, const CompletionView& view,
             const Eigen::Isometry3d& X_CR, const SymmetryCompletionConfig& config)
      : camera_(view.camera), scale_(config.visibility_downscale) {
    R_CR_ = X_CR.rotation().cast<float>();
    p_CR_ = X_CR.translation().cast<float>();
    w_ = (camera_.width + scale_ - 1) / scale_;
    h_ = (camera_.height + scale_ - 1) / scale_;
    constexpr float kInf = std::numeric_limits<float>::infinity();
    mask_ = cv::Mat::zeros(h_, w_, CV_8U);
    zbuf_ = cv::Mat(h_, w_, CV_32F, cv::Scalar(kInf));
    for (const auto& p : object_R) {
      int cell = 0;
      float z = 0.0f;
      if (!cellOf(p, &cell, &z)) continue;
      mask_.data[cell] = 255;
      float& zb = zbuf_.ptr<float>()[cell];
      zb = std::min(zb, z);
    }
    // Close the mask (§4.1.4) and give the closed cells the depth of their neighbours.
    const int r = config.mask_close_cells;
    if (r > 0) {
      const cv::Mat disc = cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * r + 1, 2 * r + 1});
      cv::morphologyEx(mask_, mask_, cv::MORPH_CLOSE, disc);
      for (int iteration = 0; iteration < 2 * r + 2; ++iteration) {
        cv::Mat eroded;
        cv::erode(zbuf_, eroded, cv::Mat());  // 3x3 minimum: spreads the nearest depth
        bool unfilled = false;
        for (int i = 0; i < w_ * h_; ++i) {
          float& zb = zbuf_.ptr<float>()[i];
          if (mask_.data[i] && zb == kInf) {
            zb = eroded.ptr<float>()[i];
            unfilled = unfilled || zb == kInf;
          }
        }
        if (!unfilled) break;
      }
    }
    // Nearest observed depth per cell (0 = nothing valid was measured there).
    observed_ = cv::Mat::zeros(h_, w_, CV_32F);
    if (!view.depth_m.empty()) {
      for (int v = 0; v < view.depth_m.rows; ++v) {
        const float* row = view.depth_m.ptr<float>(v);
        float* cells = observed_.ptr<float>(v / scale_);
        for (int u = 0; u < view.depth_m.cols; ++u) {
          const float d = row[u];
          if (!(d > 0.0f) || !std::isfinite(d)) continue;
          float& o = cells[u / scale_];
          o = o == 0.0f ? d : std::min(o, d);
        }
      }
    }
    // Distance of every cell outside the mask to the mask, as metres per metre of depth.
    cv::Mat outside = mask_ == 0;
    cv::distanceTransform(outside, distance_, cv::DIST_L2, 3);
    distance_ *= static_cast<float>(scale_) / static_cast<float>(camera_.fx);
  }

  /// How far `p_R` contradicts this view [m]: 0 if it is consistent (coincides with the object's
  /// surface, lies behind it, or is hidden behind something nearer), > 0 if the camera would have
  /// seen it where it saw something else (in front of the object, or beside it with the scene
  /// behind visible), < 0 if the view does not see that place (outside the image).
  /// `coincides` (if given) is set when the point lies on the object's own surface in this view.
  float contradiction(const Eigen::Vector3f& p_R, float tolerance_m, bool* coincides = nullptr) const {
    int cell = 0;
    float z = 0.0f;
    if (!cellOf(p_R, &cell, &z)) return -1.0f;
    if (mask_.data[cell]) {
      const float zb = zbuf_.ptr<float>()[cell];
      if (coincides && std::abs(z - zb) <= tolerance_m) *coincides = true;
      return z < zb - tolerance_m ? zb - z : 0.0f;
    }
    const float observed = observed_.ptr<float>()[cell];
    if (observed > 0.0f && observed < z - tolerance_m) return 0.0f;  // hidden by a nearer surface
    return std::max(distance_.ptr<float>()[cell] * z, tolerance_m);
  }

 private:
  bool cellOf(const Eigen::Vector3f& p_R, int* cell, float* z) const {
    const Eigen::Vector3f p_C = R_CR_ * p_R + p_CR_;
    if (!(p_C.z() > 1e-3f)) return false;
    const float u = static_cast<float>(camera_.fx) * p_C.x() / p_C.z() + static_cast<float>(camera_.cx);
    const float v = static_cast<float>(camera_.fy) * p_C.y() / p_C.z() + static_cast<float>(camera_.cy);
    const float uu = std::floor(u + 0.5f), vv = std::floor(v + 0.5f);
    if (!(uu >= 0.0f && vv >= 0.0f && uu < static_cast<float>(camera_.width) &&
          vv < static_cast<float>(camera_.height)))
      return false;
    *cell = (static_cast<int>(vv) / scale_) * w_ + static_cast<int>(uu) / scale_;
    *z = p_C.z();
    return true;
  }

  CameraModel camera_;
  int scale_ = 1, w_ = 0, h_ = 0;
  Eigen::Matrix3f R_CR_;
  Eigen::Vector3f p_CR_;
  cv::Mat mask_, zbuf_, observed_, distance_;
};

/// The inputs in R, ready for rating.
struct Prepared {
  std::vector<Eigen::Vector3f> points;  ///< original points (fused), R
  std::vector<Rgb8> colors;
  std::vector<Visibility> views;
  std::vector<Eigen::Vector3f> rating_points;  ///< subsample of `points`
  Eigen::Isometry3d X_RC0 = Eigen::Isometry3d::Identity();  ///< principal camera in R
  int outliers = 0;  ///< stray points removed
};

Prepared prepare(const CompletionInput& input, const SymmetryCompletionConfig& config) {
  const std::string error = config.validate();
  NUDGE_CHECK(error.empty(), "SymmetryCompletionConfig: ", error);
  NUDGE_CHECK(!input.views.empty(), "completeShape: no views of the object");
  NUDGE_CHECK(input.gravity_R.allFinite() && input.gravity_R.norm() > 1e-9,
              "completeShape: gravity must be a finite non-zero vector");
  Prepared out;
  std::vector<std::vector<Eigen::Vector3f>> view_points(input.views.size());
  for (std::size_t k = 0; k < input.views.size(); ++k) {
    const CompletionView& view = input.views[k];
    const std::string camera_error = view.camera.validate();
    NUDGE_CHECK(camera_error.empty(), "completeShape: view ", k, ": camera: ", camera_error);
    NUDGE_CHECK(view.object_W.validate().empty(), "completeShape: view ", k, ": ",
                view.object_W.validate());
    NUDGE_CHECK(view.X_RW.matrix().allFinite() && view.X_WC.matrix().allFinite(),
                "completeShape: view ", k, ": non-finite pose");
    if (!view.depth_m.empty())
      NUDGE_CHECK(view.depth_m.type() == CV_32FC1 && view.depth_m.cols == view.camera.width &&
                      view.depth_m.rows == view.camera.height,
                  "completeShape: view ", k, ": depth must be CV_32FC1 of ", view.camera.width,
                  "x", view.camera.height, ", got type ", view.depth_m.type(), " of ",
                  view.depth_m.cols, "x", view.depth_m.rows);
    const Eigen::Isometry3f X_RW = view.X_RW.cast<float>();
    for (std::size_t i = 0; i < view.object_W.size(); ++i) {
      const Eigen::Vector3f& p = view.object_W.points_W[i];
      if (!p.allFinite()) continue;
      view_points[k].push_back(X_RW * p);
      out.points.push_back(view_points[k].back());
      out.colors.push_back(view.object_W.colors[i]);
    }
  }
  // Stray points (flying pixels): components much smaller than the largest are dropped.
  if (config.outlier_link_m > 0.0 && out.points.size() >= 3) {
    ClusterConfig clustering;
    clustering.tolerance_m = config.outlier_link_m;
    clustering.min_size = 1;
    const auto clusters = euclideanClusters(PointCloud::fromPoints(out.points), clustering);
    std::vector<char> keep(out.points.size(), 0);
    const double min_size = config.outlier_min_fraction * static_cast<double>(clusters[0].size());
    for (const auto& c : clusters)
      if (static_cast<double>(c.size()) >= min_size)
        for (int i : c) keep[static_cast<std::size_t>(i)] = 1;
    std::vector<Eigen::Vector3f> points;
    std::vector<Rgb8> colors;
    std::size_t offset = 0;
    for (auto& vp : view_points) {
      std::vector<Eigen::Vector3f> kept;
      for (std::size_t i = 0; i < vp.size(); ++i)
        if (keep[offset + i]) kept.push_back(vp[i]);
      offset += vp.size();
      vp.swap(kept);
    }
    for (std::size_t i = 0; i < out.points.size(); ++i)
      if (keep[i]) {
        points.push_back(out.points[i]);
        colors.push_back(out.colors[i]);
      }
    out.outliers = static_cast<int>(out.points.size() - points.size());
    out.points.swap(points);
    out.colors.swap(colors);
  }
  if (input.views.size() > 1 && config.fusion_voxel_m > 0.0) {
    // One point per voxel, the first seen (the principal view comes first).
    struct KeyHash {
      std::size_t operator()(const Eigen::Vector3i& k) const {
        return static_cast<std::size_t>(k.x()) * 73856093u ^
               static_cast<std::size_t>(k.y()) * 19349663u ^
               static_cast<std::size_t>(k.z()) * 83492791u;
      }
    };
    struct KeyEq {
      bool operator()(const Eigen::Vector3i& a, const Eigen::Vector3i& b) const { return a == b; }
    };
    std::unordered_set<Eigen::Vector3i, KeyHash, KeyEq> seen;
    std::vector<Eigen::Vector3f> points;
    std::vector<Rgb8> colors;
    const float inv = 1.0f / static_cast<float>(config.fusion_voxel_m);
    for (std::size_t i = 0; i < out.points.size(); ++i) {
      const Eigen::Vector3i key = (out.points[i] * inv).array().floor().cast<int>();
      if (!seen.insert(key).second) continue;
      points.push_back(out.points[i]);
      colors.push_back(out.colors[i]);
    }
    out.points.swap(points);
    out.colors.swap(colors);
  }
  for (std::size_t k = 0; k < input.views.size(); ++k) {
    const CompletionView& view = input.views[k];
    const Eigen::Isometry3d X_RC = view.X_RW * view.X_WC;
    out.views.emplace_back(view_points[k], view, X_RC.inverse(), config);
  }
  out.X_RC0 = input.views[0].X_RW * input.views[0].X_WC;
  const std::size_t n = out.points.size();
  const std::size_t m = std::min(n, static_cast<std::size_t>(config.max_rating_points));
  out.rating_points.reserve(m);
  for (std::size_t i = 0; i < m; ++i) out.rating_points.push_back(out.points[i * n / m]);
  return out;
}

/// Largest contradiction of `p` over the views (0 if consistent with all that see it, < 0 if no
/// view sees it).
float contradiction(const std::vector<Visibility>& views, const Eigen::Vector3f& p,
                    float tolerance_m, bool* coincides = nullptr) {
  float worst = -1.0f;
  for (const Visibility& view : views)
    worst = std::max(worst, view.contradiction(p, tolerance_m, coincides));
  return worst;
}

/// §4.1.4: the rating of the plane (c, n unit) over `support`, normalized by the point count.
double rate(const Prepared& prepared, const Plane& support, const Eigen::Vector3f& c,
            const Eigen::Vector3f& n, const SymmetryCompletionConfig& config) {
  const float tolerance = static_cast<float>(config.depth_tolerance_m);
  const float cap = static_cast<float>(config.max_violation_m);
  const Eigen::Vector3f support_n = support.normal.cast<float>();
  const float support_d = static_cast<float>(support.d);
  double sum = 0.0;
  for (const Eigen::Vector3f& p : prepared.rating_points) {
    const Eigen::Vector3f mirrored = p - 2.0f * (p - c).dot(n) * n;  // §4.1.3, |n| = 1
    const float height = support_n.dot(mirrored) + support_d;
    if (height < -tolerance) {  // category 4: below the support
      sum -= config.below_weight_per_m * std::min(-height, cap);
      continue;
    }
    bool coincides = false;
    const float off = contradiction(prepared.views, mirrored, tolerance, &coincides);
    if (off > 0.0f)  // category 3: in front of or beside the original points
      sum -= config.violation_weight_per_m * std::min(off, cap);
    else if (off == 0.0f)  // category 1 (coincides) or 2 (behind)
      sum += coincides ? config.consistent_score : config.behind_score;
  }
  return prepared.rating_points.empty() ? 0.0
                                         : sum / static_cast<double>(prepared.rating_points.size());
}

/// A unit vector orthogonal to the unit vector n.
Eigen::Vector3d orthogonal(const Eigen::Vector3d& n) {
  const Eigen::Vector3d a = std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  return n.cross(a).normalized();
}

struct Candidate {
  int support = 0;
  Eigen::Vector3d c, n;
  double offset_m = 0.0, rotation_deg = 0.0;
};

/// §4.1.2: the symmetry plane candidates over one support plane.
void addCandidates(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& center,
                   const Eigen::Vector3d& camera_origin, int support_index, const Plane& support,
                   const SymmetryCompletionConfig& config, std::vector<Candidate>* out) {
  const Eigen::Vector3d& up = support.normal;
  const Eigen::Vector3d b1 = orthogonal(up), b2 = up.cross(b1);
  // Principal axes of the object projected onto the support plane.
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector3d q = p.cast<double>() - center;
    const Eigen::Vector2d xy(q.dot(b1), q.dot(b2));
    cov += xy * xy.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
  // The projected view direction is the translation axis a_t; straight down it is undefined
  // and the minor principal axis (the object's depth, usually) stands in.
  Eigen::Vector3d view = center - camera_origin;
  view -= view.dot(up) * up;
  const Eigen::Vector2d minor = eig.eigenvectors().col(0), major = eig.eigenvectors().col(1);
  Eigen::Vector3d axis_t = view.norm() > 1e-6 ? Eigen::Vector3d(view.normalized())
                                              : Eigen::Vector3d(minor.x() * b1 + minor.y() * b2);
  // The first spanning vector: the principal axis more orthogonal to the view direction.
  const Eigen::Vector3d e_minor = minor.x() * b1 + minor.y() * b2;
  const Eigen::Vector3d e_major = major.x() * b1 + major.y() * b2;
  const Eigen::Vector3d e1 =
      std::abs(e_major.dot(axis_t)) <= std::abs(e_minor.dot(axis_t)) ? e_major : e_minor;
  Eigen::Vector3d n0 = e1.cross(up).normalized();
  if (n0.dot(axis_t) < 0.0) n0 = -n0;
  // Positions between the quantiles of the object along a_t.
  std::vector<double> along(points.size());
  for (std::size_t i = 0; i < points.size(); ++i)
    along[i] = (points[i].cast<double>() - center).dot(axis_t);
  std::sort(along.begin(), along.end());
  auto quantile = [&](double q) {
    return along[static_cast<std::size_t>(std::lround(q * static_cast<double>(along.size() - 1)))];
  };
  const double lo = quantile(config.position_quantile_low);
  double hi = quantile(config.position_quantile_high);
  if (config.position_extension > 0.0) {
    // (Ours) Beyond the visible depth: an object seen edge-on shows a thin front whose depth
    // quantiles all lie before its centre.
    const Eigen::Vector3d across = up.cross(axis_t).normalized();
    double a_min = std::numeric_limits<double>::infinity(), a_max = -a_min;
    for (const auto& p : points) {
      const double a = (p.cast<double>() - center).dot(across);
      a_min = std::min(a_min, a);
      a_max = std::max(a_max, a);
    }
    hi += config.position_extension * (a_max - a_min);
  }
  const double step_deg = 2.0 * config.max_rotation_deg / config.num_orientations;
  for (int i = 0; i < config.num_positions; ++i) {
    const double t = config.num_positions == 1
                         ? 0.5 * (lo + hi)
                         : lo + (hi - lo) * i / static_cast<double>(config.num_positions - 1);
    for (int j = 0; j < config.num_orientations; ++j) {
      // Orientations step over [-max, max) with 0 (the first candidate) among them: measured on
      // the YCB set, dropping 0 for [-max, max] with both ends costs 0.014 of silhouette IoU.
      const double angle_deg = (j - config.num_orientations / 2) * step_deg;
      Candidate k;
      k.support = support_index;
      k.c = center + t * axis_t;
      k.n = Eigen::AngleAxisd(angle_deg * M_PI / 180.0, up) * n0;
      k.offset_m = t;
      k.rotation_deg = angle_deg;
      out->push_back(k);
    }
  }
}

/// Mean distance of a point to its nearest neighbour (§4.2.1, d), estimated over at most 2000
/// evenly spread query points (a mean over 2000 samples is within ~1 % of the full one).
double meanSpacing(const std::vector<Eigen::Vector3f>& points) {
  const KdTree3f tree(points);
  const std::size_t n = points.size(), m = std::min<std::size_t>(n, 2000);
  double sum = 0.0;
  std::vector<KdNeighbor> nn;
  for (std::size_t i = 0; i < m; ++i) {
    tree.knn(points[i * n / m], 2, nn);
    sum += nn.size() > 1 ? std::sqrt(static_cast<double>(nn[1].sq_dist)) : 0.0;
  }
  return sum / static_cast<double>(m);
}

}  // namespace

double rateSymmetryPlane(const CompletionInput& input, const Plane& support,
                         const Eigen::Vector3d& c, const Eigen::Vector3d& n,
                         const SymmetryCompletionConfig& config) {
  NUDGE_CHECK(n.allFinite() && n.norm() > 1e-9, "rateSymmetryPlane: zero or non-finite normal");
  const Prepared prepared = prepare(input, config);
  return rate(prepared, support, c.cast<float>(), n.normalized().cast<float>(), config);
}

CompletionResult completeShape(const CompletionInput& input,
                               const SymmetryCompletionConfig& config) {
  const auto t_start = Clock::now();
  const Prepared prepared = prepare(input, config);
  const std::vector<Eigen::Vector3f>& points = prepared.points;
  CompletionResult result;
  result.num_outliers = prepared.outliers;
  auto finish = [&](CompletionStatus status, std::string message) {
    result.status = status;
    result.message = std::move(message);
    result.ms.total = msSince(t_start);
    return result;
  };
  if (static_cast<int>(points.size()) < config.min_points)
    return finish(CompletionStatus::kTooFewPoints,
                  "the object has " + std::to_string(points.size()) +
                      " valid points, fewer than min_points = " + std::to_string(config.min_points));

  // Collinear (or coincident) points show no symmetry plane.
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  for (const auto& p : points) center += p.cast<double>();
  center /= static_cast<double>(points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector3d q = p.cast<double>() - center;
    cov += q * q.transpose();
  }
  cov /= static_cast<double>(points.size());
  const Eigen::Vector3d spread =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvalues().cwiseMax(0.0).cwiseSqrt();
  if (spread(1) < 0.002)
    return finish(CompletionStatus::kDegenerate,
                  "the object's points are nearly collinear (second principal spread " +
                      std::to_string(spread(1) * 1000.0) + " mm < 2 mm)");

  // 1. Support planes (§4.1.1).
  auto t0 = Clock::now();
  if (input.support_R) {
    result.support.planes = {rateSupportPlane(*input.support_R, points, input.gravity_R, config.support)};
  } else {
    result.support = findSupportPlanes(points, input.scene_R, input.gravity_R, config.support);
  }
  result.ms.support = msSince(t0);
  if (result.support.planes.empty())
    return finish(CompletionStatus::kNoSupportPlane, result.support.message);

  // 2.-3. Symmetry candidates (§4.1.2), rated (§4.1.4) in parallel, one score per candidate.
  t0 = Clock::now();
  std::vector<Candidate> candidates;
  const Eigen::Vector3d camera_origin = prepared.X_RC0.translation();
  for (std::size_t s = 0; s < result.support.planes.size(); ++s)
    addCandidates(points, center, camera_origin, static_cast<int>(s),
                  result.support.planes[s].plane, config, &candidates);
  std::vector<double> ratings(candidates.size());
  const int threads = detail::resolveThreads(config.num_threads);
  detail::parallelChunks(static_cast<int>(candidates.size()), 4 * threads, threads,
                         [&](int begin, int end, int) {
                           for (int i = begin; i < end; ++i) {
                             const Candidate& k = candidates[static_cast<std::size_t>(i)];
                             ratings[static_cast<std::size_t>(i)] =
                                 rate(prepared, result.support.planes[k.support].plane,
                                      k.c.cast<float>(), k.n.cast<float>(), config);
                           }
                         });
  std::size_t best = 0;
  double best_score = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < candidates.size(); ++i) {
    const double score = ratings[i] - config.support_rating_weight *
                                          result.support.planes[candidates[i].support].rating;
    if (score > best_score) {
      best_score = score;
      best = i;
    }
  }
  const Candidate& chosen = candidates[best];
  result.num_candidates = static_cast<int>(candidates.size());
  result.symmetry = {chosen.c, chosen.n, chosen.support, chosen.offset_m, chosen.rotation_deg,
                     ratings[best]};
  const Plane& support = result.support.planes[chosen.support].plane;

  // Mirror every original point on the chosen plane (§4.1.3).
  const float tolerance = static_cast<float>(config.depth_tolerance_m);
  const Eigen::Vector3f c = chosen.c.cast<float>(), n = chosen.n.cast<float>();
  const Eigen::Vector3f support_n = support.normal.cast<float>();
  const float support_d = static_cast<float>(support.d);
  auto height = [&](const Eigen::Vector3f& p) { return support_n.dot(p) + support_d; };
  auto keep = [&](const Eigen::Vector3f& p) {
    if (height(p) < -tolerance) return false;
    return !config.drop_contradicted || contradiction(prepared.views, p, tolerance) <= 0.0f;
  };
  auto add = [&](const Eigen::Vector3f& p, PointCategory category, const Rgb8& color) {
    result.points_R.push_back(p);
    result.categories.push_back(category);
    result.colors.push_back(color);
  };
  for (std::size_t i = 0; i < points.size(); ++i)
    add(points[i], PointCategory::kOriginal, prepared.colors[i]);
  std::vector<Eigen::Vector3f> mirrored(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    mirrored[i] = points[i] - 2.0f * (points[i] - c).dot(n) * n;
    if (keep(mirrored[i])) add(mirrored[i], PointCategory::kMirrored, prepared.colors[i]);
  }
  result.ms.symmetry = msSince(t0);

  // 4. Sides (§4.2.1): slices along the image's vertical axis, their left- and rightmost points.
  t0 = Clock::now();
  const double spacing = meanSpacing(points);
  result.mean_spacing_m = spacing;
  const float d = static_cast<float>(std::max(spacing, 1e-4));
  if (config.add_sides) {
    const Eigen::Isometry3f X_CR = prepared.X_RC0.inverse().cast<float>();
    std::vector<Eigen::Vector2f> xy(points.size());
    float y_min = std::numeric_limits<float>::infinity(), y_max = -y_min;
    for (std::size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3f p_C = X_CR * points[i];
      xy[i] = p_C.head<2>();
      y_min = std::min(y_min, xy[i].y());
      y_max = std::max(y_max, xy[i].y());
    }
    const int slices = std::max(
        1, static_cast<int>(std::floor((y_max - y_min) / (config.side_slice_factor * d))));
    const float slice_h = std::max((y_max - y_min) / static_cast<float>(slices), 1e-6f);
    std::vector<float> x_min(slices, std::numeric_limits<float>::infinity());
    std::vector<float> x_max(slices, -std::numeric_limits<float>::infinity());
    std::vector<int> slice_of(points.size());
    for (std::size_t i = 0; i < points.size(); ++i) {
      const int s = std::min(slices - 1, static_cast<int>((xy[i].y() - y_min) / slice_h));
      slice_of[i] = s;
      x_min[s] = std::min(x_min[s], xy[i].x());
      x_max[s] = std::max(x_max[s], xy[i].x());
    }
    const float edge = static_cast<float>(config.side_edge_factor) * d;
    for (std::size_t i = 0; i < points.size(); ++i) {
      const int s = slice_of[i];
      if (xy[i].x() > x_min[s] + edge && xy[i].x() < x_max[s] - edge) continue;
      // An edge point: points every d on the line to its mirror image.
      const Eigen::Vector3f delta = mirrored[i] - points[i];
      const float length = delta.norm();
      for (float t = d; t < length - 0.5f * d; t += d) {
        const Eigen::Vector3f p = points[i] + (t / length) * delta;
        if (keep(p)) add(p, PointCategory::kSide, prepared.colors[i]);
      }
    }
  }

  // 4b. (Ours) The object stands on the support, so the unseen gap between its lowest points and
  // the support is closed by vertical lines every d below them, where no view saw free space.
  if (config.add_sides && config.max_support_gap_m > 0.0 && !result.points_R.empty()) {
    const float band = static_cast<float>(config.bottom_band_factor) * d;
    std::vector<float> heights;
    heights.reserve(result.points_R.size());
    for (const auto& p : result.points_R) heights.push_back(height(p));
    std::vector<float> sorted = heights;
    const auto q = sorted.begin() + static_cast<std::ptrdiff_t>(0.01 * (sorted.size() - 1));
    std::nth_element(sorted.begin(), q, sorted.end());
    const float lowest = std::max(0.0f, *q);
    if (lowest > band && lowest <= static_cast<float>(config.max_support_gap_m)) {
      const Eigen::Vector3f down = -support_n;
      const std::size_t n_before = result.points_R.size();
      for (std::size_t i = 0; i < n_before; ++i) {
        if (heights[i] > lowest + band || heights[i] < 0.0f) continue;
        const Eigen::Vector3f top = result.points_R[i];
        const Rgb8 color = result.colors[i];
        for (float t = d; t < heights[i] - 0.5f * d; t += d) {
          const Eigen::Vector3f p = top + t * down;
          if (keep(p)) add(p, PointCategory::kSide, color);
        }
      }
    }
  }

  // 5. Bottom (§4.2.2): the hull of the low points on the support plane, filled on a d grid.
  if (config.add_bottom) {
    const Eigen::Vector3d up = support.normal;
    const Eigen::Vector3d b1 = orthogonal(up), b2 = up.cross(b1);
    const Eigen::Vector3d origin = -support.d * up;
    const float band = static_cast<float>(config.bottom_band_factor) * d;
    std::vector<cv::Point2f> low;
    for (const auto& p : result.points_R) {
      const float h = height(p);
      if (std::abs(h) > band) continue;
      const Eigen::Vector3d q = p.cast<double>() - origin;
      low.emplace_back(static_cast<float>(q.dot(b1)), static_cast<float>(q.dot(b2)));
    }
    if (low.size() >= 3) {
      std::vector<cv::Point2f> hull;
      cv::convexHull(low, hull);
      if (hull.size() >= 3 && std::abs(cv::contourArea(hull)) > d * d) {
        const cv::Rect2f box = cv::boundingRect(hull);
        for (float y = box.y + 0.5f * d; y < box.y + box.height; y += d)
          for (float x = box.x + 0.5f * d; x < box.x + box.width; x += d) {
            if (cv::pointPolygonTest(hull, {x, y}, false) < 0) continue;
            const Eigen::Vector3f p = (origin + x * b1 + y * b2).cast<float>();
            if (config.remove_visible_bottom &&
                contradiction(prepared.views, p, tolerance) > 0.0f)
              continue;
            add(p, PointCategory::kBottom, {150, 150, 150});
          }
      }
    }
  }
  result.ms.sides_bottom = msSince(t0);
  for (PointCategory category : result.categories) switch (category) {
      case PointCategory::kOriginal: ++result.num_original; break;
      case PointCategory::kMirrored: ++result.num_mirrored; break;
      case PointCategory::kSide: ++result.num_side; break;
      case PointCategory::kBottom: ++result.num_bottom; break;
    }
  return finish(CompletionStatus::kCompleted, "");
}

}  // namespace nudge
