#include "nudge/shape/support_planes.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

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
  // The inliers on the table (its points away from the can's foot: all but a few).
  EXPECT_LE(best.inliers_W.size(), static_cast<std::size_t>(best.num_inliers));
  EXPECT_GE(best.inliers_W.size(), static_cast<std::size_t>(0.9 * best.num_inliers));
  for (const Eigen::Vector3f& p : best.inliers_W)
    EXPECT_LT(std::abs(best.plane.signedDistance(p.cast<double>())), 0.006);
}

TEST(DistanceOutsideSurface, ZeroInsideTheHullTheDistanceToItsEdgeOutside) {
  // A 10 x 10 cm box top at z = 0.80 from x = 0.40 to 0.50.
  std::vector<Eigen::Vector3f> top;
  addSquare(top, 0.40, 0.50, -0.05, 0.05, 0.80);
  const Plane plane = horizontal(0.80);
  // Above its middle (the height above it does not matter): inside.
  EXPECT_EQ(distanceOutsideSurface(plane, top, {0.45, 0.0, 0.90}, 0.10), 0.0);
  // 5 cm beyond its edge at x = 0.50, its points within 10 cm seen: 5 cm outside.
  EXPECT_NEAR(distanceOutsideSurface(plane, top, {0.55, 0.0, 0.90}, 0.10), 0.05, 1e-5);
  // Beside its corner: the distance to the corner.
  EXPECT_NEAR(distanceOutsideSurface(plane, top, {0.53, 0.09, 0.80}, 0.10), 0.05, 1e-5);
  // Only the points within the radius count: none within 4 cm of x = 0.55.
  EXPECT_EQ(distanceOutsideSurface(plane, top, {0.55, 0.0, 0.90}, 0.04),
            std::numeric_limits<double>::infinity());
  // Within 5.5 cm: only the edge's strip, a thin hull the point is still 5 cm outside of.
  EXPECT_NEAR(distanceOutsideSurface(plane, top, {0.55, 0.0, 0.90}, 0.0551), 0.05, 1e-5);
  // A plane given with its normal down and unnormalized is the same plane.
  EXPECT_NEAR(distanceOutsideSurface(Plane{Eigen::Vector3d(0, 0, -2), 1.6}, top, {0.55, 0.0, 0.9}, 0.1),
              0.05, 1e-5);
  // Fewer than three points, or a line of them, bound no area.
  const std::vector<Eigen::Vector3f> two = {top[0], top[1]};
  EXPECT_EQ(distanceOutsideSurface(plane, two, {0.45, 0.0, 0.8}, 1.0), std::numeric_limits<double>::infinity());
  std::vector<Eigen::Vector3f> line;
  for (int i = 0; i < 10; ++i) line.emplace_back(0.40f + 0.01f * static_cast<float>(i), 0.0f, 0.80f);
  EXPECT_EQ(distanceOutsideSurface(plane, line, {0.45, 0.0, 0.8}, 1.0), std::numeric_limits<double>::infinity());
  EXPECT_THROW(distanceOutsideSurface(Plane{Eigen::Vector3d::Zero(), 0.0}, top, {0.45, 0, 0.8}, 0.1), Error);
  EXPECT_THROW(distanceOutsideSurface(plane, top, {NAN, 0, 0.8}, 0.1), Error);
  EXPECT_THROW(distanceOutsideSurface(plane, top, {0.45, 0, 0.8}, -0.1), Error);
}

TEST(DistanceOutsideSurface, TellsTheTableUnderAnAppleFromTheBoxTopBesideIt) {
  // YCB heap 4: an apple (a 3.7-cm sphere, its camera side seen) on the table at z = 0.75, a box
  // lying beside it with its top at 0.78, 1 cm from the apple. Both are level planes under the
  // apple's centroid; only the table is seen around its base.
  const Eigen::Vector3d apple(0.47, 0.0, 0.787);
  const double r = 0.037;
  // Its lower part is hidden by neighbours in front: seen from 20 deg below its equator up.
  std::vector<Eigen::Vector3f> seen;
  for (double el = -20.0; el <= 90.0; el += 5.0)
    for (double az = 90.0; az <= 270.0; az += 5.0) {
      const double e = el * M_PI / 180.0, a = az * M_PI / 180.0;
      seen.push_back((apple + r * Eigen::Vector3d(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a),
                                                  std::sin(e)))
                         .cast<float>());
    }
  std::vector<Eigen::Vector3f> scene, table;
  addSquare(table, 0.25, 0.75, -0.25, 0.25, 0.75);
  for (const Eigen::Vector3f& p : table) {
    const bool under_box = p.x() >= 0.515f && p.x() <= 0.605f && std::abs(p.y()) <= 0.045f;
    const bool under_apple = std::hypot(p.x() - 0.47f, p.y()) < 0.03f;
    const bool behind_apple = p.x() > 0.47f && std::abs(p.y()) < 0.03f;  // hidden from the camera
    if (!under_box && !under_apple && !behind_apple) scene.push_back(p);
  }
  addSquare(scene, 0.517, 0.607, -0.045, 0.045, 0.78);
  scene.insert(scene.end(), seen.begin(), seen.end());
  const SupportPlaneResult planes = findSupportPlanes(seen, scene, kGravity);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3f& p : seen) centroid += p.cast<double>();
  centroid /= static_cast<double>(seen.size());
  int table_found = 0, box_found = 0;
  for (const SupportPlane& s : planes.planes) {
    const double height = -s.plane.d / s.plane.normal.z();
    const double outside = distanceOutsideSurface(s.plane, s.inliers_W, centroid, r + 0.02);
    if (std::abs(height - 0.75) < 0.003) {
      ++table_found;
      EXPECT_LT(outside, 0.005);
    } else if (std::abs(height - 0.78) < 0.003) {
      ++box_found;
      EXPECT_GT(outside, 0.03);  // the apple's centre is 4.7 cm from the box's edge
    }
  }
  EXPECT_EQ(table_found, 1);
  EXPECT_EQ(box_found, 1);
  // Both are under the apple for standingSurface alone, which takes the higher box top.
  std::vector<Plane> both;
  for (const SupportPlane& s : planes.planes) both.push_back(s.plane);
  const int k = standingSurface(both, seen, kGravity);
  ASSERT_GE(k, 0);
  EXPECT_NEAR(-both[static_cast<std::size_t>(k)].d / both[static_cast<std::size_t>(k)].normal.z(), 0.78, 0.003);
}

