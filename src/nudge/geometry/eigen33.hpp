#pragma once
// Fast eigen-decomposition of a symmetric positive semi-definite 3x3 matrix, specialised for the
// normal of a point neighbourhood (the eigenvector of the smallest eigenvalue of its covariance).
//
// The smallest eigenvalue l0 is the first root of the characteristic polynomial
// p(l) = det(A - l I) = -l^3 + a l^2 - b l + c. On [0, l0] p is decreasing and convex
// (p'' = 2a - 6l > 0 since l0 <= a/3), so Newton's method from l = 0 climbs monotonically to l0;
// for a flat neighbourhood (l0 << l1) its first step c/b is already within l0^2/l1 and two or
// three more steps reach double precision. Only near-isotropic neighbourhoods (l0 ~ l1) converge
// slowly; they fall back to the trigonometric solution of the cubic (Smith 1961, as Eigen's
// computeDirect and PCL's eigen33). The eigenvector is the largest cross product of two rows of
// (A - l0 I). This costs ~25 ns against ~100 ns for the trigonometric solution (acos and cos),
// which matters at 300 000 pixels per frame.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

namespace nudge::detail {

/// Eigenvalues (ascending) and the unit eigenvector of the smallest one.
template <typename Scalar>
struct SmallestEigen3 {
  using Vec = Eigen::Matrix<Scalar, 3, 1>;
  Vec eigenvalues = Vec::Zero();  ///< l0 <= l1 <= l2
  Vec v0 = Vec::UnitZ();          ///< unit eigenvector of l0
  bool ok = false;  ///< false if A is zero or of rank 1, or l0 is a repeated eigenvalue
};

/// Decomposes the symmetric positive semi-definite matrix A (not checked). In float (the organized
/// normals) the eigenvector is accurate to ~1e-7 / (l1 - l0) relative to l2, ample for normals
/// (1e-4 rad even for l1 / l2 = 1e-3); double serves the rest.
template <typename Scalar>
inline SmallestEigen3<Scalar> smallestEigen3(const Eigen::Matrix<Scalar, 3, 3>& A_in) {
  using S = Scalar;
  using Vec = Eigen::Matrix<S, 3, 1>;
  SmallestEigen3<S> out;
  const S scale = A_in.cwiseAbs().maxCoeff();
  if (!(scale > S(0)) || !std::isfinite(scale)) return out;
  const S inv_scale = S(1) / scale;  // entries in [-1, 1]: tolerances become absolute
  const S a00 = A_in(0, 0) * inv_scale, a11 = A_in(1, 1) * inv_scale, a22 = A_in(2, 2) * inv_scale;
  const S a01 = A_in(0, 1) * inv_scale, a02 = A_in(0, 2) * inv_scale, a12 = A_in(1, 2) * inv_scale;
  // Newton stops at a step below this (relative to the trace): a few units of the precision.
  const S tol = std::numeric_limits<S>::epsilon() * S(16);
  // Rank tests on the scaled matrix: b ~ l1 l2 and the best cross product ~ (l1 l2)^2 are at
  // rounding level for a rank-1 matrix.
  const S tiny_b = tol;
  const S tiny = tol * tol;

  // Coefficients of p: a = trace, b = sum of principal 2x2 minors, c = det.
  const S a = a00 + a11 + a22;
  const S m0 = a11 * a22 - a12 * a12, m1 = a00 * a22 - a02 * a02, m2 = a00 * a11 - a01 * a01;
  const S b = m0 + m1 + m2;
  const S c = a00 * m0 - a01 * (a01 * a22 - a12 * a02) + a02 * (a01 * a12 - a11 * a02);
  if (!(b > tiny_b)) {  // l0 l1 + l0 l2 + l1 l2 = 0: rank <= 1, a line or a point
    out.eigenvalues = Vec(S(0), S(0), a * scale);
    return out;
  }

  // Newton from 0 (its first step, c / b, done in closed form).
  S l0 = std::max(S(0), c / b);
  bool converged = false;
  for (int it = 0; it < 8; ++it) {
    const S p = ((a - l0) * l0 - b) * l0 + c;
    const S dp = (S(2) * a - S(3) * l0) * l0 - b;
    if (!(dp < S(0))) break;
    const S step = p / dp;
    l0 -= step;
    if (std::abs(step) <= tol * a) {
      converged = true;
      break;
    }
  }
  if (!converged) {
    // Trigonometric solution: A = q I + p B with B traceless, det(B) / 2 = cos(3 phi).
    const S q = a / S(3);
    const S b00 = a00 - q, b11 = a11 - q, b22 = a22 - q;
    const S p2 = (b00 * b00 + b11 * b11 + b22 * b22 + S(2) * (a01 * a01 + a02 * a02 + a12 * a12)) / S(6);
    if (p2 <= tiny) {  // A = q I: every direction is an eigenvector
      out.eigenvalues.setConstant(q * scale);
      return out;
    }
    const S pp = std::sqrt(p2);
    const S det_b = (b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02) +
                     a02 * (a01 * a12 - b11 * a02)) /
                    (p2 * pp);
    const S phi = std::acos(std::clamp(det_b / S(2), S(-1), S(1))) / S(3);
    l0 = q + S(2) * pp * std::cos(phi + S(2.0 * M_PI / 3.0));
  }
  // The other two: l1 + l2 = a - l0, l1 l2 = b - l0 (l1 + l2).
  const S s = a - l0;
  const S disc = std::max(S(0), s * s - S(4) * (b - l0 * s));
  const S l2 = S(0.5) * (s + std::sqrt(disc));
  const S l1 = s - l2;
  out.eigenvalues = Vec(l0, l1, l2) * scale;

