#include "nudge/geometry/primitives.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include "geometry/synthetic_scene.hpp"

namespace nudge {
namespace {

using testing::axisAngleDeg;

/// Closed-form reference: the centre is equidistant from the four points, a 3x3 linear system
/// 2 (p_i - p_1)^T c = |p_i|^2 - |p_1|^2, i = 2..4.
Sphere sphereClosedForm(const Eigen::Vector3d* p) {
  Eigen::Matrix3d A;
  Eigen::Vector3d b;
  for (int i = 1; i < 4; ++i) {
    A.row(i - 1) = 2.0 * (p[i] - p[0]).transpose();
    b[i - 1] = p[i].squaredNorm() - p[0].squaredNorm();
  }
  const Eigen::Vector3d c = A.fullPivLu().solve(b);
  return {c, (p[0] - c).norm()};
}

/// The thesis's formula literally, in raw coordinates (no centring): minors of the 5x5 M.
Sphere sphereThesisLiteral(const Eigen::Vector3d* p) {
  Eigen::Matrix<double, 4, 5> rows;
  for (int i = 0; i < 4; ++i) rows.row(i) << p[i].squaredNorm(), p[i].x(), p[i].y(), p[i].z(), 1.0;
  auto minor1 = [&](int j) {
    Eigen::Matrix4d s;
    int col = 0;
    for (int k = 0; k < 5; ++k) {
      if (k != j - 1) s.col(col++) = rows.col(k);
    }
    return s.determinant();
  };
  const double m11 = minor1(1);
  const Eigen::Vector3d c(0.5 * minor1(2) / m11, -0.5 * minor1(3) / m11, 0.5 * minor1(4) / m11);
  return {c, std::sqrt(c.squaredNorm() - minor1(5) / m11)};
}

/// |M| with the first row built from x: zero exactly when x lies on the sphere (§3.1.2).
double detM(const Eigen::Vector3d& x, const Eigen::Vector3d* p) {
  Eigen::Matrix<double, 5, 5> M;
  M.row(0) << x.squaredNorm(), x.x(), x.y(), x.z(), 1.0;
  for (int i = 0; i < 4; ++i) M.row(i + 1) << p[i].squaredNorm(), p[i].x(), p[i].y(), p[i].z(), 1.0;
  return M.determinant();
}

TEST(SphereFromPoints, DeterminantSolutionMatchesClosedForm) {
  Rng rng(21);
  for (int t = 0; t < 500; ++t) {
    const Eigen::Vector3d c = testing::uniformInBox(rng, {-2, -2, -2}, {2, 2, 2});
    const double r = rng.uniform(0.01, 0.5);
    Eigen::Vector3d p[4];
    for (auto& pi : p) pi = c + r * testing::randomUnit(rng);
    const Sphere ref = sphereClosedForm(p);
    if ((ref.center - c).norm() > 1e-6 * r) continue;  // ill-conditioned random draw, skip
    const auto s = sphereFromPoints(p[0], p[1], p[2], p[3]);
    ASSERT_TRUE(s.has_value()) << t;
    EXPECT_LT((s->center - ref.center).norm(), 1e-7 * r) << t;
    EXPECT_NEAR(s->radius, ref.radius, 1e-7 * r) << t;
    EXPECT_LT((s->center - c).norm(), 1e-6 * r);
    EXPECT_NEAR(s->radius, r, 1e-6 * r);
  }
}

TEST(SphereFromPoints, ThesisFormulaLiterallyAndTheDeterminantEquation) {
  // Near the origin the literal formula (raw coordinates) is well conditioned: same result.
  const Eigen::Vector3d c(0.1, -0.2, 0.3);
  const double r = 0.25;
  const Eigen::Vector3d p[4] = {c + r * Eigen::Vector3d(1, 0, 0), c + r * Eigen::Vector3d(0, 1, 0),
                                c + r * Eigen::Vector3d(0, 0, -1),
                                c + r * Eigen::Vector3d(0.6, -0.8, 0).normalized()};
  const Sphere lit = sphereThesisLiteral(p);
  const auto s = sphereFromPoints(p[0], p[1], p[2], p[3]);
  ASSERT_TRUE(s);
  EXPECT_LT((lit.center - c).norm(), 1e-12);
  EXPECT_NEAR(lit.radius, r, 1e-12) << "r = sqrt(c^T c - |M15|/|M11|)";
  EXPECT_LT((s->center - lit.center).norm(), 1e-12);
  EXPECT_NEAR(s->radius, lit.radius, 1e-12);
  // |M| = 0 on the sphere and only there.
  EXPECT_NEAR(detM(c + r * Eigen::Vector3d(0, 0.6, 0.8), p), 0.0, 1e-12);
  EXPECT_GT(std::abs(detM(c + 1.1 * r * Eigen::Vector3d(0, 0.6, 0.8), p)), 1e-5);
}

TEST(SphereFromPoints, CoplanarOrRepeatedPointsHaveNoSolution) {
  EXPECT_FALSE(sphereFromPoints({0, 0, 1}, {1, 0, 1}, {0, 1, 1}, {1, 1, 1}));  // |M11| = 0
  EXPECT_FALSE(sphereFromPoints({0, 0, 0}, {0, 0, 0}, {0, 1, 0}, {0, 0, 1}));
  EXPECT_FALSE(sphereFromPoints({0, 0, 0}, {0, 0, 0}, {0, 0, 0}, {0, 0, 0}));
  EXPECT_FALSE(sphereFromPoints({0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}));
}

TEST(CircleFromPoints, MatchesClosedFormAndFixesTheThesisSign) {
  // (2, 1), (1, 2), (0, 1) lie on the unit circle about (1, 1); the printed y_c gives (1, -1).
  const auto c = circleFromPoints({2, 1}, {1, 2}, {0, 1});
  ASSERT_TRUE(c);
  EXPECT_LT((c->center - Eigen::Vector2d(1, 1)).norm(), 1e-12);
  EXPECT_NEAR(c->radius, 1.0, 1e-12);

  Rng rng(22);
  for (int t = 0; t < 500; ++t) {
    const Eigen::Vector2d center(rng.uniform(-3, 3), rng.uniform(-3, 3));
    const double r = rng.uniform(0.01, 1.0);
    Eigen::Vector2d q[3];
    for (auto& qi : q) {
      const double a = rng.uniform(0, 2 * M_PI);
      qi = center + r * Eigen::Vector2d(std::cos(a), std::sin(a));
    }
    // Reference: intersection of two perpendicular bisectors.
    Eigen::Matrix2d A;
    A << 2 * (q[1] - q[0]).transpose(), 2 * (q[2] - q[0]).transpose();
    const Eigen::Vector2d b(q[1].squaredNorm() - q[0].squaredNorm(), q[2].squaredNorm() - q[0].squaredNorm());
    if (std::abs(A.determinant()) < 1e-3 * r * r) continue;  // nearly collinear draw
    const Eigen::Vector2d ref = A.partialPivLu().solve(b);
    const auto fit = circleFromPoints(q[0], q[1], q[2]);
    ASSERT_TRUE(fit);
    EXPECT_LT((fit->center - ref).norm(), 1e-8 * r) << t;
    EXPECT_NEAR(fit->radius, r, 1e-8 * r) << t;
  }
  EXPECT_FALSE(circleFromPoints({0, 0}, {1, 1}, {2, 2}));
  EXPECT_FALSE(circleFromPoints({1, 1}, {1, 1}, {2, 3}));
}

TEST(PlaneFromPoints, NormalAndOffset) {
  const auto p = planeFromPoints({1, 0, 0}, {0, 1, 0}, {0, 0, 1});
  ASSERT_TRUE(p);
  EXPECT_LT((p->normal - Eigen::Vector3d(1, 1, 1).normalized()).norm(), 1e-12);
  EXPECT_NEAR(p->d, -1.0 / std::sqrt(3.0), 1e-12);
  EXPECT_NEAR(p->signedDistance({0, 0, 0}), -1.0 / std::sqrt(3.0), 1e-12);
  EXPECT_FALSE(planeFromPoints({0, 0, 0}, {1, 1, 1}, {2, 2, 2}));
  EXPECT_FALSE(planeFromPoints({0, 0, 0}, {0, 0, 0}, {2, 2, 2}));
}

TEST(GreatCircleFromNormals, AxisIsOrthogonalToBoth) {
  const Eigen::Vector3d n1 = Eigen::Vector3d(1, 0.2, 0).normalized();
  const Eigen::Vector3d n2 = Eigen::Vector3d(0, 1, 0.2).normalized();
  const auto g = greatCircleFromNormals(n1, n2);
  ASSERT_TRUE(g);
  EXPECT_NEAR(g->axis.norm(), 1.0, 1e-12);
  EXPECT_NEAR(g->distance(n1), 0.0, 1e-12);
  EXPECT_NEAR(g->distance(n2), 0.0, 1e-12);
  EXPECT_FALSE(greatCircleFromNormals(n1, -n1));
  EXPECT_FALSE(greatCircleFromNormals(n1, (n1 + 0.05 * n2).normalized(), 10.0 * M_PI / 180.0));
}

TEST(LeastSquares, PlaneSphereCircleRecoverTruth) {
  Rng rng(23);
  // Plane: 1 mm noise on a 20 cm patch.
  const Eigen::Vector3d n = testing::randomUnit(rng);
  const Eigen::Vector3d u = n.unitOrthogonal(), v = n.cross(u);
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 2000; ++i) {
    pts.push_back((Eigen::Vector3d(0.1, 0.5, 1.0) + rng.uniform(-0.1, 0.1) * u +
                   rng.uniform(-0.1, 0.1) * v + n * rng.normal(0, 0.001))
                      .cast<float>());
  }
  const auto plane = fitPlaneLeastSquares(pts);
  ASSERT_TRUE(plane);
  EXPECT_LT(axisAngleDeg(plane->normal, n), 0.1);

