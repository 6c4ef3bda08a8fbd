#include "nudge/geometry/primitives.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace nudge {
namespace {

/// Relative size below which a minimal sample counts as degenerate: sin(angle) of collinear
/// points, the normalized volume of coplanar points. 1e-9 is ~1000x double precision on the
/// products involved; samples that pass it but are nearly degenerate only produce bad models,
/// which RANSAC rejects by their support.
constexpr double kDegenerate = 1e-9;

/// Gauss-Newton stops when a step moves no parameter more than this [m or rad]: 1e-9 m is far
/// below any depth sensor's resolution.
constexpr double kStepTolerance = 1e-9;
/// Gauss-Newton iterations: from a RANSAC start it converges in 3-6; 50 only guards against
/// slow progress on nearly degenerate sets.
constexpr int kMaxGaussNewton = 50;

Eigen::Vector3d centroid(std::span<const Eigen::Vector3f> points) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& p : points) sum += p.cast<double>();
  return sum / static_cast<double>(points.size());
}

/// Two unit vectors u, v with (u, v, a) orthonormal.
void orthonormalBasis(const Eigen::Vector3d& a, Eigen::Vector3d& u, Eigen::Vector3d& v) {
  const Eigen::Vector3d helper =
      std::abs(a.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  u = a.cross(helper).normalized();
  v = a.cross(u);
}

/// Generic damped Gauss-Newton with step halving for a small parameter vector.
/// residuals(params, f, J) fills f (n) and, if J != nullptr, J (n x P); apply(params, delta)
/// returns the updated parameters. Returns false if no finite solution is reached.
template <int P, typename Residuals, typename Apply, typename Params>
bool gaussNewton(Params& params, int n, Residuals&& residuals, Apply&& apply) {
  Eigen::VectorXd f(n);
  Eigen::Matrix<double, Eigen::Dynamic, P> J(n, P);
  residuals(params, f, &J);
  double cost = f.squaredNorm();
  for (int it = 0; it < kMaxGaussNewton; ++it) {
    Eigen::Matrix<double, P, P> H = J.transpose() * J;
    const Eigen::Matrix<double, P, 1> g = J.transpose() * f;
    // Levenberg damping, tiny: it only regularizes exactly singular directions.
    H.diagonal().array() += 1e-12 * std::max(1.0, H.diagonal().maxCoeff());
    const Eigen::LDLT<Eigen::Matrix<double, P, P>> ldlt(H);
    if (ldlt.info() != Eigen::Success) return false;
    Eigen::Matrix<double, P, 1> delta = -ldlt.solve(g);
    if (!delta.allFinite()) return false;
    bool improved = false;
    for (int halving = 0; halving < 10; ++halving) {
      Params trial = apply(params, delta);
      residuals(trial, f, nullptr);
      const double trial_cost = f.squaredNorm();
      if (std::isfinite(trial_cost) && trial_cost <= cost) {
        params = trial;
        cost = trial_cost;
        improved = true;
        break;
      }
      delta *= 0.5;
    }
    if (!improved || delta.cwiseAbs().maxCoeff() < kStepTolerance) break;
    residuals(params, f, &J);
  }
  return std::isfinite(cost);
}

}  // namespace

double Cylinder::signedDistance(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d w = p - point;
  return (w - w.dot(axis) * axis).norm() - radius;
}

Eigen::Vector3d Cylinder::radialDirection(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d w = p - point;
  const Eigen::Vector3d w_perp = w - w.dot(axis) * axis;
  const double len = w_perp.norm();
  return len > 0.0 ? Eigen::Vector3d(w_perp / len) : Eigen::Vector3d::Zero();
}

std::optional<Plane> planeFromPoints(const Eigen::Vector3d& p1, const Eigen::Vector3d& p2,
                                     const Eigen::Vector3d& p3) {
  const Eigen::Vector3d v1 = p2 - p1;
  const Eigen::Vector3d v2 = p3 - p1;
  const Eigen::Vector3d n = v1.cross(v2);  // §3.1.2: n = v1 x v2
  const double len = n.norm();
  if (!(len > kDegenerate * v1.norm() * v2.norm()) || !std::isfinite(len)) return std::nullopt;
  Plane plane;
  plane.normal = n / len;
  plane.d = -plane.normal.dot(p1);  // §3.1.2: d = -n^T p_i
  return plane;
}

