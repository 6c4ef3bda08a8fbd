#include "nudge/shape/support_planes.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "nudge/core/check.hpp"

namespace nudge {
namespace {

const Eigen::Vector3d kGravity(0.0, 0.0, -9.81);

/// Points on the horizontal square [x0, x1] x [y0, y1] at height z, 5 mm apart.
void addSquare(std::vector<Eigen::Vector3f>& out, double x0, double x1, double y0, double y1, double z) {
  for (double x = x0; x <= x1 + 1e-9; x += 0.005)
    for (double y = y0; y <= y1 + 1e-9; y += 0.005)
      out.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
}

/// The seen side of an upright cylinder of radius r about (cx, cy) from z0 to z1: the half facing
/// -x (the camera's side) and its top.
std::vector<Eigen::Vector3f> cylinderSeen(double cx, double cy, double r, double z0, double z1) {
  std::vector<Eigen::Vector3f> out;
  for (double z = z0; z <= z1 + 1e-9; z += 0.005)
    for (int k = 0; k <= 36; ++k) {
      const double a = M_PI / 2 + M_PI * k / 36.0;  // the -x half
      out.emplace_back(static_cast<float>(cx + r * std::cos(a)), static_cast<float>(cy + r * std::sin(a)),
                       static_cast<float>(z));
    }
  for (double x = -r; x <= r; x += 0.005)
    for (double y = -r; y <= r; y += 0.005)
      if (x * x + y * y <= r * r)
        out.emplace_back(static_cast<float>(cx + x), static_cast<float>(cy + y), static_cast<float>(z1));
  return out;
}

Plane horizontal(double z) { return Plane{Eigen::Vector3d::UnitZ(), -z}; }

/// A plane through (0.5, 0, z) tilted by `deg` about the y axis.
Plane tilted(double z, double deg) {
  const double a = deg * M_PI / 180.0;
  const Eigen::Vector3d n(std::sin(a), 0.0, std::cos(a));
  return Plane{n, -n.dot(Eigen::Vector3d(0.5, 0.0, z))};
}

TEST(SupportPlanes, FindsTheTableUnderAnObjectAndRatesItBest) {
  // A 4-cm can standing on a table at z = 0.75, with a box top at 0.80 beside it (its faces are
  // not in the scene: only the top is seen), seen from the camera side.
  std::vector<Eigen::Vector3f> scene;
  addSquare(scene, 0.30, 0.70, -0.20, 0.20, 0.75);
  const std::vector<Eigen::Vector3f> can = cylinderSeen(0.5, 0.0, 0.02, 0.755, 0.85);
  scene.insert(scene.end(), can.begin(), can.end());
  const SupportPlaneResult r = findSupportPlanes(can, scene, kGravity);
  ASSERT_FALSE(r.planes.empty()) << r.message;
  const SupportPlane& best = r.planes.front();
  EXPECT_NEAR(best.tilt_deg, 0.0, 0.5);
  EXPECT_NEAR(best.plane.normal.z(), 1.0, 1e-3);
  EXPECT_NEAR(best.plane.signedDistance({0.5, 0.0, 0.75}), 0.0, 0.002);
  EXPECT_NEAR(best.gap_m, 0.005, 0.003);  // the seen points start 5 mm above the table
  EXPECT_EQ(best.below_fraction, 0.0);
  EXPECT_NEAR(r.object_radius_m, std::hypot(0.02, 0.05), 0.01);  // centroid to the far corner
}

TEST(SupportPlanes, EmptyNeighbourhoodSaysWhy) {
  const std::vector<Eigen::Vector3f> can = cylinderSeen(0.5, 0.0, 0.02, 0.755, 0.85);
  const SupportPlaneResult r = findSupportPlanes(can, can, kGravity);  // only the object itself
  EXPECT_TRUE(r.planes.empty());
  EXPECT_NE(r.message.find("neighbourhood"), std::string::npos) << r.message;
}

TEST(SupportPlanes, RatingOfOneGivenPlaneInClosedForm) {
  // 20 points at z = 0, 1, ..., 19 cm; the plane z = 10 cm given unnormalized with its normal
  // down (-2 z + 0.2 = 0). Turned up and normalized; the 10 points more than 6 mm under it
  // (below_tolerance_m) are half the object; the 3 % quantile lies below it, so no gap.
  std::vector<Eigen::Vector3f> column;
  for (int i = 0; i < 20; ++i) column.emplace_back(0.0f, 0.0f, 0.01f * static_cast<float>(i));
  const SupportPlaneConfig config;
  SupportPlane s = rateSupportPlane(Plane{Eigen::Vector3d(0, 0, -2), 0.2}, column, kGravity, config);
  EXPECT_NEAR((s.plane.normal - Eigen::Vector3d::UnitZ()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(s.plane.d, -0.1, 1e-12);
  EXPECT_NEAR(s.tilt_deg, 0.0, 1e-9);
  EXPECT_NEAR(s.below_fraction, 0.5, 1e-12);
  EXPECT_NEAR(s.gap_m, 0.0, 1e-12);
  EXPECT_NEAR(s.rating, config.below_weight * 0.5, 1e-9);
  EXPECT_EQ(s.num_inliers, 0);
  // 5 cm under the column, tilted 10 deg about y: the tilt and the gap of the lowest point (at
  // the origin, on the plane's axis) enter the rating.
  const double a = 10.0 * M_PI / 180.0;
  s = rateSupportPlane(Plane{Eigen::Vector3d(std::sin(a), 0, std::cos(a)), 0.05}, column, kGravity, config);
  EXPECT_NEAR(s.tilt_deg, 10.0, 1e-9);
  EXPECT_NEAR(s.below_fraction, 0.0, 1e-12);
  EXPECT_NEAR(s.gap_m, 0.05, 1e-6);
  EXPECT_NEAR(s.rating, config.tilt_weight_per_rad * a + config.gap_weight_per_m * 0.05, 1e-6);
  EXPECT_THROW(rateSupportPlane(Plane{Eigen::Vector3d::Zero(), 0.0}, column, kGravity), Error);
  EXPECT_THROW(rateSupportPlane(Plane{Eigen::Vector3d::UnitZ(), 0.0}, {}, kGravity), Error);
}

TEST(StandingSurface, TheTableNotTheBoxTopBesideTheObjectNorTheFloor) {
  const std::vector<Eigen::Vector3f> can = cylinderSeen(0.5, 0.0, 0.03, 0.76, 0.86);
  // The box top (0.80) is under the can's top but the can reaches 4 cm below it.
  const std::vector<Plane> candidates = {horizontal(0.0), horizontal(0.80), horizontal(0.75)};
  EXPECT_EQ(standingSurface(candidates, can, kGravity), 2);
}

TEST(StandingSurface, TheBoxTheObjectLiesOn) {
  const std::vector<Eigen::Vector3f> can = cylinderSeen(0.5, 0.0, 0.03, 0.81, 0.91);
  const std::vector<Plane> candidates = {horizontal(0.75), horizontal(0.80), horizontal(0.0)};
  EXPECT_EQ(standingSurface(candidates, can, kGravity), 1);
}

TEST(StandingSurface, TiltedFacesAndPlanesThroughTheObjectAreNoSurface) {
  const std::vector<Eigen::Vector3f> can = cylinderSeen(0.5, 0.0, 0.03, 0.76, 0.86);
  // 10 deg: a neighbour's face (even under the can's centre); 0.78: cuts the can.
  EXPECT_EQ(standingSurface({tilted(0.755, 10.0), horizontal(0.78)}, can, kGravity), -1);
  // 4 deg under the can qualifies; a normal pointing down is flipped, not rejected.
  EXPECT_EQ(standingSurface({tilted(0.70, 10.0), tilted(0.75, 4.0)}, can, kGravity), 1);
  const Plane down{-Eigen::Vector3d::UnitZ(), 0.75};
  EXPECT_EQ(standingSurface({horizontal(0.70), down}, can, kGravity), 1);
  // Within the tolerance (1 cm) the plane through the can's bottom still counts as under it.
  EXPECT_EQ(standingSurface({horizontal(0.765)}, can, kGravity), 0);
  // A degenerate plane is skipped.
  EXPECT_EQ(standingSurface({Plane{Eigen::Vector3d::Zero(), 0.0}, horizontal(0.75)}, can, kGravity), 1);
  EXPECT_EQ(standingSurface({}, can, kGravity), -1);
}

TEST(StandingSurface, ShareOfPointsUnderThePlaneDecides) {
  // 100 points: 6 lie 2 cm under z = 0.75 (spill onto a lower surface), the rest above.
  std::vector<Eigen::Vector3f> object;
  for (int i = 0; i < 94; ++i) object.emplace_back(0.5f, 0.0f, 0.76f + 0.001f * static_cast<float>(i));
  for (int i = 0; i < 6; ++i) object.emplace_back(0.5f, 0.0f, 0.73f);
  EXPECT_EQ(standingSurface({horizontal(0.75)}, object, kGravity), -1);  // 6 % > 5 %
  StandingSurfaceConfig c;
  c.max_below_fraction = 0.07;
  EXPECT_EQ(standingSurface({horizontal(0.75)}, object, kGravity, c), 0);
}

TEST(StandingSurface, InvalidInputThrows) {
  const std::vector<Eigen::Vector3f> can = cylinderSeen(0.5, 0.0, 0.03, 0.76, 0.86);
  EXPECT_THROW(standingSurface({horizontal(0.75)}, {}, kGravity), Error);
  EXPECT_THROW(standingSurface({horizontal(0.75)}, can, Eigen::Vector3d::Zero()), Error);
  StandingSurfaceConfig c;
  c.max_below_fraction = 1.0;
  EXPECT_NE(c.validate().find("max_below_fraction"), std::string::npos);
  EXPECT_THROW(standingSurface({horizontal(0.75)}, can, kGravity, c), Error);
  c = StandingSurfaceConfig{};
  c.max_tilt_deg = -1.0;
  EXPECT_NE(c.validate().find("max_tilt_deg"), std::string::npos);
  EXPECT_EQ(StandingSurfaceConfig{}.validate(), "");
}

}  // namespace
}  // namespace nudge
