#include "nudge/core/pose.hpp"

#include <algorithm>
#include <cmath>

#include "nudge/core/check.hpp"

namespace nudge {

std::array<double, 16> toRowMajor(const Isometry3& X) {
  std::array<double, 16> m{};
  const Eigen::Matrix4d M = X.matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m[4 * r + c] = M(r, c);
  return m;
}

Isometry3 fromRowMajor(const std::array<double, 16>& m, const char* what) {
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) {
      NUDGE_CHECK(std::isfinite(m[4 * r + c]), what, ": element ", 4 * r + c, " is not finite");
      M(r, c) = m[4 * r + c];
    }
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  const double orth_err = (R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  // 1e-4 accepts poses printed with 6 significant digits, rejects anything that is not a rotation.
  NUDGE_CHECK(orth_err < 1e-4 && R.determinant() > 0, what,
              ": rotation block is not a proper rotation (orthonormality error ", orth_err, ")");
  NUDGE_CHECK(std::abs(M(3, 0)) + std::abs(M(3, 1)) + std::abs(M(3, 2)) < 1e-9 &&
                  std::abs(M(3, 3) - 1) < 1e-9,
              what, ": last row must be 0 0 0 1");
  Isometry3 X = Isometry3::Identity();
  // Re-orthonormalize so that tiny print rounding never accumulates.
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  X.linear() = svd.matrixU() * svd.matrixV().transpose();
  X.translation() = M.topRightCorner<3, 1>();
  return X;
}

double rotationAngleDeg(const Eigen::Matrix3d& R) {
  const double c = std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / M_PI;
}

Isometry3 makePose(const Eigen::Vector3d& t, double roll_rad, double pitch_rad, double yaw_rad) {
  Isometry3 X = Isometry3::Identity();
  X.linear() = (Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(pitch_rad, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  X.translation() = t;
  return X;
}

}  // namespace nudge