std::optional<Sphere> sphereFromPoints(const Eigen::Vector3d& p1, const Eigen::Vector3d& p2,
                                       const Eigen::Vector3d& p3, const Eigen::Vector3d& p4) {
  const Eigen::Vector3d m = (p1 + p2 + p3 + p4) / 4.0;
  const Eigen::Vector3d q[4] = {p1 - m, p2 - m, p3 - m, p4 - m};
  double extent = 0.0;
  for (const auto& qi : q) extent = std::max(extent, qi.norm());
  if (!(extent > 0.0) || !std::isfinite(extent)) return std::nullopt;

  // Rows 2..5 of M: (p^T p, x, y, z, 1). M1j drops row 1 and column j.
  Eigen::Matrix<double, 4, 5> rows;
  for (int i = 0; i < 4; ++i) rows.row(i) << q[i].squaredNorm(), q[i].x(), q[i].y(), q[i].z(), 1.0;
  auto minor1 = [&](int j) {  // |M1j| for j = 1..5
    Eigen::Matrix4d sub;
    int col = 0;
    for (int k = 0; k < 5; ++k) {
      if (k == j - 1) continue;
      sub.col(col++) = rows.col(k);
    }
    return sub.determinant();
  };
  const double m11 = minor1(1);
  // |M11| is 6x the signed volume of the tetrahedron; compare it with extent^3.
  if (!(std::abs(m11) > kDegenerate * extent * extent * extent)) return std::nullopt;
  const double m12 = minor1(2), m13 = minor1(3), m14 = minor1(4), m15 = minor1(5);
  const Eigen::Vector3d c(0.5 * m12 / m11, -0.5 * m13 / m11, 0.5 * m14 / m11);
  const double r2 = c.squaredNorm() - m15 / m11;
  if (!(r2 > 0.0) || !std::isfinite(r2) || !c.allFinite()) return std::nullopt;
  return Sphere{c + m, std::sqrt(r2)};
}

std::optional<Circle2D> circleFromPoints(const Eigen::Vector2d& q1, const Eigen::Vector2d& q2,
                                         const Eigen::Vector2d& q3) {
  const Eigen::Vector2d m = (q1 + q2 + q3) / 3.0;
  const Eigen::Vector2d a = q1 - m, b = q2 - m, c = q3 - m;
  const double x1 = a.x(), y1 = a.y(), x2 = b.x(), y2 = b.y(), x3 = c.x(), y3 = c.y();
  const double delta = x1 * (y3 - y2) + x2 * (y1 - y3) + x3 * (y2 - y1);
  const double extent2 = std::max({a.squaredNorm(), b.squaredNorm(), c.squaredNorm()});
  if (!(std::abs(delta) > kDegenerate * extent2) || !std::isfinite(delta)) return std::nullopt;
  const double s1 = x1 * x1 + y1 * y1, s2 = x2 * x2 + y2 * y2, s3 = x3 * x3 + y3 * y3;
  const double xc = ((y3 - y2) * s1 + (y1 - y3) * s2 + (y2 - y1) * s3) / (2.0 * delta);
  const double yc = ((x2 - x3) * s1 + (x3 - x1) * s2 + (x1 - x2) * s3) / (2.0 * delta);
  const Eigen::Vector2d center(xc, yc);
  return Circle2D{center + m, (a - center).norm()};
}

std::optional<GreatCircle> greatCircleFromNormals(const Eigen::Vector3d& n1,
                                                  const Eigen::Vector3d& n2,
                                                  double min_angle_rad) {
  const Eigen::Vector3d axis = n1.cross(n2);
  const double len = axis.norm();
  const double scale = n1.norm() * n2.norm();
  const double min_sin = std::max(kDegenerate, std::sin(std::clamp(min_angle_rad, 0.0, M_PI_2)));
  if (!(len > min_sin * scale) || !std::isfinite(len)) return std::nullopt;
  return GreatCircle{axis / len};
}

