#pragma once
// Closed-form rigid transform between corresponding point sets: the step of ICP (thesis §3.3.2,
// "the 3D transformation that minimizes the mean squared distance between all the pairs is
// calculated ... using the method described in [Horn, 1987]"). Implemented by the SVD form of the
// same least-squares problem (Arun et al. 1987, with Umeyama's 1991 reflection correction), with
// optional per-pair weights.

#include <Eigen/Geometry>
#include <span>
#include <string>

namespace nudge {

/// Options of fitRigidTransform().
struct RigidFitConfig {
  /// The fit is degenerate (rotation not unique) when the second singular value of the weighted
  /// cross-covariance is below this fraction of the first: the points are (nearly) collinear or
  /// coincide. The singular values scale with the squared extent, so 1e-8 means a width below
  /// 1/10 000 of the length -- 0.1 mm across a 1 m line, well below depth noise.
  double min_singular_ratio = 1e-8;

  std::string validate() const;  ///< empty if valid, else the field, value and constraint
};

/// Outcome of fitRigidTransform().
struct RigidFitResult {
  bool valid = false;  ///< false for fewer than 3 pairs, zero total weight or collinear points
  /// The rigid transform minimizing sum_i w_i |a_i - X_AB b_i|^2 (identity if not valid).
  Eigen::Isometry3d X_AB = Eigen::Isometry3d::Identity();
  double rms_error_m = 0.0;  ///< weighted RMS of |a_i - X_AB b_i| [m]
  int num_points = 0;        ///< pairs with a positive weight
  std::string message;       ///< why the fit is not valid; empty if valid
};

/// Rigid transform X_AB with a_i ~ X_AB b_i (points of frame B mapped into frame A) from
/// corresponding points; `weights` is empty (all 1) or one non-negative weight per pair.
/// Degenerate inputs give valid = false and a message, never an exception; mismatched lengths,
/// negative or non-finite weights and non-finite points are usage errors and throw nudge::Error.
RigidFitResult fitRigidTransform(std::span<const Eigen::Vector3d> a,
                                 std::span<const Eigen::Vector3d> b,
                                 std::span<const double> weights = {},
                                 const RigidFitConfig& config = {});
/// As above for float points (accumulated in double).
RigidFitResult fitRigidTransform(std::span<const Eigen::Vector3f> a,
                                 std::span<const Eigen::Vector3f> b,
                                 std::span<const double> weights = {},
                                 const RigidFitConfig& config = {});

}  // namespace nudge
