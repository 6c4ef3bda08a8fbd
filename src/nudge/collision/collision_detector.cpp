#include "nudge/collision/collision_detector.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "nudge/core/check.hpp"

namespace nudge::collision {
namespace {

/// Median of |r| / sigma for a 2-D isotropic Gaussian r (Rayleigh): sqrt(2 ln 2). Divides the
/// median residual length to estimate sigma robustly.
constexpr double kRayleighMedian = 1.1774100225154747;
/// Tukey biweight constant in units of sigma: 95 % efficiency at the Gaussian (the usual choice).
constexpr double kTukeyC = 4.685;

/// Flow vectors sampled on the grid, structure of arrays.
struct Samples {
  std::vector<double> u, v, fx, fy;  ///< position [px] and flow [px]
  std::vector<double> ex, ey;        ///< kinematic ego-motion prediction [px] (0 otherwise)
  std::vector<char> in_window;
  int size() const { return static_cast<int>(u.size()); }
};

/// Grey version of a CV_8UC1 or CV_8UC3 (BGR) image, sharing the data when already grey.
cv::Mat toGrey(const cv::Mat& image) {
  if (image.type() == CV_8UC1) return image;
  cv::Mat grey;
  cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  return grey;
}

/// Bilinear grey level of `grey` (CV_8UC1) at (x, y); the border pixels extend outwards.
double bilinear(const cv::Mat& grey, double x, double y) {
  x = std::clamp(x, 0.0, grey.cols - 1.0);
  y = std::clamp(y, 0.0, grey.rows - 1.0);
  const int x0 = std::min(static_cast<int>(x), std::max(0, grey.cols - 2));
  const int y0 = std::min(static_cast<int>(y), std::max(0, grey.rows - 2));
  const int x1 = std::min(x0 + 1, grey.cols - 1), y1 = std::min(y0 + 1, grey.rows - 1);
  const double ax = x - x0, ay = y - y0;
  const unsigned char* r0 = grey.ptr<unsigned char>(y0);
  const unsigned char* r1 = grey.ptr<unsigned char>(y1);
  return (1 - ay) * ((1 - ax) * r0[x0] + ax * r0[x1]) + ay * ((1 - ax) * r1[x0] + ax * r1[x1]);
}

/// Median of `values` (reordered in place); 0 for an empty vector.
double median(std::vector<double>& values) {
  if (values.empty()) return 0.0;
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

/// Median of the valid (finite, > 0) depths on the grid of `stride` px starting at stride / 2;
/// NaN when none is valid. The stand-in depth of pixels without one.
double medianValidDepth(const cv::Mat& depth_m, int stride) {
  std::vector<double> depths;
  for (int v = stride / 2; v < depth_m.rows; v += stride) {
    const float* d = depth_m.ptr<float>(v);
    for (int u = stride / 2; u < depth_m.cols; u += stride)
      if (std::isfinite(d[u]) && d[u] > 0.0f) depths.push_back(d[u]);
  }
  return depths.empty() ? std::numeric_limits<double>::quiet_NaN() : median(depths);
}

/// Which of the 8 quadratic-field parameters a fit estimates (the others stay 0).
std::vector<int> modelColumns(int num_params) {
  switch (num_params) {
    case 0: return {};
    case 2: return {0, 3};              // translation
    case 6: return {0, 1, 2, 3, 4, 5};  // affine
    default: return {0, 1, 2, 3, 4, 5, 6, 7};
  }
}

/// Robust fit of a flow field of the quadratic family (all 8 parameters, or the affine or
/// translation subset, or none) to the flow minus the kinematic prediction (s.ex, s.ey; zero
/// for the pure image model), using the vectors with fit[i] != 0: least squares (or, with
/// `start_at_zero`, the zero field: the prediction is the prior), then Tukey-biweight IRLS with
/// the scale re-estimated from the median residual of the fitted vectors each round. Returns
/// the parameters; `rx`, `ry` receive the residual flow of every vector and `sigma` the robust
/// spread of the fitted ones (floored).
std::array<double, 8> fitEgoMotion(const Samples& s, const std::vector<char>& fit, cv::Size size,
                                   int num_params, bool start_at_zero, int iterations,
                                   double sigma_floor, std::vector<double>& rx,
                                   std::vector<double>& ry, double& sigma) {
  const int n = s.size();
  const double cx = 0.5 * size.width, cy = 0.5 * size.height;
  const double scale = 0.5 * std::max(size.width, size.height);
  const std::vector<int> cols = modelColumns(num_params);
  const int p = static_cast<int>(cols.size());
  // Design matrix of the 2n equations: rows J1 = (1, x, y, 0, 0, 0, x^2, xy) for the x flow of
  // each vector (first n rows), J2 = (0, 0, 0, 1, x, y, xy, y^2) for its y flow (last n rows),
  // restricted to the model's columns.
  Eigen::MatrixXd full = Eigen::MatrixXd::Zero(2 * n, 8);
  Eigen::VectorXd b(2 * n);
  for (int i = 0; i < n; ++i) {
    const double x = (s.u[i] - cx) / scale, y = (s.v[i] - cy) / scale;
    full.row(i) << 1.0, x, y, 0.0, 0.0, 0.0, x * x, x * y;
    full.row(n + i) << 0.0, 0.0, 0.0, 1.0, x, y, x * y, y * y;
    b(i) = s.fx[i] - s.ex[i];
    b(n + i) = s.fy[i] - s.ey[i];
  }
  Eigen::MatrixXd a(2 * n, p);
  for (int k = 0; k < p; ++k) a.col(k) = full.col(cols[static_cast<size_t>(k)]);
  // Per equation, both rows of a vector; vectors outside the fit set never weigh.
  Eigen::VectorXd sqrt_w(2 * n);
  for (int i = 0; i < n; ++i) sqrt_w(i) = sqrt_w(n + i) = fit[static_cast<size_t>(i)] ? 1.0 : 0.0;
  Eigen::VectorXd params = Eigen::VectorXd::Zero(p);
  Eigen::VectorXd residual(2 * n);
  std::vector<double> e(n), scratch;
  scratch.reserve(static_cast<size_t>(n));
  Eigen::MatrixXd weighted(2 * n, p);
  for (int it = 0; it <= iterations; ++it) {
    if (p > 0 && !(it == 0 && start_at_zero)) {
      // Weighted normal equations (A^T W A) p = A^T W b, with a tiny ridge that keeps them
      // solvable when the vectors cover a thin strip only.
      weighted = sqrt_w.asDiagonal() * a;
      Eigen::MatrixXd h = weighted.transpose() * weighted;
      const Eigen::VectorXd g = weighted.transpose() * sqrt_w.cwiseProduct(b);
      h.diagonal().array() += 1e-9 * (h.trace() + 1.0);
      const Eigen::LDLT<Eigen::MatrixXd> ldlt(h);
      const Eigen::VectorXd sol = ldlt.solve(g);
      if (ldlt.info() == Eigen::Success && sol.allFinite()) {
        params = sol;
      } else {
        // Degenerate: the weighted mean translation.
        const double wx = sqrt_w.head(n).squaredNorm(), wy = sqrt_w.tail(n).squaredNorm();
        params.setZero();
        for (int k = 0; k < p; ++k) {
          if (cols[static_cast<size_t>(k)] == 0 && wx > 0.0)
            params(k) = sqrt_w.head(n).cwiseAbs2().dot(b.head(n)) / wx;
          if (cols[static_cast<size_t>(k)] == 3 && wy > 0.0)
            params(k) = sqrt_w.tail(n).cwiseAbs2().dot(b.tail(n)) / wy;
        }
      }
    }
    residual.noalias() = b - a * params;
    scratch.clear();
    for (int i = 0; i < n; ++i) {
      e[i] = std::sqrt(residual(i) * residual(i) + residual(n + i) * residual(n + i));
      if (fit[static_cast<size_t>(i)]) scratch.push_back(e[i]);
    }
    sigma = std::max(sigma_floor, median(scratch) / kRayleighMedian);
    if (it == iterations || p == 0) break;
    const double c = kTukeyC * sigma;
    for (int i = 0; i < n; ++i) {
      if (!fit[static_cast<size_t>(i)]) continue;
      const double t = e[i] / c;
      const double w = t < 1.0 ? 1.0 - t * t : 0.0;  // sqrt of the biweight (1 - t^2)^2
      sqrt_w(i) = sqrt_w(n + i) = w;
    }
  }
  rx.assign(residual.data(), residual.data() + n);
  ry.assign(residual.data() + n, residual.data() + 2 * n);
  std::array<double, 8> out{};
  for (int k = 0; k < p; ++k) out[static_cast<size_t>(cols[static_cast<size_t>(k)])] = params(k);
  return out;
}

/// The quadratic ego-motion model's flow at pixel (u, v) of an image of `size` (header comment).
Eigen::Vector2d egoFlow(const std::array<double, 8>& a, double u, double v, cv::Size size) {
  const double scale = 0.5 * std::max(size.width, size.height);
  const double x = (u - 0.5 * size.width) / scale, y = (v - 0.5 * size.height) / scale;
  return {a[0] + a[1] * x + a[2] * y + a[6] * x * x + a[7] * x * y,
          a[3] + a[4] * x + a[5] * y + a[6] * x * y + a[7] * y * y};
}

CollisionResult finish(CollisionResult r, VisionStatus status, const std::string& why) {
  r.vision_status = status;
  r.vision_collision = false;
  r.collision = r.ft_collision;
  r.source = r.ft_collision ? CollisionSource::kForceTorque : CollisionSource::kNone;
  std::ostringstream os;
  os << "vision " << toString(status) << " (" << why << "); "
     << (r.collision ? "collision by F/T" : "no collision");
  r.message = os.str();
  return r;
}

bool isMask(const cv::Mat& m, cv::Size size) {
  return m.empty() || (m.type() == CV_8UC1 && m.size() == size);
}

}  // namespace

const char* toString(VisionStatus status) {
  switch (status) {
    case VisionStatus::kOk:
      return "ok";
    case VisionStatus::kNoMotion:
      return "no_motion";
    case VisionStatus::kTooFewVectors:
      return "too_few_vectors";
    case VisionStatus::kHandNotInView:
      return "hand_not_in_view";
    case VisionStatus::kInvalidInput:
      return "invalid_input";
  }
  return "unknown";
}

const char* toString(CollisionSource source) {
  switch (source) {
    case CollisionSource::kNone:
      return "none";
    case CollisionSource::kVision:
      return "vision";
    case CollisionSource::kForceTorque:
      return "ft";
    case CollisionSource::kBoth:
      return "both";
  }
  return "unknown";
}

std::string CollisionConfig::validate() const {
  std::ostringstream os;
  auto bad = [&](const char* field, double value, const char* constraint) {
    if (os.tellp() == 0)
      os << "CollisionConfig." << field << " = " << value << " must be " << constraint;
  };
  auto positive = [](double v) { return v > 0.0 && std::isfinite(v); };
  if (grid_stride_px < 1 || grid_stride_px > 64)
    bad("grid_stride_px", grid_stride_px, "in [1, 64]");
  if (!(aperture_min_ratio >= 0.0 && aperture_min_ratio <= 1.0))
    bad("aperture_min_ratio", aperture_min_ratio, "in [0, 1]");
  if (aperture_window_radius_px < 1 || aperture_window_radius_px > 16)
    bad("aperture_window_radius_px", aperture_window_radius_px, "in [1, 16]");
  if (border_margin_px < 0 || border_margin_px > 64)
    bad("border_margin_px", border_margin_px, "in [0, 64]");
  if (mask_dilation_px < 0 || mask_dilation_px > 100)
    bad("mask_dilation_px", mask_dilation_px, "in [0, 100]");
  if (min_vectors < 16)
    bad("min_vectors", min_vectors, ">= 16 (twice the ego-model's 8 parameters)");
  if (!(static_flow_px >= 0.0 && std::isfinite(static_flow_px)))
    bad("static_flow_px", static_flow_px, "finite and >= 0");
  if (ego_motion != EgoMotionModel::kQuadratic && ego_motion != EgoMotionModel::kDominantCluster &&
      ego_motion != EgoMotionModel::kKinematic)
    bad("ego_motion", static_cast<int>(ego_motion), "kQuadratic, kDominantCluster or kKinematic");
  if (kinematic_correction != EgoCorrection::kNone &&
      kinematic_correction != EgoCorrection::kTranslation &&
      kinematic_correction != EgoCorrection::kAffine)
    bad("kinematic_correction", static_cast<int>(kinematic_correction),
        "kNone, kTranslation or kAffine");
  if (ego_fit_region != EgoFitRegion::kAll && ego_fit_region != EgoFitRegion::kOutsideWindow)
    bad("ego_fit_region", static_cast<int>(ego_fit_region), "kAll or kOutsideWindow");
  if (ego_irls_iterations < 0 || ego_irls_iterations > 100)
    bad("ego_irls_iterations", ego_irls_iterations, "in [0, 100]");
  if (!positive(flow_noise_floor_px))
    bad("flow_noise_floor_px", flow_noise_floor_px, "finite and > 0");
  if (!positive(position_unit_px)) bad("position_unit_px", position_unit_px, "finite and > 0");
  if (!(window_ahead_fraction >= 0.0 && window_ahead_fraction <= 2.0))
    bad("window_ahead_fraction", window_ahead_fraction, "in [0, 2]");
  if (!(min_direction_px >= 0.0 && std::isfinite(min_direction_px)))
    bad("min_direction_px", min_direction_px, "finite and >= 0");
  if (!(min_window_fraction >= 0.0 && min_window_fraction < 1.0))
    bad("min_window_fraction", min_window_fraction, "in [0, 1)");
  if (min_cluster_vectors < 1) bad("min_cluster_vectors", min_cluster_vectors, ">= 1");
  if (!(fraction_region_factor == 0.0 ||
        (fraction_region_factor >= 1.0 && std::isfinite(fraction_region_factor))))
    bad("fraction_region_factor", fraction_region_factor, "0 (whole image) or finite and >= 1");
  if (!(min_relative_motion_px >= 0.0 && std::isfinite(min_relative_motion_px)))
    bad("min_relative_motion_px", min_relative_motion_px, "finite and >= 0");
  if (!(min_relative_motion_ego_fraction >= 0.0 && min_relative_motion_ego_fraction < 1.0))
    bad("min_relative_motion_ego_fraction", min_relative_motion_ego_fraction, "in [0, 1)");
  if (!(min_relative_motion_sigma >= 0.0 && std::isfinite(min_relative_motion_sigma)))
    bad("min_relative_motion_sigma", min_relative_motion_sigma, "finite and >= 0");
  if (!(min_photometric_support >= 0.0 && min_photometric_support < 1.0))
    bad("min_photometric_support", min_photometric_support, "in [0, 1)");
  if (!(depth_veto_margin_m > 0.0 && depth_veto_margin_m < 0.02))
    bad("depth_veto_margin_m", depth_veto_margin_m, "in (0, 0.02)");
  if (depth_veto_min_pixels < 1) bad("depth_veto_min_pixels", depth_veto_min_pixels, ">= 1");
  if (!(depth_veto_ratio >= 1.0 && std::isfinite(depth_veto_ratio)))
    bad("depth_veto_ratio", depth_veto_ratio, ">= 1 and finite");
  if (depth_confirm_min_pixels < 0)
    bad("depth_confirm_min_pixels", depth_confirm_min_pixels, ">= 0");
  if (depth_confirm_min_checked < 1)
    bad("depth_confirm_min_checked", depth_confirm_min_checked, ">= 1");
  if (photometric_patch_radius_px < 0 || photometric_patch_radius_px > 16)
    bad("photometric_patch_radius_px", photometric_patch_radius_px, "in [0, 16]");
  if (min_hand_vectors < 1) bad("min_hand_vectors", min_hand_vectors, ">= 1");
  if (!(coupled_min_hand_motion_px >= 0.0 && std::isfinite(coupled_min_hand_motion_px)))
    bad("coupled_min_hand_motion_px", coupled_min_hand_motion_px, "finite and >= 0");
  if (!(coupled_mark_sigma >= 0.0 && std::isfinite(coupled_mark_sigma)))
    bad("coupled_mark_sigma", coupled_mark_sigma, "finite and >= 0");
  if (!(coupled_radius_px >= 0.0 && std::isfinite(coupled_radius_px)))
    bad("coupled_radius_px", coupled_radius_px, "finite and >= 0");
  if (!(coupled_min_hand_motion_sigma >= 0.0 && std::isfinite(coupled_min_hand_motion_sigma)))
    bad("coupled_min_hand_motion_sigma", coupled_min_hand_motion_sigma, "finite and >= 0");
  if (coupled_min_checks < 1) bad("coupled_min_checks", coupled_min_checks, ">= 1");
  if (coupled_warmup_checks < 0) bad("coupled_warmup_checks", coupled_warmup_checks, ">= 0");
  if (!(coupled_fraction > 0.0 && coupled_fraction <= 1.0))
    bad("coupled_fraction", coupled_fraction, "in (0, 1]");
  if (!(ft_threshold_n > 0.0)) bad("ft_threshold_n", ft_threshold_n, "> 0 (infinity disables)");
  if (os.tellp() == 0) {
    if (const std::string e = xmeans.validate(); !e.empty()) os << "CollisionConfig.xmeans: " << e;
  }
  if (os.tellp() == 0) {
    if (const std::string e = depth_motion.validate(); !e.empty())
      os << "CollisionConfig.depth_motion: " << e;
  }
  if (os.tellp() == 0 && min_vectors < xmeans.k_min)
    bad("min_vectors", min_vectors, ">= xmeans.k_min");
  return os.str();
}

XMeansConfig flowXMeansConfig() {
  XMeansConfig c;
  c.split_restarts = 0;
  c.lookahead_rounds = 0;
  return c;
}

std::optional<Eigen::Vector2d> predictedEgoFlow(const CameraModel& camera,
                                                const Eigen::Isometry3d& X_C1C0, double u,
                                                double v, double depth_m) {
  if (!(std::isfinite(depth_m) && depth_m > 0.0)) return std::nullopt;
  const std::optional<Eigen::Vector2d> q = camera.project(X_C1C0 * camera.backProject(u, v, depth_m));
  if (!q) return std::nullopt;
  return *q - Eigen::Vector2d(u, v);
}

cv::Mat predictedEgoFlowField(const CameraModel& camera, const Eigen::Isometry3d& X_C1C0,
                              const cv::Mat& depth_m, double fallback_depth_m) {
  NUDGE_CHECK(depth_m.type() == CV_32FC1 && depth_m.cols == camera.width &&
                  depth_m.rows == camera.height,
              "ego-motion flow field: depth ", depth_m.cols, "x", depth_m.rows,
              " must be CV_32FC1 of the camera's ", camera.width, "x", camera.height);
  double fallback = fallback_depth_m;
  if (!(std::isfinite(fallback) && fallback > 0.0)) {
    fallback = medianValidDepth(depth_m, 8);
    if (!std::isfinite(fallback)) fallback = 1.0;
  }
  // p1 = z R K^-1 (u, v, 1) + t: along a row the ray is a + u b, so a pixel costs a few
  // multiply-adds and one division.
  const Eigen::Matrix3d R = X_C1C0.linear();
  const Eigen::Vector3d t = X_C1C0.translation();
  const Eigen::Vector3d b = R * Eigen::Vector3d(1.0 / camera.fx, 0.0, 0.0);
  cv::Mat field(depth_m.size(), CV_32FC2);
  for (int v = 0; v < depth_m.rows; ++v) {
    const float* d = depth_m.ptr<float>(v);
    cv::Vec2f* out = field.ptr<cv::Vec2f>(v);
    const Eigen::Vector3d a =
        R * Eigen::Vector3d(-camera.cx / camera.fx, (v - camera.cy) / camera.fy, 1.0);
    for (int u = 0; u < depth_m.cols; ++u) {
      const double z = std::isfinite(d[u]) && d[u] > 0.0f ? d[u] : fallback;
      const Eigen::Vector3d p = z * (a + u * b) + t;
      if (p.z() <= 0.0) {
        out[u] = cv::Vec2f(0.0f, 0.0f);
        continue;
      }
      out[u] = cv::Vec2f(static_cast<float>(camera.fx * p.x() / p.z() + camera.cx - u),
                         static_cast<float>(camera.fy * p.y() / p.z() + camera.cy - v));
    }
  }
  return field;
}

Eigen::Vector2d egoFlowAt(const CollisionInput& in, const CollisionResult& r, int u, int v) {
  const cv::Size size = in.flow.size();
  Eigen::Vector2d e = egoFlow(r.ego_params, u, v, size);
  if (r.ego_motion_used != EgoMotionModel::kKinematic) return e;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (!in.X_C1C0 || in.depth_m.empty() || u < 0 || v < 0 || u >= in.depth_m.cols ||
      v >= in.depth_m.rows)
    return {nan, nan};
  const double d = in.depth_m.at<float>(v, u);
  const std::optional<Eigen::Vector2d> p = predictedEgoFlow(
      in.camera, *in.X_C1C0, u, v, std::isfinite(d) && d > 0.0 ? d : r.ego_fallback_depth_m);
  if (!p) return {nan, nan};
  return e + *p;
}

double collisionWindowSidePx(double object_extent_m, double depth_m, double fx_px) {
  auto positive = [](double v) { return v > 0.0 && std::isfinite(v); };
  NUDGE_CHECK(positive(object_extent_m), "collision window: object extent ", object_extent_m,
              " m must be finite and > 0");
  NUDGE_CHECK(positive(depth_m), "collision window: depth ", depth_m, " m must be finite and > 0");
  NUDGE_CHECK(positive(fx_px), "collision window: focal length ", fx_px,
              " px must be finite and > 0");
  return fx_px * object_extent_m / depth_m;
}

CollisionResult detectCollision(const CollisionInput& in, const CollisionConfig& config) {
  if (const std::string error = config.validate(); !error.empty()) throw Error(error);
  CollisionResult r;

  // Wrist force first: it decides even when the image cannot.
  std::string ft_note;
  if (in.wrist_force_n.has_value()) {
    const double f = *in.wrist_force_n;
    if (std::isfinite(f)) {
      r.ft_collision = std::abs(f) > config.ft_threshold_n;
    } else {
      ft_note = ", wrist force not finite (ignored)";
    }
  }

  // Input checks: a reported state, never a throw (the monitor runs on every frame).
  if (in.flow.empty()) return finish(r, VisionStatus::kInvalidInput, "empty flow" + ft_note);
  if (in.flow.type() != CV_32FC2)
    return finish(r, VisionStatus::kInvalidInput, "flow is not CV_32FC2" + ft_note);
  const cv::Size size = in.flow.size();
  if (!isMask(in.ignore_mask, size))
    return finish(r, VisionStatus::kInvalidInput,
                  "ignore mask is not CV_8UC1 of the flow's size " + std::to_string(size.width) +
                      "x" + std::to_string(size.height) + ft_note);
  if (!isMask(in.valid_mask, size))
    return finish(r, VisionStatus::kInvalidInput,
                  "valid mask is not CV_8UC1 of the flow's size " + std::to_string(size.width) +
                      "x" + std::to_string(size.height) + ft_note);
  const bool have_images = !in.image0.empty() || !in.image1.empty();
  auto isImage = [&](const cv::Mat& m) {
    return m.size() == size && (m.type() == CV_8UC1 || m.type() == CV_8UC3);
  };
  if (have_images && !(isImage(in.image0) && isImage(in.image1)))
    return finish(r, VisionStatus::kInvalidInput,
                  "images are not both CV_8UC1 or CV_8UC3 of the flow's size " +
                      std::to_string(size.width) + "x" + std::to_string(size.height) + ft_note);
  // The kinematic prediction's inputs: missing ones fall back to the image model, wrong ones
  // are reported like the masks.
  const bool want_kinematic = config.ego_motion == EgoMotionModel::kKinematic;
  if (want_kinematic && !in.depth_m.empty() &&
      (in.depth_m.type() != CV_32FC1 || in.depth_m.size() != size))
    return finish(r, VisionStatus::kInvalidInput,
                  "depth is not CV_32FC1 of the flow's size " + std::to_string(size.width) + "x" +
                      std::to_string(size.height) + ft_note);
  if (want_kinematic && in.X_C1C0.has_value() &&
      (in.camera.width != size.width || in.camera.height != size.height ||
       !in.camera.validate().empty() || !in.X_C1C0->matrix().allFinite()))
    return finish(r, VisionStatus::kInvalidInput,
                  "camera model or pose X_C1C0 invalid or not of the flow's size" + ft_note);
  bool kinematic = want_kinematic && !in.depth_m.empty() && in.X_C1C0.has_value();
  std::string ego_note;
  if (want_kinematic && !kinematic)
    ego_note = in.X_C1C0.has_value() ? ", no depth: quadratic ego-motion"
                                     : ", no camera poses: quadratic ego-motion";
  // A vector without a valid depth (depth edges, shadows of the projector) takes the median
  // depth of the grid: at 60 cm and a head translation of a few mm per frame a depth error of
  // 10 cm moves the prediction by well under a pixel, and the rotation part, most of a pan or
  // tilt, does not depend on depth at all.
  const int stride = config.grid_stride_px;
  double fallback_depth = std::numeric_limits<double>::quiet_NaN();
  if (kinematic) {
    fallback_depth = medianValidDepth(in.depth_m, stride);
    if (!std::isfinite(fallback_depth)) {
      kinematic = false;
      ego_note = ", no valid depth: quadratic ego-motion";
    } else {
      r.ego_fallback_depth_m = fallback_depth;
    }
  }
  r.ego_motion_used = kinematic ? EgoMotionModel::kKinematic
                                : (config.ego_motion == EgoMotionModel::kDominantCluster
                                       ? EgoMotionModel::kDominantCluster
                                       : EgoMotionModel::kQuadratic);

  if (!(in.window_side_px > 0.0 && std::isfinite(in.window_side_px)))
    return finish(r, VisionStatus::kInvalidInput,
                  "window side " + std::to_string(in.window_side_px) + " px" + ft_note);

  // The window in front of the hand (§5.1.3).
  const Eigen::Vector2d hand = in.hand_px;
  if (!hand.allFinite() || hand.x() < 0.0 || hand.y() < 0.0 || hand.x() >= size.width ||
      hand.y() >= size.height) {
    std::ostringstream os;
    os << "hand point (" << hand.x() << ", " << hand.y() << ") outside the " << size.width << "x"
       << size.height << " image" << ft_note;
    return finish(r, VisionStatus::kHandNotInView, os.str());
  }
  Eigen::Vector2d centre = hand;
  const double motion_len = in.hand_motion_px.allFinite() ? in.hand_motion_px.norm() : 0.0;
  if (motion_len >= config.min_direction_px && motion_len > 0.0)
    centre += in.hand_motion_px / motion_len * config.window_ahead_fraction * in.window_side_px;
  const double half = 0.5 * in.window_side_px;
  const int x0 = static_cast<int>(std::ceil(centre.x() - half));
  const int y0 = static_cast<int>(std::ceil(centre.y() - half));
  const int x1 = static_cast<int>(std::floor(centre.x() + half));
  const int y1 = static_cast<int>(std::floor(centre.y() + half));
  r.window = cv::Rect(x0, y0, std::max(0, x1 - x0 + 1), std::max(0, y1 - y0 + 1)) &
             cv::Rect(0, 0, size.width, size.height);
  if (r.window.area() == 0)
    return finish(r, VisionStatus::kHandNotInView, "window outside the image" + ft_note);

  // Hand and arm pixels, dilated: their flow and the flow bleeding over their outline.
  cv::Mat ignore;
  if (!in.ignore_mask.empty()) {
    if (config.mask_dilation_px > 0) {
      const int side = 2 * config.mask_dilation_px + 1;
      cv::dilate(in.ignore_mask, ignore,
                 cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(side, side)));
    } else {
      ignore = in.ignore_mask;
    }
  }