  // Sphere: a 90 deg cap (what a camera sees of a ball), 1 mm noise.
  const Eigen::Vector3d c(0.3, -0.1, 0.9);
  pts.clear();
  while (pts.size() < 3000) {
    const Eigen::Vector3d d = testing::randomUnit(rng);
    if (d.z() > -std::cos(M_PI / 4)) continue;
    pts.push_back((c + 0.06 * d + testing::noise3(rng, 0.001)).cast<float>());
  }
  const auto sphere = fitSphereLeastSquares(pts);
  ASSERT_TRUE(sphere);
  EXPECT_LT((sphere->center - c).norm(), 0.001);
  EXPECT_NEAR(sphere->radius, 0.06, 0.001);

  // Circle: a half arc, noiseless -> exact.
  std::vector<Eigen::Vector2d> arc;
  for (int i = 0; i < 50; ++i) {
    const double a = M_PI * i / 49;
    arc.emplace_back(1.0 + 0.2 * std::cos(a), -2.0 + 0.2 * std::sin(a));
  }
  const auto circle = fitCircleLeastSquares(arc);
  ASSERT_TRUE(circle);
  EXPECT_LT((circle->center - Eigen::Vector2d(1, -2)).norm(), 1e-9);
  EXPECT_NEAR(circle->radius, 0.2, 1e-9);

