// Push planning (§3.2.1) against closed-form geometry: hypotheses made of point boxes at known
// places give known start and end points, directions and offsets; the choosing rule and the
// rejection of unusable hypotheses and configurations.

#include "nudge/robot/push_planner.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "nudge/core/check.hpp"

namespace nudge::robot {
namespace {

/// A hypothesis of points on a grid filling the box centre ± half (n³ points, n >= 2).
ObjectHypothesis boxHypothesis(int id, const Eigen::Vector3d& centre, const Eigen::Vector3d& half,
                               int n = 5) {
  ObjectHypothesis h;
  h.id = id;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        const Eigen::Vector3d t = Eigen::Vector3d(i, j, k) / (n - 1) * 2.0 - Eigen::Vector3d::Ones();
        h.points.push_back((centre + t.cwiseProduct(half)).cast<float>());
      }
  updateHypothesisSummary(h);
  return h;
}

// A 6 x 6 x 4 cm box standing on the table (z 0.762–0.802, i.e. its lowest points 1.2 cm above
// the table top at 0.75, as the generator leaves them).
const Eigen::Vector3d kHalf(0.03, 0.03, 0.02);
constexpr double kCentreZ = 0.782;

TEST(PushPlanner, StartsOppositeTheCentralPointAndEndsAPushLengthTowardsIt) {
  PushPlannerConfig config;  // central point (0.50, 0)
  // Object 20 cm to the robot's right of the central point: push along +y.
  const ObjectHypothesis h = boxHypothesis(3, {0.50, -0.20, kCentreZ}, kHalf);
  const PushPlan plan = planPush(h, config);
  ASSERT_TRUE(plan.valid) << plan.reason;
  EXPECT_EQ(plan.hypothesis_id, 3);
  EXPECT_TRUE(plan.direction_W.isApprox(Eigen::Vector3d::UnitY(), 1e-6));  // float points
  // Offset = max radius (half diagonal of the point box) + hand half size + margin.
  const double radius = kHalf.norm();
  EXPECT_NEAR(h.max_radius_m, radius, 1e-6);
  // Hand size: fingers straight down, the palm's x half extent leads; tilted by 0.35 rad the
  // fingertip pad's lower front edge (x 1.3 cm, z 1.4 cm below G) does.
  EXPECT_DOUBLE_EQ(pushHandHalfSizeM(config.hand), 0.032);
  const double hand = 0.013 * std::cos(0.35) + 0.014 * std::sin(0.35);
  EXPECT_NEAR(pushHandHalfSizeM(config.hand, config.push_tilt_rad), hand, 1e-12);
  const double offset = radius + hand + config.safety_margin_m;
  EXPECT_NEAR(plan.offset_m, offset, 1e-6);
  // Push height: 1.5 cm above the lowest point (below the centroid here).
  const double push_z = kCentreZ - kHalf.z() + config.push_height_above_lowest_m;
  EXPECT_NEAR(plan.start_W.x(), 0.50, 1e-6);
  EXPECT_NEAR(plan.start_W.y(), -0.20 - offset, 1e-6);
  EXPECT_NEAR(plan.start_W.z(), push_z, 1e-6);
  EXPECT_TRUE(plan.end_W.isApprox(plan.start_W + config.push_length_m * plan.direction_W, 1e-12));
  EXPECT_NEAR(plan.end_W.y() - plan.start_W.y(), config.push_length_m, 1e-6);
  EXPECT_NEAR((plan.end_W - plan.start_W).norm(), 0.15, 1e-9);
  // Key points above: approach height over the highest point.
  const double above_z = kCentreZ + kHalf.z() + config.approach_height_m;
  EXPECT_NEAR(plan.above_start_W.z(), above_z, 1e-6);
  EXPECT_NEAR(plan.above_end_W.z(), above_z, 1e-6);
  EXPECT_TRUE(plan.above_start_W.head<2>().isApprox(plan.start_W.head<2>()));
  EXPECT_TRUE(plan.above_end_W.head<2>().isApprox(plan.end_W.head<2>()));
  EXPECT_TRUE(plan.X_WG_push.translation().isApprox(plan.start_W));
}

TEST(PushPlanner, DirectionPointsFromTheObjectToTheCentralPoint) {
  PushPlannerConfig config;
  config.central_point_xy_W = {0.55, 0.05};
  // Object at (0.55 + 0.12, 0.05 + 0.09): 15 cm away along (0.8, 0.6).
  const ObjectHypothesis h = boxHypothesis(0, {0.67, 0.14, kCentreZ}, kHalf);
  const PushPlan plan = planPush(h, config);
  ASSERT_TRUE(plan.valid) << plan.reason;
  const Eigen::Vector3d expected(-0.8, -0.6, 0.0);
  // The points are floats: 1e-6 relative.
  EXPECT_TRUE(plan.direction_W.isApprox(expected, 1e-6)) << plan.direction_W.transpose();
  const Eigen::Vector3d centre_at_start_height(0.67, 0.14, plan.start_W.z());
  EXPECT_TRUE(plan.start_W.isApprox(centre_at_start_height - plan.offset_m * expected, 1e-6));
  EXPECT_TRUE(plan.end_W.isApprox(plan.start_W + config.push_length_m * expected, 1e-6));
  // The start lies on the far side: farther from the central point than the object.
  EXPECT_GT((plan.start_W.head<2>() - config.central_point_xy_W).norm(), 0.15);
}

TEST(PushPlanner, HandFacesThePushWithFingersDown) {
  PushPlannerConfig config;
  const ObjectHypothesis h = boxHypothesis(0, {0.70, 0.10, kCentreZ}, kHalf);
  const PushPlan plan = planPush(h, config);
  ASSERT_TRUE(plan.valid) << plan.reason;
  const Eigen::Matrix3d R = plan.X_WG_push.linear();
  EXPECT_NEAR((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  // Fingers down, tilted by push_tilt_rad towards the push; closing axis horizontal across it;
  // palm's wide side (normal x_G) forward, tilted up by the same angle.
  const double t = config.push_tilt_rad;
  const Eigen::Vector3d d = plan.direction_W, up = Eigen::Vector3d::UnitZ();
  EXPECT_TRUE(R.col(2).isApprox(std::sin(t) * d - std::cos(t) * up, 1e-12));
  EXPECT_TRUE(R.col(0).isApprox(std::cos(t) * d + std::sin(t) * up, 1e-12));
  EXPECT_NEAR(R.col(1).z(), 0.0, 1e-12);
  EXPECT_NEAR(R.col(1).dot(d), 0.0, 1e-12);
  // Untilted, pushing along +x gives the parking orientation (rotation by pi about x).
  const Eigen::Matrix3d park = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  EXPECT_TRUE(pushHandOrientation(Eigen::Vector3d::UnitX()).isApprox(park, 1e-12));
  config.push_tilt_rad = 0.0;
  const Eigen::Matrix3d R0 = planPush(h, config).X_WG_push.linear();
  EXPECT_TRUE(R0.col(2).isApprox(-up, 1e-12));
  EXPECT_TRUE(R0.col(0).isApprox(d, 1e-12));
}

TEST(PushPlanner, ObjectAtTheCentralPointIsPushedAlongTheDefaultDirection) {
  PushPlannerConfig config;
  config.default_direction_W = {0.0, 2.0, 0.5};  // normalized and made horizontal at use
  const ObjectHypothesis h = boxHypothesis(0, {0.505, 0.0, kCentreZ}, kHalf);  // 5 mm off
  const PushPlan plan = planPush(h, config);
  ASSERT_TRUE(plan.valid) << plan.reason;
  EXPECT_TRUE(plan.direction_W.isApprox(Eigen::Vector3d::UnitY(), 1e-12));
  EXPECT_NEAR(plan.start_W.y(), -plan.offset_m, 1e-6);
}

TEST(PushPlanner, FlatObjectIsPushedAtItsCentroidHeight) {
  PushPlannerConfig config;
  // A 1-cm thin slab: lowest + 1 cm would be above its centroid.
  const ObjectHypothesis h = boxHypothesis(0, {0.70, 0.0, 0.765}, {0.04, 0.04, 0.003});
  const PushPlan plan = planPush(h, config);
  ASSERT_TRUE(plan.valid) << plan.reason;
  EXPECT_NEAR(plan.start_W.z(), 0.765, 1e-6);
}

TEST(PushPlanner, UnusableHypothesesAreRejectedWithAReason) {
  PushPlannerConfig config;
  ObjectHypothesis empty;
  empty.id = 7;
  PushPlan plan = planPush(empty, config);
  EXPECT_FALSE(plan.valid);
  EXPECT_NE(plan.reason.find("hypothesis 7: has no points"), std::string::npos) << plan.reason;

  plan = planPush(boxHypothesis(1, {0.6, 0, kCentreZ}, kHalf, 3), config);  // 27 < 30 points
  EXPECT_FALSE(plan.valid);
  EXPECT_NE(plan.reason.find("min_points"), std::string::npos) << plan.reason;

  plan = planPush(boxHypothesis(2, {0.6, 0, kCentreZ}, {0.004, 0.004, 0.004}), config);
  EXPECT_FALSE(plan.valid);
  EXPECT_NE(plan.reason.find("plausible size"), std::string::npos) << plan.reason;

  plan = planPush(boxHypothesis(3, {0.6, 0, 0.9}, {0.15, 0.15, 0.1}), config);
  EXPECT_FALSE(plan.valid);
  EXPECT_NE(plan.reason.find("plausible size"), std::string::npos) << plan.reason;

  // Far out at the table's back edge: the start lies beyond the workspace.
  plan = planPush(boxHypothesis(4, {0.90, 0.0, kCentreZ}, kHalf), config);
  EXPECT_FALSE(plan.valid);
  EXPECT_NE(plan.reason.find("start point"), std::string::npos) << plan.reason;
  EXPECT_NE(plan.reason.find("outside the workspace"), std::string::npos) << plan.reason;

  ObjectHypothesis nan = boxHypothesis(5, {0.6, 0, kCentreZ}, kHalf);
  nan.centroid_W.x() = std::numeric_limits<double>::quiet_NaN();
  plan = planPush(nan, config);
  EXPECT_FALSE(plan.valid);
  EXPECT_NE(plan.reason.find("not finite"), std::string::npos) << plan.reason;
}

TEST(PushPlanner, ChoosesTheBestSupportedReachableHypothesis) {
  PushPlannerConfig config;
  std::vector<ObjectHypothesis> hs;
  hs.push_back(boxHypothesis(0, {0.60, 0.10, kCentreZ}, kHalf, 4));        // 64 points
  hs.push_back(boxHypothesis(1, {0.60, -0.15, kCentreZ}, kHalf, 6));       // 216 points
  hs.push_back(boxHypothesis(2, {0.93, 0.0, kCentreZ}, kHalf, 8));         // 512, unreachable
  hs.push_back(boxHypothesis(3, {0.55, 0.0, 0.80}, {0.2, 0.2, 0.05}, 8));  // 512, too large
  EXPECT_EQ(choosePushHypothesis(hs, config), 1);
  // A tie in points goes to the one nearer the central point (0.50, 0).
  hs.push_back(boxHypothesis(4, {0.55, 0.02, kCentreZ}, kHalf, 6));
  EXPECT_EQ(choosePushHypothesis(hs, config), 4);
  // Nothing usable: -1.
  EXPECT_EQ(choosePushHypothesis({hs[2], hs[3]}, config), -1);
  EXPECT_EQ(choosePushHypothesis({}, config), -1);
}

TEST(PushPlanner, InvalidConfigurationsThrowNamingTheField) {
  const ObjectHypothesis h = boxHypothesis(0, {0.6, 0, kCentreZ}, kHalf);
  auto message = [&](const PushPlannerConfig& c) {
    try {
      planPush(h, c);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  PushPlannerConfig c;
  c.push_length_m = -0.1;
  EXPECT_EQ(message(c), "PushPlannerConfig.push_length_m = -0.1 must be > 0");
  c = {};
  c.max_object_radius_m = 0.01;
  EXPECT_NE(message(c).find("max_object_radius_m = 0.01 must be > min_object_radius_m"),
            std::string::npos)
      << message(c);
  c = {};
  c.workspace_min_W.z() = 2.0;
  EXPECT_NE(message(c).find("workspace_min_W"), std::string::npos) << message(c);
  c = {};
  c.default_direction_W = {0, 0, 1};
  EXPECT_NE(message(c).find("default_direction_W"), std::string::npos) << message(c);
  c = {};
  c.push_tilt_rad = 1.0;
  EXPECT_NE(message(c).find("push_tilt_rad = 1 must be in [0, pi/4)"), std::string::npos)
      << message(c);
  c = {};
  c.min_points = 0;
  EXPECT_THROW(choosePushHypothesis({h}, c), Error);
  EXPECT_EQ(PushPlannerConfig{}.validate(), "");
}

}  // namespace
}  // namespace nudge::robot