  // Sample the flow on the grid over the whole image (n_i counts the whole image, §5.1.3).
  // The hand's own vectors (inside the undilated mask) are kept aside for its relative flow.
  Samples s, hand_s;
  double max_flow = 0.0;
  auto predict = [&](int u, int v, Eigen::Vector2d& e) {
    if (!kinematic) {
      e.setZero();
      return true;
    }
    const double d = in.depth_m.at<float>(v, u);
    const double depth = std::isfinite(d) && d > 0.0 ? d : fallback_depth;
    const std::optional<Eigen::Vector2d> f = predictedEgoFlow(in.camera, *in.X_C1C0, u, v, depth);
    if (!f) return false;
    e = *f;
    return true;
  };
  const double border = config.border_margin_px;
  auto insideView = [&](double x, double y) {
    return x >= border && y >= border && x <= size.width - border && y <= size.height - border;
  };
  Eigen::Vector2d ego_e;
  for (int v = stride / 2; v < size.height; v += stride) {
    const cv::Vec2f* f = in.flow.ptr<cv::Vec2f>(v);
    const unsigned char* ig = ignore.empty() ? nullptr : ignore.ptr<unsigned char>(v);
    const unsigned char* hm = in.ignore_mask.empty() ? nullptr : in.ignore_mask.ptr<unsigned char>(v);
    const unsigned char* va = in.valid_mask.empty() ? nullptr : in.valid_mask.ptr<unsigned char>(v);
    for (int u = stride / 2; u < size.width; u += stride) {
      if (va != nullptr && va[u] == 0) continue;
      const double fx = f[u][0], fy = f[u][1];
      if (!std::isfinite(fx) || !std::isfinite(fy)) continue;
      if (!predict(u, v, ego_e)) continue;  // a point that ends up behind the camera
      if (!insideView(u + fx, v + fy) || !insideView(u + ego_e.x(), v + ego_e.y())) continue;
      if (hm != nullptr && hm[u] != 0) {
        hand_s.u.push_back(u);
        hand_s.v.push_back(v);
        hand_s.fx.push_back(fx);
        hand_s.fy.push_back(fy);
        hand_s.ex.push_back(ego_e.x());
        hand_s.ey.push_back(ego_e.y());
      }
      if (ig != nullptr && ig[u] != 0) continue;
      s.u.push_back(u);
      s.v.push_back(v);
      s.fx.push_back(fx);
      s.fy.push_back(fy);
      s.ex.push_back(ego_e.x());
      s.ey.push_back(ego_e.y());
      const bool inside = r.window.contains(cv::Point(u, v));
      s.in_window.push_back(inside ? 1 : 0);
      r.num_window_vectors += inside ? 1 : 0;
      max_flow = std::max(max_flow, std::sqrt(fx * fx + fy * fy));
    }
  }
  r.num_vectors = s.size();
  if (r.num_vectors < config.min_vectors) {
    return finish(r, VisionStatus::kTooFewVectors,
                  std::to_string(r.num_vectors) + " usable flow vectors, fewer than " +
                      std::to_string(config.min_vectors) + ft_note);
  }
  if (max_flow <= config.static_flow_px) {
    return finish(
        r, VisionStatus::kNoMotion,
        "no flow vector longer than " + std::to_string(config.static_flow_px) + " px" + ft_note);
  }
  if (r.num_window_vectors < config.min_cluster_vectors) {
    return finish(r, VisionStatus::kTooFewVectors,
                  std::to_string(r.num_window_vectors) +
                      " usable flow vectors in the window, fewer than min_cluster_vectors " +
                      std::to_string(config.min_cluster_vectors) + ft_note);
  }