  // Degenerate sets.
  const std::vector<Eigen::Vector3f> flat_ring = {{1, 0, 0}, {0, 1, 0}, {-1, 0, 0}, {0, -1, 0}, {0.6f, 0.8f, 0}};
  EXPECT_FALSE(fitSphereLeastSquares(flat_ring)) << "coplanar points: no unique sphere";
  const std::vector<Eigen::Vector3f> line = {{0, 0, 0}, {1, 1, 1}, {2, 2, 2}, {3, 3, 3}};
  EXPECT_FALSE(fitPlaneLeastSquares(line));
  EXPECT_FALSE(fitCircleLeastSquares(std::vector<Eigen::Vector2d>{{0, 0}, {1, 1}, {2, 2}}));
}

TEST(LeastSquares, CylinderConvergesFromAPerturbedStart) {
  Rng rng(24);
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, 0.2, 1.0).normalized();
  const Eigen::Vector3d base(0.1, 0.2, 0.8);
  const Eigen::Vector3d u = axis.unitOrthogonal(), v = axis.cross(u);
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 2000; ++i) {
    const double a = rng.uniform(-M_PI / 2, M_PI / 2);  // half the surface, as a camera sees it
    pts.push_back((base + rng.uniform(0, 0.15) * axis + 0.04 * (std::cos(a) * u + std::sin(a) * v))
                      .cast<float>());
  }
  Cylinder start;
  start.axis = (Eigen::AngleAxisd(8.0 * M_PI / 180.0, u) * axis).normalized();
  start.point = base + 0.006 * v;
  start.radius = 0.05;
  const auto cyl = fitCylinderLeastSquares(pts, start);
  ASSERT_TRUE(cyl);
  EXPECT_LT(axisAngleDeg(cyl->axis, axis), 1e-4);
  EXPECT_NEAR(cyl->radius, 0.04, 1e-6);
  const Eigen::Vector3d w = cyl->point - base;
  EXPECT_LT((w - w.dot(axis) * axis).norm(), 1e-6) << "the returned point lies on the true axis";
  for (const auto& p : pts) EXPECT_NEAR(cyl->signedDistance(p.cast<double>()), 0.0, 1e-6);
}

TEST(LeastSquares, GreatCircleOfCylinderNormals) {
  Rng rng(25);
  const Eigen::Vector3d axis = testing::randomUnit(rng);
  const Eigen::Vector3d u = axis.unitOrthogonal(), v = axis.cross(u);
  std::vector<Eigen::Vector3f> normals;
  for (int i = 0; i < 500; ++i) {
    const double a = rng.uniform(0, M_PI);
    normals.push_back((std::cos(a) * u + std::sin(a) * v).cast<float>());
  }
  const auto g = fitGreatCircleLeastSquares(normals);
  ASSERT_TRUE(g);
  EXPECT_LT(axisAngleDeg(g->axis, axis), 1e-4);
  EXPECT_FALSE(fitGreatCircleLeastSquares(std::vector<Eigen::Vector3f>{{0, 0, 1}, {0, 0, -1}, {0, 0, 1}}));
}

}  // namespace
}  // namespace nudge
