#pragma once
// Rigid transforms, named by frames (Drake style): X_AB maps points from B to A, p_A = X_AB * p_B.

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <array>

namespace nudge {

using Isometry3 = Eigen::Isometry3d;

/// 16 numbers, row-major, as in camera.json's X_WC.
std::array<double, 16> toRowMajor(const Isometry3& X);
/// Inverse of toRowMajor; throws nudge::Error when the rotation block is not orthonormal.
Isometry3 fromRowMajor(const std::array<double, 16>& m, const char* what = "transform");

/// Rotation angle of R in degrees, in [0, 180].
double rotationAngleDeg(const Eigen::Matrix3d& R);

/// A transform from a translation and roll-pitch-yaw (applied as Rz(yaw) Ry(pitch) Rx(roll)).
Isometry3 makePose(const Eigen::Vector3d& t, double roll_rad = 0, double pitch_rad = 0,
                   double yaw_rad = 0);

}  // namespace nudge