  // Ego-motion and the flow relative to it.
  const int n = s.size();
  std::vector<double> rx, ry;
  double sigma = config.flow_noise_floor_px;
  if (config.ego_motion != EgoMotionModel::kDominantCluster) {
    // The fit set (EgoFitRegion): outside the window, where the hand pushes nothing, if enough.
    std::vector<char> fit(static_cast<size_t>(n), 1);
    if (config.ego_fit_region == EgoFitRegion::kOutsideWindow &&
        r.num_vectors - r.num_window_vectors >= config.min_vectors) {
      for (int i = 0; i < n; ++i) fit[static_cast<size_t>(i)] = s.in_window[i] ? 0 : 1;
    }
    r.num_fit_vectors = static_cast<int>(std::count(fit.begin(), fit.end(), 1));
    // The kinematic prediction is the prior: its correction starts at zero, so that a moved
    // object that holds most of the vectors does not pull the first least-squares fit.
    const int num_params = !kinematic ? 8
                           : config.kinematic_correction == EgoCorrection::kNone        ? 0
                           : config.kinematic_correction == EgoCorrection::kTranslation ? 2
                                                                                        : 6;
    r.ego_params = fitEgoMotion(s, fit, size, num_params, kinematic, config.ego_irls_iterations,
                                config.flow_noise_floor_px, rx, ry, sigma);
  } else {
    rx = s.fx;
    ry = s.fy;
    std::vector<double> t = s.fx;
    const double mx = median(t);
    t = s.fy;
    const double my = median(t);
    std::vector<double> e(n);
    for (int i = 0; i < n; ++i) e[i] = std::hypot(s.fx[i] - mx, s.fy[i] - my);
    sigma = std::max(config.flow_noise_floor_px, median(e) / kRayleighMedian);
  }
  r.residual_sigma_px = sigma;

