#include "nudge/geometry/normals.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include "geometry/synthetic_scene.hpp"
#include "nudge/core/check.hpp"
#include "nudge/geometry/eigen33.hpp"

namespace nudge {
namespace {

using testing::angleDeg;
using testing::median;

/// Angle errors (deg, signed: 180 would be a flipped normal) of the estimated normals against
/// the rendered truth, and how many pixels with a point got a normal.
struct NormalErrors {
  std::vector<double> deg;
  int points = 0;
};

NormalErrors compare(const testing::Rendered& r, const OrganizedCloud& oc, const NormalResult& nr,
                     int only_shape = -1) {
  NormalErrors e;
  for (std::size_t i = 0; i < oc.cloud.size(); ++i) {
    const Eigen::Vector2i px = oc.cloud.pixels[i];
    const std::size_t cell = static_cast<std::size_t>(px.y()) * r.frame.camera.width + px.x();
    if (only_shape >= 0 && r.shape_id[cell] != only_shape) continue;
    ++e.points;
    if (nr.normals_W[i].squaredNorm() == 0.0f) continue;
    EXPECT_NEAR(nr.normals_W[i].norm(), 1.0f, 1e-4f) << "normals are unit vectors";
    e.deg.push_back(angleDeg(nr.normals_W[i].cast<double>(), r.normal_W[cell]));
  }
  return e;
}

TEST(SmallestEigen3, AgreesWithEigenSolver) {
  Rng rng(3);
  int fast = 0;
  for (int t = 0; t < 2000; ++t) {
    // Covariances of flat, elongated and round neighbourhoods at several scales, including
    // near-isotropic ones that take the trigonometric fallback.
    const Eigen::Matrix3d R = testing::randomRotation(rng);
    const Eigen::Vector3d l(std::pow(10.0, rng.uniform(-8, -3)), std::pow(10.0, rng.uniform(-5, -2)),
                            std::pow(10.0, rng.uniform(-4, -1)));
    const Eigen::Matrix3d C = R * l.asDiagonal() * R.transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> ref(C);
    const Eigen::Vector3d v_ref = ref.eigenvectors().col(0);
    const double gap = (ref.eigenvalues()[1] - ref.eigenvalues()[0]) / ref.eigenvalues()[2];
    fast += gap > 0.1 ? 1 : 0;

    const auto e = detail::smallestEigen3(C);
    ASSERT_TRUE(e.ok);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(e.eigenvalues[k], ref.eigenvalues()[k], 1e-9 * l.maxCoeff());
    if (gap > 1e-3) {
      EXPECT_GT(std::abs(e.v0.dot(v_ref)), 1.0 - 1e-6) << t;
    }
    const auto f = detail::smallestEigen3<float>(C.cast<float>());
    ASSERT_TRUE(f.ok);
    // In float, l0 carries the rounding of det(A) (~1e-7 |A|^3) divided by l1 l2, and l1, l2
    // come from a quadratic that loses half the digits when l1 ~ l2 (they only serve the
    // planarity test); the eigenvector, what normals need, stays accurate (below).
    EXPECT_NEAR(f.eigenvalues[0], ref.eigenvalues()[0], 1e-4 * l.maxCoeff());
    for (int k = 1; k < 3; ++k) EXPECT_NEAR(f.eigenvalues[k], ref.eigenvalues()[k], 1e-3 * l.maxCoeff());
    if (gap > 1e-2) {
      EXPECT_GT(std::abs(f.v0.cast<double>().dot(v_ref)), 1.0 - 1e-6) << t;  // < 0.1 deg
    }
  }
  EXPECT_GT(fast, 100);
  EXPECT_FALSE(detail::smallestEigen3<double>(Eigen::Matrix3d::Zero()).ok);
  EXPECT_FALSE(detail::smallestEigen3<double>(Eigen::Matrix3d::Identity()).ok);
  const Eigen::Vector3d dir = Eigen::Vector3d(1, 2, 3).normalized();
  EXPECT_FALSE(detail::smallestEigen3<double>(dir * dir.transpose()).ok) << "rank 1: a line";
}

TEST(SmallestEigen3Batch, AgreesWithTheScalarSolver) {
  Rng rng(4);
  constexpr int N = 64;
  int solved = 0, deferred = 0, degenerate = 0;
  for (int round = 0; round < 20; ++round) {
    detail::Eigen3Batch<N> batch;
    std::vector<Eigen::Matrix3d> C(N);
    for (int k = 0; k < N; ++k) {
      const Eigen::Matrix3d R = testing::randomRotation(rng);
      Eigen::Vector3d l(std::pow(10.0, rng.uniform(-9, -4)), std::pow(10.0, rng.uniform(-5, -3)),
                        std::pow(10.0, rng.uniform(-4, -3)));
      if (k % 16 == 0) l = Eigen::Vector3d(1e-5, 1.1e-5, 2e-5);  // near-isotropic
      if (k % 16 == 1) l = Eigen::Vector3d(0, 0, 1e-4);          // a line
      if (k % 16 == 2) l.setZero();                                // a point
      C[k] = R * l.asDiagonal() * R.transpose();
      batch.c00[k] = static_cast<float>(C[k](0, 0));
      batch.c01[k] = static_cast<float>(C[k](0, 1));
      batch.c02[k] = static_cast<float>(C[k](0, 2));
      batch.c11[k] = static_cast<float>(C[k](1, 1));
      batch.c12[k] = static_cast<float>(C[k](1, 2));
      batch.c22[k] = static_cast<float>(C[k](2, 2));
    }
    detail::smallestEigen3Batch(batch);
    for (int k = 0; k < N; ++k) {
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> ref(C[k]);
      const Eigen::Vector3d l = ref.eigenvalues();
      if (batch.status[k] == 2.0f) {
        ++degenerate;
        EXPECT_LE(l[1], 1e-5 * l[2] + 1e-30) << "only lines and points are degenerate";
        continue;
      }
      if (batch.status[k] == 1.0f) {
        ++deferred;
        EXPECT_GT(l[0], 0.05 * l[1]) << "only non-flat neighbourhoods are deferred";
        continue;
      }
      ++solved;
      const Eigen::Vector3d n(batch.nx[k], batch.ny[k], batch.nz[k]);
      EXPECT_NEAR(n.norm(), 1.0, 1e-5);
      EXPECT_GT(std::abs(n.dot(ref.eigenvectors().col(0))), std::cos(1e-3)) << "within 0.06 deg";
      EXPECT_NEAR(batch.variation[k], l[0] / l.sum(), 1e-3);
    }
  }
  EXPECT_GT(solved, 700);  // the random l0 and l1 ranges overlap: some are not flat
  EXPECT_GE(deferred, 20);
  EXPECT_GE(degenerate, 40);
}

class OrganizedNormals : public ::testing::Test {
 protected:
  CameraModel camera_;  // 640 x 480, f = 525
};

TEST_F(OrganizedNormals, TiltedPlaneWithNoise) {
  Rng rng(5);
  // A plane through (0, 0, 1) tilted 35 deg, seen by a camera at the origin looking along +z.
  const Eigen::Vector3d n = Eigen::AngleAxisd(35.0 * M_PI / 180.0, Eigen::Vector3d::UnitX()) *
                            Eigen::Vector3d(0, 0, -1);
  const auto r = testing::render({testing::Shape::plane(n, -n.dot(Eigen::Vector3d(0, 0, 1)))},
                                 camera_, Eigen::Isometry3d::Identity(), 0.001, rng);
  const OrganizedCloud oc = makeOrganizedCloud(r.frame);
  const NormalResult nr = estimateOrganizedNormals(oc);
  const NormalErrors e = compare(r, oc, nr);
  ASSERT_GT(e.points, 250000);
  EXPECT_GT(static_cast<double>(e.deg.size()) / e.points, 0.95) << "normals for nearly all points";
  EXPECT_EQ(nr.num_valid, static_cast<int>(e.deg.size()));
  const double med = median(e.deg);
  EXPECT_LT(med, 2.0);
  EXPECT_LT(*std::max_element(e.deg.begin(), e.deg.end()), 90.0) << "all face the camera";
  std::cout << "tilted plane, 1 mm noise: median error " << med << " deg\n";
}

TEST_F(OrganizedNormals, SphereWithNoise) {
  Rng rng(6);
  const Eigen::Vector3d c(0.05, -0.03, 0.8);
  const auto r = testing::render({testing::Shape::sphere(c, 0.1)}, camera_,
                                 testing::lookAt({0, 0, 0}, {0, 0, 1}, {0, -1, 0}), 0.001, rng);
  const OrganizedCloud oc = makeOrganizedCloud(r.frame);
  const NormalResult nr = estimateOrganizedNormals(oc);
  const NormalErrors e = compare(r, oc, nr);
  ASSERT_GT(e.points, 12000);  // pi (525 * 0.1 / 0.8)^2 = 13 500 pixels
  // The silhouette is a border (empty background, grazing depth jumps): a ~3 px rim of the
  // 66 px disc, ~10 % of it, gets no normal.
  EXPECT_GT(static_cast<double>(e.deg.size()) / e.points, 0.85);
  const double med = median(e.deg);
  EXPECT_LT(med, 2.0);
  std::cout << "sphere r = 0.1 m at 0.8 m, 1 mm noise: median error " << med << " deg\n";
  // Curvature of a sphere is positive, of a plane ~0.
  double mean_curv = 0;
  for (const float k : nr.curvature) mean_curv += k;
  EXPECT_GT(mean_curv / nr.num_valid, 1e-4);
}

TEST_F(OrganizedNormals, WindowsDoNotStraddleDepthDiscontinuities) {
  Rng rng(7);
  // Two fronto-parallel surfaces 15 cm apart in depth: a box face in front of a wall.
  const std::vector<testing::Shape> shapes = {
      testing::Shape::plane({0, 0, -1}, 1.0),                      // wall at z = 1
      testing::Shape::box({-0.1, -0.1, 0.85}, {0.1, 0.1, 0.9})};  // face at z = 0.85
  const auto r = testing::render(shapes, camera_, Eigen::Isometry3d::Identity(), 0.0005, rng);
  const OrganizedCloud oc = makeOrganizedCloud(r.frame);
  const NormalResult nr = estimateOrganizedNormals(oc);
  const NormalErrors e = compare(r, oc, nr);
  EXPECT_GT(static_cast<double>(e.deg.size()) / e.points, 0.9);
  EXPECT_LT(median(e.deg), 1.0);
  // Mixing both surfaces in a window would tilt normals near the edge by tens of degrees.
  EXPECT_LT(*std::max_element(e.deg.begin(), e.deg.end()), 10.0);

  // Without the check (a huge tolerated slope), normals along the edge are visibly wrong.
  OrganizedNormalConfig lax;
  lax.max_depth_slope = 1000.0;
  lax.depth_noise_m_at_1m = 1.0;
  const NormalErrors bad = compare(r, oc, estimateOrganizedNormals(oc, lax));
  EXPECT_GT(*std::max_element(bad.deg.begin(), bad.deg.end()), 30.0);
}

TEST_F(OrganizedNormals, StrideAndCameraPose) {
  Rng rng(8);
  // A table plane z = 0 seen obliquely from a head camera; normals are +z.
  const Eigen::Isometry3d X_WC = testing::lookAt({-0.7, 0.0, 0.8}, {0.2, 0.0, 0.0});
  const auto r = testing::render({testing::Shape::plane({0, 0, 1}, 0.0)}, camera_, X_WC, 0.001, rng);
  CloudConfig cc;
  cc.pixel_stride = 2;
  const OrganizedCloud oc = makeOrganizedCloud(r.frame, cc);
  const NormalResult nr = estimateOrganizedNormals(oc);
  const NormalErrors e = compare(r, oc, nr);
  EXPECT_GT(static_cast<double>(e.deg.size()) / e.points, 0.95);
  EXPECT_LT(median(e.deg), 2.0);
}

TEST_F(OrganizedNormals, InvalidConfigThrows) {
  OrganizedCloud oc;
  OrganizedNormalConfig c;
  c.radius_m = 0.0;
  EXPECT_THROW(estimateOrganizedNormals(oc, c), Error);
  c = OrganizedNormalConfig{};
  c.min_half_window = 20;
  EXPECT_THROW(estimateOrganizedNormals(oc, c), Error);
  EXPECT_EQ(estimateOrganizedNormals(oc).num_valid, 0) << "an empty cloud is fine";
}

TEST(KnnNormals, HemisphereOrientedTowardsViewpoint) {
  Rng rng(9);
  const Eigen::Vector3d c(0.2, 0.1, 1.0);
  const Eigen::Vector3d view(0, 0, 0);
  // 8000 points on the visible half of an r = 8 cm sphere: ~2.2 mm spacing.
  PointCloud clean, cloud;
  std::vector<Eigen::Vector3d> truth;
  while (cloud.size() < 8000) {
    const Eigen::Vector3d d = testing::randomUnit(rng);
    if (d.dot(view - c) <= 0) continue;  // the visible half
    clean.push_back((c + 0.08 * d).cast<float>());
    cloud.push_back((c + 0.08 * d + testing::noise3(rng, 0.001)).cast<float>());
    truth.push_back(d);
  }
  KnnNormalConfig config;
  config.viewpoint_W = view;
  auto median_error = [&](const PointCloud& pc) {
    const NormalResult nr = estimateKnnNormals(pc, config);
    EXPECT_EQ(nr.num_valid, static_cast<int>(pc.size()));
    std::vector<double> err;
    for (std::size_t i = 0; i < pc.size(); ++i) err.push_back(angleDeg(nr.normals_W[i].cast<double>(), truth[i]));
    return median(err);
  };
  // Noiseless: only the curvature within ~5 mm neighbourhoods remains. With 1 mm noise (half
  // the spacing) the expected PCA tilt is ~1 mm / (3.5 mm * sqrt(20)) = 3.7 deg per axis.
  const double med_clean = median_error(clean);
  const double med = median_error(cloud);
  EXPECT_LT(med_clean, 0.5);
  EXPECT_LT(med, 8.0);
  std::cout << "k-NN normals, hemisphere r = 8 cm: median error " << med_clean << " deg noiseless, "
            << med << " deg with 1 mm noise\n";

  // Thread count does not change the result.
  config.num_threads = 1;
  const NormalResult one = estimateKnnNormals(cloud, config);
  config.num_threads = 3;
  const NormalResult three = estimateKnnNormals(cloud, config);
  EXPECT_EQ(one.normals_W, three.normals_W);
}

TEST(KnnNormals, DegenerateNeighbourhoodsGetNoNormal) {
  PointCloud line;
  for (int i = 0; i < 30; ++i) line.push_back(Eigen::Vector3f(0.01f * i, 0, 0));
  const NormalResult nr = estimateKnnNormals(line);
  EXPECT_EQ(nr.num_valid, 0);
  for (const auto& n : nr.normals_W) EXPECT_EQ(n, Eigen::Vector3f::Zero());

  KnnNormalConfig far;
  far.max_radius_m = 0.001;  // no neighbours within 1 mm
  PointCloud sparse;
  for (int i = 0; i < 10; ++i) sparse.push_back(Eigen::Vector3f(0.1f * i, 0.05f * (i % 3), 0));
  EXPECT_EQ(estimateKnnNormals(sparse, far).num_valid, 0);

  KnnNormalConfig bad;
  bad.k = 2;
  EXPECT_THROW(estimateKnnNormals(line, bad), Error);
}

}  // namespace
}  // namespace nudge