TEST(DistanceOutsideSurface, TheObjectsOwnUnsegmentedSideIsNoSurfaceUnderIt) {
  // YCB heap 15: an orange (a 3.65-cm sphere) on the table at z = 0.75 with a lying gelatin
  // box's top 3.3 cm above the table beside it. The segmentation confirmed only the sphere's
  // camera side above 15 deg of elevation; the rest of its camera side, down to 40 deg below
  // the equator, is in the scene. The box top's plane slices that rest in a ring round the
  // sphere's centre, which surrounds the centroid like a surface under it -- unless the plane's
  // surface keeps only points whose own normal lies along it.
  const Eigen::Vector3d orange(0.39, -0.017, 0.7865);
  const double r = 0.0365;
  std::vector<Eigen::Vector3f> confirmed, rest;
  for (double el = -40.0; el <= 90.0; el += 4.0)
    for (double az = 90.0; az <= 270.0; az += 4.0) {
      const double e = el * M_PI / 180.0, a = az * M_PI / 180.0;
      const Eigen::Vector3f p =
          (orange + r * Eigen::Vector3d(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e)))
              .cast<float>();
      (el >= 15.0 ? confirmed : rest).push_back(p);
    }
  std::vector<Eigen::Vector3f> scene, table;
  addSquare(table, 0.20, 0.60, -0.25, 0.20, 0.75);
  for (const Eigen::Vector3f& p : table) {
    const bool under_box = p.x() >= 0.35f && p.x() <= 0.44f && p.y() >= 0.030f && p.y() <= 0.103f;
    const bool hidden = std::hypot(p.x() - 0.39f, p.y() + 0.017f) < 0.05f || (p.x() > 0.39f && std::abs(p.y() + 0.017f) < 0.04f);
    if (!under_box && !hidden) scene.push_back(p);
  }
  const double box_top = 0.783;
  addSquare(scene, 0.35, 0.44, 0.030, 0.103, box_top);
  scene.insert(scene.end(), rest.begin(), rest.end());
  scene.insert(scene.end(), confirmed.begin(), confirmed.end());
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double radius = 0.0;
  for (const Eigen::Vector3f& p : confirmed) centroid += p.cast<double>();
  centroid /= static_cast<double>(confirmed.size());
  for (const Eigen::Vector3f& p : confirmed) radius = std::max(radius, (p.cast<double>() - centroid).head<2>().norm());

  const auto outsideAt = [&](const SupportPlaneConfig& config, double height) {
    const SupportPlaneResult planes = findSupportPlanes(confirmed, scene, kGravity, config);
    for (const SupportPlane& s : planes.planes)
      if (std::abs(-s.plane.d / s.plane.normal.z() - height) < 0.003)
        return distanceOutsideSurface(s.plane, s.inliers_W, centroid, radius + 0.02);
    ADD_FAILURE() << "no plane at " << height;
    return -1.0;
  };
  const SupportPlaneConfig surfaces;  // default: inliers along the plane only
  EXPECT_LT(outsideAt(surfaces, 0.75), 0.005);
  EXPECT_GT(outsideAt(surfaces, box_top), 0.015);  // the pipeline's standing_max_outside_m
  // Every inlier taken as surface: the ring passes for a surface under the orange.
  SupportPlaneConfig every_inlier;
  every_inlier.surface_max_normal_angle_deg = 90.0;
  EXPECT_LE(outsideAt(every_inlier, box_top), 0.015);
  every_inlier.surface_max_normal_angle_deg = 91.0;
  EXPECT_NE(every_inlier.validate().find("surface_max_normal_angle_deg"), std::string::npos);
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

// A lying bottle seen from above: its points lie 0.79-0.816 m, on the table at 0.75. A plane at
// 0.80 (a face of its own, or a neighbour's level with its top) has no point more than 1 cm
// under it, but the seen centroid only 3 mm above: it runs through the object, the table is
// what it stands on.
TEST(StandingSurface, APlaneJustUnderTheSeenCentroidRunsThroughTheObject) {
  std::vector<Eigen::Vector3f> top;
  for (int i = 0; i <= 26; ++i)
    for (int j = 0; j < 10; ++j)
      top.emplace_back(0.5f + 0.01f * static_cast<float>(j), 0.0f, 0.79f + 0.001f * static_cast<float>(i));
  const std::vector<Plane> candidates = {horizontal(0.75), horizontal(0.80)};
  EXPECT_EQ(standingSurface(candidates, top, kGravity), 0);
  StandingSurfaceConfig old;  // the centroid merely above the plane
  old.min_center_height_m = 0.0;
  EXPECT_EQ(standingSurface(candidates, top, kGravity, old), 1);
  old.min_center_height_m = -0.01;
  EXPECT_NE(old.validate().find("min_center_height_m"), std::string::npos);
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