  // The hand's own relative flow (for the hand-coupled test of this and the next check).
  r.num_hand_vectors = hand_s.size();
  if (config.ego_motion != EgoMotionModel::kDominantCluster &&
      hand_s.size() >= config.min_hand_vectors) {
    std::vector<double> hx(hand_s.u.size()), hy(hand_s.u.size());
    for (int i = 0; i < hand_s.size(); ++i) {
      const Eigen::Vector2d e = egoFlow(r.ego_params, hand_s.u[i], hand_s.v[i], size);
      hx[static_cast<size_t>(i)] = hand_s.fx[i] - hand_s.ex[i] - e.x();
      hy[static_cast<size_t>(i)] = hand_s.fy[i] - hand_s.ey[i] - e.y();
    }
    r.hand_relative_flow_px = Eigen::Vector2d(median(hx), median(hy));
  }
  r.motion_threshold_px =
      std::max(config.min_relative_motion_px, config.min_relative_motion_sigma * sigma);

  // The aperture problem (CollisionConfig::aperture_min_ratio): each vector's structure
  // tensor over its patch of the previous image, scaled so that its strong direction weighs 1
  // (wxx, wxy, wyy), for the motions' aperture test; clusters and the other tests use rx, ry.
  // The previous image in grey, for this and the photometric test (checked above).
  const cv::Mat grey0 = have_images ? toGrey(in.image0) : cv::Mat();
  const bool aperture = config.aperture_min_ratio > 0.0 && have_images;
  std::vector<double> wxx(static_cast<size_t>(n), 1.0), wxy(static_cast<size_t>(n), 0.0),
      wyy(static_cast<size_t>(n), 1.0);
  if (aperture) {
    const cv::Mat& g0 = grey0;
    const int w = config.aperture_window_radius_px;
    for (int i = 0; i < n; ++i) {
      const int u = static_cast<int>(s.u[i]), v = static_cast<int>(s.v[i]);
      double sxx = 0, sxy = 0, syy = 0;
      for (int y = std::max(1, v - w); y <= std::min(size.height - 2, v + w); ++y) {
        const unsigned char* up = g0.ptr<unsigned char>(y - 1);
        const unsigned char* row = g0.ptr<unsigned char>(y);
        const unsigned char* down = g0.ptr<unsigned char>(y + 1);
        for (int x = std::max(1, u - w); x <= std::min(size.width - 2, u + w); ++x) {
          const double gx = 0.5 * (row[x + 1] - row[x - 1]), gy = 0.5 * (down[x] - up[x]);
          sxx += gx * gx;
          sxy += gx * gy;
          syy += gy * gy;
        }
      }
      // Largest eigenvalue of [[sxx, sxy], [sxy, syy]] in closed form.
      const double strong =
          0.5 * (sxx + syy) + std::sqrt(0.25 * (sxx - syy) * (sxx - syy) + sxy * sxy);
      if (!(strong > 0.0)) continue;  // flat: counts as isotropic (the texture test drops most)
      wxx[static_cast<size_t>(i)] = sxx / strong;
      wxy[static_cast<size_t>(i)] = sxy / strong;
      wyy[static_cast<size_t>(i)] = syy / strong;
    }
  }