std::optional<Plane> fitPlaneLeastSquares(std::span<const Eigen::Vector3f> points) {
  if (points.size() < 3) return std::nullopt;
  const Eigen::Vector3d mean = centroid(points);
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector3d d = p.cast<double>() - mean;
    C.noalias() += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
  const Eigen::Vector3d l = eig.eigenvalues();
  if (eig.info() != Eigen::Success || !(l[1] > kDegenerate * l[2])) return std::nullopt;
  Plane plane;
  plane.normal = eig.eigenvectors().col(0).normalized();
  plane.d = -plane.normal.dot(mean);
  return plane;
}

std::optional<Sphere> fitSphereLeastSquares(std::span<const Eigen::Vector3f> points) {
  const int n = static_cast<int>(points.size());
  if (n < 4) return std::nullopt;
  const Eigen::Vector3d mean = centroid(points);

  // Algebraic start: |q|^2 + D^T q + E = 0 in centred coordinates, linear in (D, E).
  Eigen::Matrix4d AtA = Eigen::Matrix4d::Zero();
  Eigen::Vector4d Atb = Eigen::Vector4d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector3d q = p.cast<double>() - mean;
    const Eigen::Vector4d row(q.x(), q.y(), q.z(), 1.0);
    AtA.noalias() += row * row.transpose();
    Atb.noalias() -= row * q.squaredNorm();
  }
  const Eigen::FullPivLU<Eigen::Matrix4d> lu(AtA);
  if (lu.rank() < 4) return std::nullopt;
  const Eigen::Vector4d sol = lu.solve(Atb);
  Eigen::Vector4d params;  // (centre relative to mean, radius)
  params.head<3>() = -0.5 * sol.head<3>();
  const double r2 = params.head<3>().squaredNorm() - sol[3];
  if (!(r2 > 0.0) || !std::isfinite(r2)) return std::nullopt;
  params[3] = std::sqrt(r2);

  // Gauss-Newton on the geometric distances.
  auto residuals = [&](const Eigen::Vector4d& x, Eigen::VectorXd& f,
                       Eigen::Matrix<double, Eigen::Dynamic, 4>* J) {
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d w = points[i].cast<double>() - mean - x.head<3>();
      const double len = w.norm();
      f[i] = len - x[3];
      if (J) {
        const Eigen::Vector3d e = len > 0.0 ? Eigen::Vector3d(w / len) : Eigen::Vector3d::Zero();
        J->row(i) << -e.x(), -e.y(), -e.z(), -1.0;
      }
    }
  };
  auto apply = [](const Eigen::Vector4d& x, const Eigen::Matrix<double, 4, 1>& d) {
    return Eigen::Vector4d(x + d);
  };
  if (!gaussNewton<4>(params, n, residuals, apply)) return std::nullopt;
  if (!(params[3] > 0.0) || !params.allFinite()) return std::nullopt;
  return Sphere{params.head<3>() + mean, params[3]};
}

std::optional<Circle2D> fitCircleLeastSquares(std::span<const Eigen::Vector2d> points) {
  const int n = static_cast<int>(points.size());
  if (n < 3) return std::nullopt;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& q : points) mean += q;
  mean /= n;

  // Kasa: |q|^2 + D^T q + E = 0, linear in (D, E).
  Eigen::Matrix3d AtA = Eigen::Matrix3d::Zero();
  Eigen::Vector3d Atb = Eigen::Vector3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector2d q = p - mean;
    const Eigen::Vector3d row(q.x(), q.y(), 1.0);
    AtA.noalias() += row * row.transpose();
    Atb.noalias() -= row * q.squaredNorm();
  }
  const Eigen::FullPivLU<Eigen::Matrix3d> lu(AtA);
  if (lu.rank() < 3) return std::nullopt;
  const Eigen::Vector3d sol = lu.solve(Atb);
  Eigen::Vector3d params;
  params.head<2>() = -0.5 * sol.head<2>();
  const double r2 = params.head<2>().squaredNorm() - sol[2];
  if (!(r2 > 0.0) || !std::isfinite(r2)) return std::nullopt;
  params[2] = std::sqrt(r2);

  auto residuals = [&](const Eigen::Vector3d& x, Eigen::VectorXd& f,
                       Eigen::Matrix<double, Eigen::Dynamic, 3>* J) {
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d w = points[i] - mean - x.head<2>();
      const double len = w.norm();
      f[i] = len - x[2];
      if (J) {
        const Eigen::Vector2d e = len > 0.0 ? Eigen::Vector2d(w / len) : Eigen::Vector2d::Zero();
        J->row(i) << -e.x(), -e.y(), -1.0;
      }
    }
  };
  auto apply = [](const Eigen::Vector3d& x, const Eigen::Matrix<double, 3, 1>& d) {
    return Eigen::Vector3d(x + d);
  };
  if (!gaussNewton<3>(params, n, residuals, apply)) return std::nullopt;
  if (!(params[2] > 0.0) || !params.allFinite()) return std::nullopt;
  return Circle2D{params.head<2>() + mean, params[2]};
}