  // Eigenvector of l0: orthogonal to the rows of (A - l0 I), which span its orthogonal complement.
  const Vec r0(a00 - l0, a01, a02), r1(a01, a11 - l0, a12), r2(a02, a12, a22 - l0);
  const Vec c01 = r0.cross(r1), c02 = r0.cross(r2), c12 = r1.cross(r2);
  const S n01 = c01.squaredNorm(), n02 = c02.squaredNorm(), n12 = c12.squaredNorm();
  S best = n01;
  Vec v = c01;
  if (n02 > best) {
    best = n02;
    v = c02;
  }
  if (n12 > best) {
    best = n12;
    v = c12;
  }
  // The rows have rank 2 only if l0 is simple; the best cross product is ~ (l1 - l0)(l2 - l0).
  if (!(best > tiny)) return out;
  out.v0 = v / std::sqrt(best);
  out.ok = true;
  return out;
}


/// Structure-of-arrays input/output of smallestEigen3Batch(): N symmetric matrices as their six
/// distinct entries, and per matrix the unit eigenvector of the smallest eigenvalue, the surface
/// variation l0 / (l0 + l1 + l2) and a status.
template <int N>
struct Eigen3Batch {
  using Arr = Eigen::Array<float, N, 1>;
  Arr c00, c01, c02, c11, c12, c22;  ///< input entries (zero for unused slots)
  Arr nx, ny, nz;                    ///< output unit eigenvector of l0
  Arr variation;                     ///< output l0 / (l0 + l1 + l2)
  /// Output: 0 = solved; 1 = not reliable here (l0 > l1 / 10 or a near-repeated l0), to be
  /// solved by smallestEigen3(); 2 = degenerate (zero, rank 1, or l1 <= 1e-6 l2: a line).
  Arr status;
};