  // X-means on (position / position_unit, relative flow / sigma) (§5.1.3).
  Eigen::MatrixXd features(4, n);
  for (int i = 0; i < n; ++i) {
    features(0, i) = s.u[i] / config.position_unit_px;
    features(1, i) = s.v[i] / config.position_unit_px;
    features(2, i) = rx[i] / sigma;
    features(3, i) = ry[i] / sigma;
  }
  const XMeansResult xm = xmeans(features, config.xmeans);
  r.k = xm.k;

  // n_i, a_i and the mean motion of each cluster.
  r.clusters.assign(static_cast<size_t>(xm.k), FlowCluster{});
  for (int i = 0; i < n; ++i) {
    FlowCluster& c = r.clusters[static_cast<size_t>(xm.labels[i])];
    ++c.n;
    c.a += s.in_window[i];
    c.centroid_px += Eigen::Vector2d(s.u[i], s.v[i]);
    c.mean_flow_px += Eigen::Vector2d(s.fx[i], s.fy[i]);
    c.relative_flow_px += Eigen::Vector2d(rx[i], ry[i]);
    c.gradient_tensor += (Eigen::Matrix2d() << wxx[i], wxy[i], wxy[i], wyy[i]).finished();
    c.mean_ego_flow_px += std::hypot(s.ex[i], s.ey[i]);
  }
  for (FlowCluster& c : r.clusters) {
    if (c.n == 0) continue;
    c.window_fraction = static_cast<double>(c.a) / c.n;
    c.centroid_px /= c.n;
    c.mean_flow_px /= c.n;
    c.relative_flow_px /= c.n;
    c.gradient_tensor /= c.n;
    c.mean_ego_flow_px /= c.n;
  }
  r.dominant_cluster = static_cast<int>(
      std::max_element(r.clusters.begin(), r.clusters.end(),
                       [](const FlowCluster& a, const FlowCluster& b) { return a.n < b.n; }) -
      r.clusters.begin());
  const Eigen::Vector2d ego_reference =
      config.ego_motion == EgoMotionModel::kDominantCluster
          ? r.clusters[static_cast<size_t>(r.dominant_cluster)].relative_flow_px
          : Eigen::Vector2d::Zero();

