// The episode's tests for abandoning a selection that is no object the gripper can hold
// (EpisodeConfig::max_object_width_m, min_object_height_m): narrowestHorizontalWidth and
// heightQuantile against closed-form values, and
// the validation of the new options. In the world: a push that moved nothing is not repeated
// along the same direction after the restart that follows it.

#include "nudge/robot/segmentation_episode.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "nudge/core/check.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/sim/sim_robot.hpp"
#include "nudge/sim/world.hpp"

namespace nudge::robot {
namespace {

/// A filled a x b rectangle turned by yaw about z, at heights 0..h, on a 2 mm grid.
std::vector<Eigen::Vector3f> box(double a, double b, double h, double yaw) {
  std::vector<Eigen::Vector3f> p;
  const Eigen::Matrix3f R =
      Eigen::AngleAxisf(static_cast<float>(yaw), Eigen::Vector3f::UnitZ()).toRotationMatrix();
  for (double x = -a / 2; x <= a / 2 + 1e-9; x += 0.002)
    for (double y = -b / 2; y <= b / 2 + 1e-9; y += 0.002)
      for (double z = 0; z <= h + 1e-9; z += 0.02)
        p.push_back(R * Eigen::Vector3f(static_cast<float>(x), static_cast<float>(y),
                                        static_cast<float>(z)) +
                    Eigen::Vector3f(0.6f, -0.1f, 0.8f));
  return p;
}

TEST(NarrowestHorizontalWidth, RectanglesAndDiscs) {
  // The 2nd..98th percentile spread of a uniform side is 96 % of it.
  EXPECT_NEAR(narrowestHorizontalWidth(box(0.16, 0.06, 0.2, 0.0)), 0.96 * 0.06, 0.003);
  EXPECT_NEAR(narrowestHorizontalWidth(box(0.21, 0.16, 0.06, 0.7)), 0.96 * 0.16, 0.004);
  // A square turned by 40 deg: its side, not its diagonal.
  EXPECT_NEAR(narrowestHorizontalWidth(box(0.1, 0.1, 0.1, 40.0 * M_PI / 180.0)), 0.096, 0.004);
  // A disc of radius r: its projection has the density sqrt(1 - t^2), whose 98th percentile is
  // t = 0.8953 (solving 1/2 + (t sqrt(1 - t^2) + asin t) / pi = 0.98).
  std::vector<Eigen::Vector3f> disc;
  for (double x = -0.075; x <= 0.075; x += 0.002)
    for (double y = -0.075; y <= 0.075; y += 0.002)
      if (x * x + y * y <= 0.075 * 0.075)
        disc.push_back({static_cast<float>(x), static_cast<float>(y), 0.8f});
  EXPECT_NEAR(narrowestHorizontalWidth(disc), 0.15 * 0.8953, 0.003);
  // Heights do not matter; a stray point 1 m away does not widen it.
  std::vector<Eigen::Vector3f> stray = box(0.16, 0.06, 0.2, 0.3);
  stray.push_back({1.6f, 0.9f, 0.8f});
  EXPECT_NEAR(narrowestHorizontalWidth(stray), 0.96 * 0.06, 0.003);
  EXPECT_EQ(narrowestHorizontalWidth({}), 0.0);
}

TEST(HeightQuantile, OnATiltedSupport) {
  // A support tilted by 10 deg about x through the origin; points at heights 0, 1, ..., 99 mm
  // above it along its normal: the 90 % quantile is the 91st, 90 mm.
  const Eigen::Vector3d n = Eigen::AngleAxisd(10.0 * M_PI / 180.0, Eigen::Vector3d::UnitX()) *
                            Eigen::Vector3d::UnitZ();
  const Eigen::Vector4d support(n.x(), n.y(), n.z(), -0.75 * n.z());
  std::vector<Eigen::Vector3f> p;
  for (int i = 99; i >= 0; --i) {
    const Eigen::Vector3d foot(0.01 * (i % 7), -0.02 * (i % 5), 0.75);  // on the plane: z = 0.75
    const Eigen::Vector3d on = foot - n * (n.dot(foot) + support.w());  // exactly on it
    p.push_back((on + 0.001 * i * n).cast<float>());
  }
  EXPECT_NEAR(heightQuantile(p, support, 0.9), 0.090, 1e-6);
  EXPECT_NEAR(heightQuantile(p, support, 0.0), 0.0, 1e-6);
  EXPECT_NEAR(heightQuantile(p, support, 1.0), 0.099, 1e-6);
  EXPECT_TRUE(std::isnan(heightQuantile({}, support, 0.9)));
  EXPECT_THROW(heightQuantile(p, support, 1.5), Error);
}

TEST(EpisodeConfig, AbandoningOptionsAreValidated) {
  EpisodeConfig c;
  EXPECT_EQ(c.validate(), "");
  c.max_object_width_m = -0.01;
  EXPECT_NE(c.validate().find("max_object_width_m"), std::string::npos);
  c.max_object_width_m = 0.085;
  c.min_object_height_m = -0.001;
  EXPECT_NE(c.validate().find("min_object_height_m"), std::string::npos);
  c.min_object_height_m = 0.2;
  EXPECT_NE(c.validate().find("min_object_height_m"), std::string::npos);
  c.min_object_height_m = 0.015;
  c.max_abandoned_pushes = -1;
  EXPECT_NE(c.validate().find("max_abandoned_pushes"), std::string::npos);
}

// The YCB power drill alone (spread seed 1601): the first push lands the hand on the drill's
// body, it slides over it and nothing moves; the restart makes new hypotheses of the same drill
// (new ids). The next push must come from another direction (> 60 deg away), not repeat the
// failed one, as it did when failed directions were remembered per tracked hypothesis id only.
TEST(SegmentationEpisode, APushThatMovedNothingIsNotRepeatedAfterARestart) {
  sim::SceneConfig c;
  c.seed = 1601;
  c.objects_dir = std::filesystem::path(NUDGE_SHARED_DIR) / "assets" / "ycb";
  c.layout = sim::Layout::kSpread;
  c.object_ids = {"035_power_drill"};
  auto world = sim::World::create(c);
  sim::SimRobot robot(*world);
  sim::SimCamera camera(*world);
  EpisodeConfig config;
  config.num_pushes = 2;
  const EpisodeResult r = runSegmentationEpisode(robot, camera, config);
  ASSERT_EQ(r.pushes.size(), 2u) << r.message;
  const PushRecord& first = r.pushes[0];
  const PushRecord& second = r.pushes[1];
  ASSERT_FALSE(first.update.scene_changed) << "precondition: " << first.update.message;
  ASSERT_TRUE(first.restarted);
  ASSERT_LT((second.plan.object_center_W - first.plan.object_center_W).head<2>().norm(), 0.04)
      << "precondition: the second push is of the same drill";
  EXPECT_LT(second.plan.direction_W.dot(first.plan.direction_W), 0.5)
      << "first " << first.plan.direction_W.transpose() << ", second "
      << second.plan.direction_W.transpose();
}

}  // namespace
}  // namespace nudge::robot