/// smallestEigen3 for N matrices at once, branch-free so that Eigen evaluates every step with
/// SIMD packets (4-8 matrices per instruction): the estimate c / b and one Newton step, no loop
/// and no trigonometric fallback. For l0 <= l1 / 10 (every surface patch that is not a corner
/// or a noise blob) c / b is within ~l0^2 / l1 <= l1 / 100 of l0, the Newton step squares that
/// relative error to ~1e-4, and the eigenvector error is below 1e-4 rad (0.006 deg); other
/// matrices are marked status 1 for the scalar solver.
template <int N>
inline void smallestEigen3Batch(Eigen3Batch<N>& io) {
  using Arr = typename Eigen3Batch<N>::Arr;
  const float tiny_b = std::numeric_limits<float>::epsilon() * 16.0f;  // as in smallestEigen3
  const float tiny = tiny_b * tiny_b;
  const Arr scale = io.c00.abs().max(io.c01.abs()).max(io.c02.abs()).max(io.c11.abs())
                        .max(io.c12.abs()).max(io.c22.abs());
  const Arr inv = (scale > std::numeric_limits<float>::min()).select(scale.inverse(), Arr::Zero());
  const Arr a00 = io.c00 * inv, a01 = io.c01 * inv, a02 = io.c02 * inv;
  const Arr a11 = io.c11 * inv, a12 = io.c12 * inv, a22 = io.c22 * inv;
  const Arr a = a00 + a11 + a22;
  const Arr m0 = a11 * a22 - a12 * a12, m1 = a00 * a22 - a02 * a02, m2 = a00 * a11 - a01 * a01;
  const Arr b = m0 + m1 + m2;
  const Arr c = a00 * m0 - a01 * (a01 * a22 - a12 * a02) + a02 * (a01 * a12 - a11 * a02);
  const Arr b_safe = (b > tiny_b).select(b, Arr::Ones());
  Arr l0 = (c / b_safe).max(0.0f);
  {  // one Newton step
    const Arr p = ((a - l0) * l0 - b) * l0 + c;
    const Arr dp = (2.0f * a - 3.0f * l0) * l0 - b;
    l0 = (dp < -tiny).select(l0 - p / dp.min(-tiny), l0);
  }
  const Arr s = a - l0;
  const Arr disc = (s * s - 4.0f * (b - l0 * s)).max(0.0f);
  const Arr l2 = 0.5f * (s + disc.sqrt());
  const Arr l1 = s - l2;

  // Rows of (A - l0 I) and their cross products; keep the largest.
  const Arr r00 = a00 - l0, r11 = a11 - l0, r22 = a22 - l0;
  // r0 = (r00, a01, a02), r1 = (a01, r11, a12), r2 = (a02, a12, r22)
  const Arr x01 = a01 * a12 - a02 * r11, y01 = a02 * a01 - r00 * a12, z01 = r00 * r11 - a01 * a01;
  const Arr x02 = a01 * r22 - a02 * a12, y02 = a02 * a02 - r00 * r22, z02 = r00 * a12 - a01 * a02;
  const Arr x12 = r11 * r22 - a12 * a12, y12 = a12 * a02 - a01 * r22, z12 = a01 * a12 - r11 * a02;
  const Arr n01 = x01 * x01 + y01 * y01 + z01 * z01;
  const Arr n02 = x02 * x02 + y02 * y02 + z02 * z02;
  const Arr n12 = x12 * x12 + y12 * y12 + z12 * z12;
  // The masks are materialized: a lazy `n12 > best` would be re-evaluated after `best` changes.
  using Mask = Eigen::Array<bool, N, 1>;
  const Mask pick02 = n02 > n01;
  const Arr best01 = pick02.select(n02, n01);
  const Mask pick12 = n12 > best01;
  const Arr best = pick12.select(n12, best01);
  const Arr vx = pick12.select(x12, pick02.select(x02, x01));
  const Arr vy = pick12.select(y12, pick02.select(y02, y01));
  const Arr vz = pick12.select(z12, pick02.select(z02, z01));
  const Arr inv_len = (best > tiny).select(best.max(tiny).sqrt().inverse(), Arr::Zero());
  io.nx = vx * inv_len;
  io.ny = vy * inv_len;
  io.nz = vz * inv_len;
  io.variation = (a > tiny).select(l0 / a.max(tiny), Arr::Zero());
  const Mask degenerate = (b <= tiny_b) || (l1 <= 1e-6f * l2);
  const Mask unreliable = (l0 > 0.1f * l1) || (best <= tiny);
  io.status = degenerate.select(Arr::Constant(2.0f), unreliable.select(Arr::Ones(), Arr::Zero()));
}

}  // namespace nudge::detail