  // Distinct clusters, grouped into motions by single linkage of their relative flows.
  for (FlowCluster& c : r.clusters) {
    c.relative_flow_px -= ego_reference;
    // With the kinematic prediction the threshold also grows with the predicted flow
    // (CollisionConfig::min_relative_motion_ego_fraction).
    const double threshold =
        std::max(r.motion_threshold_px, config.min_relative_motion_ego_fraction * c.mean_ego_flow_px);
    c.distinct = c.n > 0 && c.relative_flow_px.norm() >= threshold;
  }
  std::vector<int> group(static_cast<size_t>(xm.k), -1);
  int num_groups = 0;
  for (int j = 0; j < xm.k; ++j) {
    if (!r.clusters[static_cast<size_t>(j)].distinct || group[static_cast<size_t>(j)] >= 0)
      continue;
    group[static_cast<size_t>(j)] = num_groups;
    std::vector<int> stack{j};
    while (!stack.empty()) {
      const int cur = stack.back();
      stack.pop_back();
      for (int o = 0; o < xm.k; ++o) {
        const FlowCluster& other = r.clusters[static_cast<size_t>(o)];
        if (!other.distinct || group[static_cast<size_t>(o)] >= 0) continue;
        if ((other.relative_flow_px - r.clusters[static_cast<size_t>(cur)].relative_flow_px)
                .norm() < r.motion_threshold_px) {
          group[static_cast<size_t>(o)] = num_groups;
          stack.push_back(o);
        }
      }
    }
    ++num_groups;
  }
  r.motions.assign(static_cast<size_t>(num_groups), FlowMotion{});
  for (int j = 0; j < xm.k; ++j) {
    if (group[static_cast<size_t>(j)] < 0) continue;
    const FlowCluster& c = r.clusters[static_cast<size_t>(j)];
    FlowMotion& m = r.motions[static_cast<size_t>(group[static_cast<size_t>(j)])];
    m.clusters.push_back(j);
    m.n += c.n;
    m.a += c.a;
    m.centroid_px += c.n * c.centroid_px;
    m.relative_flow_px += c.n * c.relative_flow_px;
    m.gradient_tensor += c.n * c.gradient_tensor;
    m.mean_ego_flow_px += c.n * c.mean_ego_flow_px;
  }
  // n_i of the a_i / n_i test: the whole image (§5.1.3), or the enlarged region about the
  // window (CollisionConfig::fraction_region_factor).
  if (config.fraction_region_factor > 0.0) {
    const double rh = 0.5 * config.fraction_region_factor * in.window_side_px;
    for (int i = 0; i < n; ++i) {
      const int g = group[static_cast<size_t>(xm.labels[i])];
      if (g >= 0 && std::abs(s.u[i] - centre.x()) <= rh && std::abs(s.v[i] - centre.y()) <= rh)
        ++r.motions[static_cast<size_t>(g)].n_region;
    }
  } else {
    for (FlowMotion& m : r.motions) m.n_region = m.n;
  }
  for (FlowMotion& m : r.motions) {
    m.window_fraction = static_cast<double>(m.a) / std::max(1, m.n_region);
    m.centroid_px /= m.n;
    m.relative_flow_px /= m.n;
    m.gradient_tensor /= m.n;
    m.mean_ego_flow_px /= m.n;
    // CollisionConfig::aperture_min_ratio: the part of the motion along the directions its
    // vectors' gradients measure, against the threshold its clusters passed.
    m.aperture_flow_px = m.relative_flow_px;
    if (aperture) {
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(m.gradient_tensor);
      m.aperture_flow_px.setZero();
      for (int k = 0; k < 2; ++k) {
        const double keep = std::min(1.0, std::max(0.0, eig.eigenvalues()(k)) /
                                              config.aperture_min_ratio);
        const Eigen::Vector2d e = eig.eigenvectors().col(k);
        m.aperture_flow_px += keep * m.relative_flow_px.dot(e) * e;
      }
      m.aperture_limited =
          m.aperture_flow_px.norm() < std::max(r.motion_threshold_px,
                                               config.min_relative_motion_ego_fraction *
                                                   m.mean_ego_flow_px);
    }
  }