std::optional<Cylinder> fitCylinderLeastSquares(std::span<const Eigen::Vector3f> points,
                                                const Cylinder& initial) {
  const int n = static_cast<int>(points.size());
  if (n < 5 || !initial.axis.allFinite() || !(initial.axis.norm() > 0.0)) return std::nullopt;
  const Eigen::Vector3d mean = centroid(points);

  // State: axis a, axis point c (kept at the foot of the centroid, which decorrelates the axis
  // tilt from the axis shift), radius r. Local parameters per step: tilt (alpha, beta) of a
  // towards u, v; shift (gamma, delta) of c along u, v; radius change epsilon.
  struct State {
    Eigen::Vector3d a, c;
    double r;
  };
  auto foot = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& c) {
    return Eigen::Vector3d(c + (mean - c).dot(a) * a);
  };
  State s{initial.axis.normalized(), Eigen::Vector3d::Zero(), initial.radius};
  s.c = foot(s.a, initial.point);

  auto residuals = [&](const State& x, Eigen::VectorXd& f,
                       Eigen::Matrix<double, Eigen::Dynamic, 5>* J) {
    Eigen::Vector3d u, v;
    orthonormalBasis(x.a, u, v);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d w = points[i].cast<double>() - x.c;
      const double wa = w.dot(x.a);
      const Eigen::Vector3d w_perp = w - wa * x.a;
      const double rho = w_perp.norm();
      f[i] = rho - x.r;
      if (J) {
        const Eigen::Vector3d e =
            rho > 0.0 ? Eigen::Vector3d(w_perp / rho) : Eigen::Vector3d::Zero();
        const double eu = e.dot(u), ev = e.dot(v);
        J->row(i) << -wa * eu, -wa * ev, -eu, -ev, -1.0;
      }
    }
  };
  auto apply = [&](const State& x, const Eigen::Matrix<double, 5, 1>& d) {
    Eigen::Vector3d u, v;
    orthonormalBasis(x.a, u, v);
    State y;
    y.a = (x.a + d[0] * u + d[1] * v).normalized();
    y.c = foot(y.a, x.c + d[2] * u + d[3] * v);
    y.r = x.r + d[4];
    return y;
  };
  if (!gaussNewton<5>(s, n, residuals, apply)) return std::nullopt;
  if (!(s.r > 0.0) || !s.a.allFinite() || !s.c.allFinite()) return std::nullopt;
  return Cylinder{s.a, s.c, s.r};
}

std::optional<GreatCircle> fitGreatCircleLeastSquares(std::span<const Eigen::Vector3f> normals) {
  if (normals.size() < 2) return std::nullopt;
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  for (const auto& n : normals) {
    const Eigen::Vector3d d = n.cast<double>();
    S.noalias() += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(S);
  const Eigen::Vector3d l = eig.eigenvalues();
  if (eig.info() != Eigen::Success || !(l[1] > kDegenerate * l[2])) return std::nullopt;
  return GreatCircle{eig.eigenvectors().col(0).normalized()};
}

}  // namespace nudge
