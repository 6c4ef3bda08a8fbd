#include "nudge/geometry/rigid_fit.hpp"

#include <Eigen/SVD>
#include <cmath>
#include <sstream>

#include "nudge/core/check.hpp"

namespace nudge {
namespace {

template <typename Vec>
RigidFitResult fitImpl(std::span<const Vec> a, std::span<const Vec> b,
                       std::span<const double> weights, const RigidFitConfig& config) {
  if (const std::string e = config.validate(); !e.empty()) NUDGE_FAIL("fitRigidTransform: ", e);
  NUDGE_CHECK(a.size() == b.size(), "fitRigidTransform: ", a.size(), " points a but ", b.size(),
              " points b");
  NUDGE_CHECK(weights.empty() || weights.size() == a.size(), "fitRigidTransform: ",
              weights.size(), " weights for ", a.size(), " pairs");
  const std::size_t n = a.size();
  auto w = [&](std::size_t i) { return weights.empty() ? 1.0 : weights[i]; };

  // Weighted centroids.
  RigidFitResult out;
  double total = 0.0;
  Eigen::Vector3d mean_a = Eigen::Vector3d::Zero(), mean_b = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    NUDGE_CHECK(std::isfinite(w(i)) && w(i) >= 0.0, "fitRigidTransform: weight ", i, " = ", w(i),
                " must be finite and >= 0");
    NUDGE_CHECK(a[i].allFinite() && b[i].allFinite(), "fitRigidTransform: pair ", i,
                " is not finite");
    if (w(i) <= 0.0) continue;
    ++out.num_points;
    total += w(i);
    mean_a += w(i) * a[i].template cast<double>();
    mean_b += w(i) * b[i].template cast<double>();
  }
  if (out.num_points < 3) {
    out.message = std::to_string(out.num_points) + " pairs with positive weight; at least 3 needed";
    return out;
  }
  mean_a /= total;
  mean_b /= total;

  // Cross-covariance H = sum w (b - mean_b)(a - mean_a)^T; R = V diag(1, 1, det(V U^T)) U^T.
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    if (w(i) <= 0.0) continue;
    H.noalias() += w(i) * (b[i].template cast<double>() - mean_b) *
                   (a[i].template cast<double>() - mean_a).transpose();
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d s = svd.singularValues();
  if (!(s[0] > 0.0) || !(s[1] > config.min_singular_ratio * s[0])) {
    std::ostringstream os;
    os << "degenerate correspondences: singular values of the cross-covariance (" << s.transpose()
       << ") show coincident or collinear points; the rotation about their line is undetermined";
    out.message = os.str();
    return out;
  }
  const Eigen::Matrix3d U = svd.matrixU();
  const Eigen::Matrix3d V = svd.matrixV();
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (V * U.transpose()).determinant() < 0.0 ? -1.0 : 1.0;  // no reflections
  const Eigen::Matrix3d R = V * D * U.transpose();
  out.X_AB.linear() = R;
  out.X_AB.translation() = mean_a - R * mean_b;

  double sum_sq = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    if (w(i) <= 0.0) continue;
    sum_sq += w(i) * (a[i].template cast<double>() - out.X_AB * b[i].template cast<double>())
                         .squaredNorm();
  }
  out.rms_error_m = std::sqrt(sum_sq / total);
  out.valid = true;
  return out;
}

}  // namespace

std::string RigidFitConfig::validate() const {
  std::ostringstream os;
  if (!(std::isfinite(min_singular_ratio) && min_singular_ratio >= 0.0 && min_singular_ratio < 1.0)) {
    os << "RigidFitConfig.min_singular_ratio = " << min_singular_ratio << " must be within [0, 1)";
  }
  return os.str();
}

RigidFitResult fitRigidTransform(std::span<const Eigen::Vector3d> a,
                                 std::span<const Eigen::Vector3d> b,
                                 std::span<const double> weights, const RigidFitConfig& config) {
  return fitImpl(a, b, weights, config);
}

RigidFitResult fitRigidTransform(std::span<const Eigen::Vector3f> a,
                                 std::span<const Eigen::Vector3f> b,
                                 std::span<const double> weights, const RigidFitConfig& config) {
  return fitImpl(a, b, weights, config);
}

}  // namespace nudge