  // Hand-coupled motions (header comment): mark this check's window vectors that move with the
  // hand, and test each motion against the marks of the previous checks.
  const Eigen::Vector2d h = r.hand_relative_flow_px;
  r.hand_moves = h.allFinite() &&
                 h.norm() >= std::max(config.coupled_min_hand_motion_px,
                                      config.coupled_min_hand_motion_sigma * sigma);
  if (r.hand_moves) {
    const double min_mark = config.coupled_mark_sigma * sigma;
    for (int i = 0; i < n; ++i) {
      if (!s.in_window[i]) continue;
      const Eigen::Vector2d rel(rx[i], ry[i]);
      if (rel.norm() >= min_mark &&
          (config.coupled_mark_any_direction || rel.dot(h) > 0.5 * h.squaredNorm()))
        r.hand_coupled_offsets_px.emplace_back(s.u[i] - hand.x(), s.v[i] - hand.y());
    }
  }
  if (r.hand_moves && in.hand_moving_checks >= 0) {
    // Previous checks' marks, and in the warm-up of a move this check's own.
    const bool warmup = in.hand_moving_checks < config.coupled_warmup_checks;
    std::vector<const std::vector<Eigen::Vector2d>*> lists;
    for (const auto& l : in.hand_coupled_history) lists.push_back(&l);
    if (warmup) lists.push_back(&r.hand_coupled_offsets_px);
    const int min_checks = warmup ? 1 : config.coupled_min_checks;
    const double r2 = config.coupled_radius_px * config.coupled_radius_px;
    std::vector<int> near(static_cast<size_t>(num_groups), 0);
    for (int i = 0; i < n; ++i) {
      const int g = group[static_cast<size_t>(xm.labels[i])];
      if (g < 0 || !s.in_window[i]) continue;
      const Eigen::Vector2d offset(s.u[i] - hand.x(), s.v[i] - hand.y());
      int hits = 0;
      for (const auto* l : lists) {
        for (const Eigen::Vector2d& mark : *l) {
          if ((mark - offset).squaredNorm() <= r2) {
            ++hits;
            break;
          }
        }
        if (hits >= min_checks) break;
      }
      if (hits >= min_checks) ++near[static_cast<size_t>(g)];
    }
    for (int g = 0; g < num_groups; ++g) {
      FlowMotion& m = r.motions[static_cast<size_t>(g)];
      if (m.a == 0) continue;
      m.coupled_share = static_cast<double>(near[static_cast<size_t>(g)]) / m.a;
      m.hand_coupled = m.coupled_share >= config.coupled_fraction;
    }
  }

  // The tests of §5.1.3 (a_i / n_i > 0.5, enough window vectors) and the hand-coupled one.
  auto passesWindowTests = [&](const FlowMotion& m) {
    return m.window_fraction > config.min_window_fraction && m.a >= config.min_cluster_vectors &&
           !m.hand_coupled;
  };
  // Photometric confirmation (CollisionConfig::min_photometric_support) of the motions that
  // pass them: does the flow explain the image change better than the ego-motion?
  if (have_images) {
    std::vector<char> candidate(static_cast<size_t>(num_groups), 0);
    bool any = false;
    for (int g = 0; g < num_groups; ++g) {
      candidate[static_cast<size_t>(g)] = passesWindowTests(r.motions[static_cast<size_t>(g)]);
      any = any || candidate[static_cast<size_t>(g)];
    }
    if (any) {
      const cv::Mat& g0 = grey0;
      const cv::Mat g1 = toGrey(in.image1);
      const int pr = config.photometric_patch_radius_px;
      std::vector<double> e_ego(static_cast<size_t>(num_groups), 0.0);
      std::vector<double> e_flow(static_cast<size_t>(num_groups), 0.0);
      for (int i = 0; i < n; ++i) {
        const int g = group[static_cast<size_t>(xm.labels[i])];
        if (g < 0 || !candidate[static_cast<size_t>(g)] || !s.in_window[i]) continue;
        // The ego-motion this vector's relative flow was measured against.
        const double ego_x = s.fx[i] - (rx[i] - ego_reference.x());
        const double ego_y = s.fy[i] - (ry[i] - ego_reference.y());
        for (int dy = -pr; dy <= pr; ++dy) {
          const int y = static_cast<int>(s.v[i]) + dy;
          if (y < 0 || y >= size.height) continue;
          const unsigned char* row0 = g0.ptr<unsigned char>(y);
          for (int dx = -pr; dx <= pr; ++dx) {
            const int x = static_cast<int>(s.u[i]) + dx;
            if (x < 0 || x >= size.width) continue;
            const double a0 = row0[x];
            const double de = bilinear(g1, x + ego_x, y + ego_y) - a0;
            const double df = bilinear(g1, x + s.fx[i], y + s.fy[i]) - a0;
            e_ego[static_cast<size_t>(g)] += de * de;
            e_flow[static_cast<size_t>(g)] += df * df;
          }
        }
      }
      for (int g = 0; g < num_groups; ++g) {
        if (!candidate[static_cast<size_t>(g)]) continue;
        const double eg = e_ego[static_cast<size_t>(g)];
        r.motions[static_cast<size_t>(g)].photometric_support =
            eg > 0.0 ? 1.0 - e_flow[static_cast<size_t>(g)] / eg : 0.0;
      }
    }
  }

  // Geometric confirmation (CollisionConfig::depth_veto): does the depth move with the flow?
  const bool have_depths = kinematic && in.depth1_m.type() == CV_32FC1 && in.depth1_m.size() == size;
  if (config.depth_veto && have_depths) {
    const int pr = config.photometric_patch_radius_px;
    const double margin = config.depth_veto_margin_m, cap = 0.02;
    auto depthAt = [&](double x, double y) -> double {
      const int xi = static_cast<int>(std::lround(x)), yi = static_cast<int>(std::lround(y));
      if (xi < 0 || yi < 0 || xi >= size.width || yi >= size.height) return NAN;
      const float d = in.depth1_m.at<float>(yi, xi);
      return std::isfinite(d) && d > 0.0f ? d : NAN;
    };
    for (int i = 0; i < n; ++i) {
      const int g = group[static_cast<size_t>(xm.labels[i])];
      if (g < 0 || !s.in_window[i]) continue;
      FlowMotion& m = r.motions[static_cast<size_t>(g)];
      if (!passesWindowTests(m)) continue;
      const double ego_x = s.fx[i] - (rx[i] - ego_reference.x());
      const double ego_y = s.fy[i] - (ry[i] - ego_reference.y());
      for (int dy = -pr; dy <= pr; ++dy) {
        const int y = static_cast<int>(s.v[i]) + dy;
        if (y < 0 || y >= size.height) continue;
        for (int dx = -pr; dx <= pr; ++dx) {
          const int x = static_cast<int>(s.u[i]) + dx;
          if (x < 0 || x >= size.width) continue;
          const float d0 = in.depth_m.at<float>(y, x);
          if (!(std::isfinite(d0) && d0 > 0.0f)) continue;
          const double z = (*in.X_C1C0 * in.camera.backProject(x, y, d0)).z();
          const double de = depthAt(x + ego_x, y + ego_y), df = depthAt(x + s.fx[i], y + s.fy[i]);
          if (!std::isfinite(de) || !std::isfinite(df)) continue;
          const double ae = std::min(std::abs(de - z), cap), af = std::min(std::abs(df - z), cap);
          ++m.depth_checked;
          if (af < ae - margin) ++m.depth_flow_better;
          else if (ae < af - margin) ++m.depth_ego_better;
        }
      }
    }
    for (FlowMotion& m : r.motions) {
      m.depth_vetoed = m.depth_ego_better >= config.depth_veto_min_pixels &&
                       m.depth_ego_better >= config.depth_veto_ratio * m.depth_flow_better;
      m.depth_unconfirmed = config.depth_confirm_min_pixels > 0 &&
                            m.depth_checked >= config.depth_confirm_min_checked &&
                            m.depth_flow_better < config.depth_confirm_min_pixels;
    }
  }

