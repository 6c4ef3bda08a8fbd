#include "nudge/geometry/rigid_fit.hpp"

#include <gtest/gtest.h>

#include <vector>

#include "geometry/synthetic_scene.hpp"
#include "nudge/core/check.hpp"
#include "nudge/core/pose.hpp"

namespace nudge {
namespace {

Eigen::Isometry3d randomPose(Rng& rng) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = testing::randomRotation(rng);
  X.translation() = testing::uniformInBox(rng, {-1, -1, -1}, {1, 1, 1});
  return X;
}

std::vector<Eigen::Vector3d> randomObject(Rng& rng, int n, double size) {
  std::vector<Eigen::Vector3d> pts;
  const Eigen::Vector3d h = Eigen::Vector3d::Constant(size / 2);
  for (int i = 0; i < n; ++i) pts.push_back(testing::uniformInBox(rng, -h, h) + Eigen::Vector3d(0.2, 0.1, 0.9));
  return pts;
}

double rotationErrorDeg(const Eigen::Isometry3d& A, const Eigen::Isometry3d& B) {
  return rotationAngleDeg(A.linear().transpose() * B.linear());
}

TEST(RigidFit, ExactFromNoiselessPointsAndItsInverse) {
  Rng rng(61);
  for (int t = 0; t < 50; ++t) {
    const Eigen::Isometry3d X_AB = randomPose(rng);
    const auto b = randomObject(rng, 3 + t, 0.2);
    std::vector<Eigen::Vector3d> a;
    for (const auto& p : b) a.push_back(X_AB * p);
    const RigidFitResult r = fitRigidTransform(a, b);
    ASSERT_TRUE(r.valid) << r.message;
    // Exact up to rounding (an angle from acos near 1 resolves only ~1e-6 deg, so compare R).
    EXPECT_LT((r.X_AB.linear() - X_AB.linear()).norm(), 1e-10);
    EXPECT_LT((r.X_AB.translation() - X_AB.translation()).norm(), 1e-10);
    EXPECT_LT(r.rms_error_m, 1e-9);
    EXPECT_EQ(r.num_points, 3 + t);
    const RigidFitResult inv = fitRigidTransform(b, a);
    ASSERT_TRUE(inv.valid);
    EXPECT_LT((inv.X_AB.matrix() - X_AB.inverse().matrix()).norm(), 1e-9);
  }
}

TEST(RigidFit, WithinToleranceAtOneMillimetreNoise) {
  Rng rng(62);
  for (int t = 0; t < 20; ++t) {
    const Eigen::Isometry3d X_AB = randomPose(rng);
    const auto b = randomObject(rng, 500, 0.15);  // a 15 cm object, 500 correspondences
    std::vector<Eigen::Vector3d> a;
    for (const auto& p : b) a.push_back(X_AB * p + testing::noise3(rng, 0.001));
    const RigidFitResult r = fitRigidTransform(a, b);
    ASSERT_TRUE(r.valid);
    // Tolerances: 0.2 deg and 1 mm (translation of the object's points, i.e. at its centroid).
    EXPECT_LT(rotationErrorDeg(r.X_AB, X_AB), 0.2);
    const Eigen::Vector3d centroid(0.2, 0.1, 0.9);
    EXPECT_LT((r.X_AB * centroid - X_AB * centroid).norm(), 0.001);
    EXPECT_NEAR(r.rms_error_m, 0.001 * std::sqrt(3.0), 0.0003);
  }
}

TEST(RigidFit, WeightsSelectCorrespondences) {
  Rng rng(63);
  const Eigen::Isometry3d X_AB = randomPose(rng);
  const auto b = randomObject(rng, 60, 0.2);
  std::vector<Eigen::Vector3d> a;
  std::vector<double> w;
  for (std::size_t i = 0; i < b.size(); ++i) {
    const bool outlier = i % 3 == 0;
    a.push_back(outlier ? Eigen::Vector3d(testing::uniformInBox(rng, {-1, -1, -1}, {1, 1, 1})) : Eigen::Vector3d(X_AB * b[i]));
    w.push_back(outlier ? 0.0 : rng.uniform(0.5, 2.0));
  }
  const RigidFitResult r = fitRigidTransform(a, b, w);
  ASSERT_TRUE(r.valid);
  EXPECT_EQ(r.num_points, 40);
  EXPECT_LT((r.X_AB.matrix() - X_AB.matrix()).norm(), 1e-9);
  const RigidFitResult unweighted = fitRigidTransform(a, b);
  EXPECT_GT((unweighted.X_AB.matrix() - X_AB.matrix()).norm(), 1e-3) << "outliers do matter";
}

TEST(RigidFit, CoplanarPointsAreFineAndNoReflectionIsReturned) {
  // Four coplanar points: the SVD has a zero singular value; the result must still be a rotation.
  const std::vector<Eigen::Vector3d> b = {{0, 0, 0}, {0.1, 0, 0}, {0, 0.1, 0}, {0.1, 0.1, 0}};
  const Eigen::Isometry3d X_AB = makePose({0.1, 0.2, 0.3}, 0.3, 0.2, 0.1);
  std::vector<Eigen::Vector3d> a;
  for (const auto& p : b) a.push_back(X_AB * p);
  const RigidFitResult r = fitRigidTransform(a, b);
  ASSERT_TRUE(r.valid);
  EXPECT_NEAR(r.X_AB.linear().determinant(), 1.0, 1e-12);
  EXPECT_LT((r.X_AB.matrix() - X_AB.matrix()).norm(), 1e-9);
}

TEST(RigidFit, DegenerateInputIsReportedInTheResult) {
  const Eigen::Isometry3d X = makePose({0.1, 0, 0}, 0.1, 0, 0);
  auto mapped = [&](const std::vector<Eigen::Vector3d>& b) {
    std::vector<Eigen::Vector3d> a;
    for (const auto& p : b) a.push_back(X * p);
    return a;
  };
  const std::vector<Eigen::Vector3d> two = {{0, 0, 0}, {1, 0, 0}};
  RigidFitResult r = fitRigidTransform(mapped(two), two);
  EXPECT_FALSE(r.valid);
  EXPECT_NE(r.message.find("at least 3"), std::string::npos) << r.message;
  EXPECT_TRUE(r.X_AB.isApprox(Eigen::Isometry3d::Identity()));

  const std::vector<Eigen::Vector3d> line = {{0, 0, 0}, {0.1, 0.1, 0}, {0.2, 0.2, 0}, {0.5, 0.5, 0}};
  r = fitRigidTransform(mapped(line), line);
  EXPECT_FALSE(r.valid);
  EXPECT_NE(r.message.find("collinear"), std::string::npos) << r.message;

  const std::vector<Eigen::Vector3d> same = {{1, 1, 1}, {1, 1, 1}, {1, 1, 1}};
  EXPECT_FALSE(fitRigidTransform(same, same).valid);

  const std::vector<Eigen::Vector3d> tri = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  const std::vector<double> zero = {0, 0, 0};
  EXPECT_FALSE(fitRigidTransform(tri, tri, zero).valid);
  EXPECT_FALSE(fitRigidTransform(std::span<const Eigen::Vector3d>{}, std::span<const Eigen::Vector3d>{}).valid);

  // Usage errors throw.
  EXPECT_THROW(fitRigidTransform(tri, two), Error);
  const std::vector<double> negative = {1, -1, 1};
  EXPECT_THROW(fitRigidTransform(tri, tri, negative), Error);
  const std::vector<double> short_w = {1, 1};
  EXPECT_THROW(fitRigidTransform(tri, tri, short_w), Error);
}

TEST(RigidFit, FloatOverload) {
  Rng rng(64);
  const Eigen::Isometry3d X_AB = randomPose(rng);
  std::vector<Eigen::Vector3f> a, b;
  for (const auto& p : randomObject(rng, 200, 0.2)) {
    b.push_back(p.cast<float>());
    a.push_back((X_AB * p).cast<float>());
  }
  const RigidFitResult r = fitRigidTransform(a, b);
  ASSERT_TRUE(r.valid);
  EXPECT_LT(rotationErrorDeg(r.X_AB, X_AB), 1e-3);
  EXPECT_LT((r.X_AB.translation() - X_AB.translation()).norm(), 1e-5);
}

}  // namespace
}  // namespace nudge