  // Largest first (ties by first cluster), then the cluster -> motion indices.
  std::stable_sort(r.motions.begin(), r.motions.end(),
                   [](const FlowMotion& a, const FlowMotion& b) { return a.n > b.n; });
  for (int g = 0; g < num_groups; ++g)
    for (int j : r.motions[static_cast<size_t>(g)].clusters)
      r.clusters[static_cast<size_t>(j)].motion = g;

  // The test of §5.1.3 (a_i / n_i > 0.5) with enough window vectors; the firing motion with the
  // most window vectors (ties: the larger window fraction) is the collision.
  for (int g = 0; g < num_groups; ++g) {
    FlowMotion& m = r.motions[static_cast<size_t>(g)];
    m.collision = passesWindowTests(m) &&
                  !(m.photometric_support < config.min_photometric_support) && !m.depth_vetoed &&
                  !m.depth_unconfirmed && !m.aperture_limited;
    if (!m.collision) continue;
    if (r.colliding_motion < 0) {
      r.colliding_motion = g;
      continue;
    }
    const FlowMotion& best = r.motions[static_cast<size_t>(r.colliding_motion)];
    if (m.a > best.a || (m.a == best.a && m.window_fraction > best.window_fraction))
      r.colliding_motion = g;
  }
  r.vision_status = VisionStatus::kOk;
  r.vision_collision = r.colliding_motion >= 0;

  // Collision localization (§5.2.1): the fingertip nearest to the moved object's vectors.
  if (r.vision_collision) {
    Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
    int count = 0;
    std::array<double, 2> nearest{std::numeric_limits<double>::infinity(),
                                  std::numeric_limits<double>::infinity()};
    for (int i = 0; i < n; ++i) {
      if (r.clusters[static_cast<size_t>(xm.labels[i])].motion != r.colliding_motion ||
          !s.in_window[i])
        continue;
      const Eigen::Vector2d p(s.u[i], s.v[i]);
      centroid += p;
      ++count;
      for (int jaw = 0; jaw < 2; ++jaw) {
        const Eigen::Vector2d& tip = in.jaw_tips_px[static_cast<size_t>(jaw)];
        if (tip.allFinite()) nearest[jaw] = std::min(nearest[jaw], (p - tip).norm());
      }
    }
    centroid /= std::max(1, count);
    for (int jaw = 0; jaw < 2; ++jaw) {
      const Eigen::Vector2d& tip = in.jaw_tips_px[static_cast<size_t>(jaw)];
      if (!tip.allFinite()) continue;
      r.jaw_distance_px[jaw] = nearest[jaw];
      r.jaw_centroid_distance_px[jaw] = (centroid - tip).norm();
    }
    const bool v0 = std::isfinite(r.jaw_distance_px[0]);
    const bool v1 = std::isfinite(r.jaw_distance_px[1]);
    if (v0 && v1) {
      // Nearest vector decides; within half a pixel (a tie on the sampling grid) the centroid.
      const double d = r.jaw_distance_px[0] - r.jaw_distance_px[1];
      if (std::abs(d) > 0.5) {
        r.colliding_jaw = d < 0.0 ? 0 : 1;
      } else {
        r.colliding_jaw = r.jaw_centroid_distance_px[0] <= r.jaw_centroid_distance_px[1] ? 0 : 1;
      }
    } else if (v0 || v1) {
      r.colliding_jaw = v0 ? 0 : 1;
    }
  }

  // Motion along the line of sight (depth_motion.hpp): when the flow found none, the depth.
  if (!r.vision_collision && config.depth_motion.enabled && kinematic && !in.depth1_m.empty()) {
    r.depth_motion = detectDepthMotion(in.depth_m, in.depth1_m, in.camera, *in.X_C1C0, r.window,
                                       in.ignore_mask, in.jaw_tips_px, config.depth_motion);
    if (r.depth_motion.moved) {
      r.vision_collision = true;
      r.depth_collision = true;
      const std::array<double, 2>& d = r.depth_motion.jaw_distance_px;
      if (std::isfinite(d[0]) || std::isfinite(d[1]))
        r.colliding_jaw = !std::isfinite(d[1]) || (std::isfinite(d[0]) && d[0] <= d[1]) ? 0 : 1;
      r.jaw_distance_px = d;
    }
  }

  // Fusion with the wrist force.
  r.collision = r.vision_collision || r.ft_collision;
  r.source = r.vision_collision
                 ? (r.ft_collision ? CollisionSource::kBoth : CollisionSource::kVision)
                 : (r.ft_collision ? CollisionSource::kForceTorque : CollisionSource::kNone);
  std::ostringstream os;
  os << "vision ok: " << r.num_vectors << " vectors (" << r.num_window_vectors
     << " in the window), k = " << r.k << ", sigma_r = " << r.residual_sigma_px << " px"
     << (r.ego_motion_used == EgoMotionModel::kKinematic ? " (kinematic ego-motion)" : "")
     << ego_note << "; ";
  if (r.depth_collision) {
    os << r.depth_motion.message;
    if (r.colliding_jaw >= 0) os << ", nearest jaw " << r.colliding_jaw;
    os << "; ";
  } else if (r.vision_collision) {
    const FlowMotion& c = r.motions[static_cast<size_t>(r.colliding_motion)];
    os << "motion " << r.colliding_motion << " (" << c.clusters.size() << " clusters) moves ("
       << c.relative_flow_px.x() << ", " << c.relative_flow_px.y()
       << ") px against the ego-motion with " << c.a << "/" << c.n_region << "/" << c.n
       << " vectors in the window";
    if (std::isfinite(c.photometric_support))
      os << ", photometric support " << c.photometric_support;
    if (c.depth_flow_better + c.depth_ego_better > 0)
      os << ", depth follows the flow at " << c.depth_flow_better << " px, the ego-motion at "
         << c.depth_ego_better;
    if (r.colliding_jaw >= 0) os << ", nearest jaw " << r.colliding_jaw;
    os << "; ";
  } else if (!r.motions.empty()) {
    // The distinct motion with the most window vectors: why it did not fire.
    const FlowMotion* best = &r.motions.front();
    for (const FlowMotion& m : r.motions)
      if (m.a > best->a) best = &m;
    os << "no motion fired (" << r.motions.size() << " distinct; most in the window: " << best->a
       << "/" << best->n_region << "/" << best->n << " vectors, " << best->relative_flow_px.norm() << " px"
       << (best->hand_coupled ? ", hand-coupled" : "")
       << (best->aperture_limited ? ", along edges (the aperture problem)" : "");
    if (std::isfinite(best->photometric_support))
      os << ", photometric support " << best->photometric_support;
    if (best->depth_vetoed)
      os << ", depth does not move with it (" << best->depth_ego_better << " px against "
         << best->depth_flow_better << ")";
    else if (best->depth_unconfirmed)
      os << ", depth does not confirm it (" << best->depth_flow_better << " of "
         << best->depth_checked << " px follow it)";
    os << "); ";
  }
  os << "collision: " << toString(r.source) << ft_note;
  r.message = os.str();
  return r;
}

}  // namespace nudge::collision
