// The collision monitor (thesis ch. 5) in the simulated world, against ground truth: after the
// hand approached an object sideways and stopped 1.5 cm short, the object moved by 5 mm away
// from the hand between two frames is detected by vision and the facing jaw named (for both
// jaws); the approach itself and a head pan/tilt with the hand standing still give no detection;
// a black frame, a frame of another size and a hand out of view are reported in the status,
// never thrown, and the F/T sensor still decides on them.

#include "nudge/robot/collision_monitor.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <cmath>
#include <vector>

#include "nudge/core/check.hpp"
#include "nudge/eval/collision_eval.hpp"
#include "nudge/sim/sim_robot.hpp"
#include "nudge/sim/world.hpp"

namespace nudge::robot {
namespace {

class CollisionMonitorTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    sim::SceneConfig c;
    c.seed = 3;
    c.count = 3;
    c.layout = sim::Layout::kSpread;
    world_ = sim::World::create(c);
  }
  static void TearDownTestSuite() { world_.reset(); }
  void TearDown() override { EXPECT_EQ(world_->warningCount(), 0); }

  static int firstObject() {
    for (const sim::GroundTruthObject& o : world_->objects())
      if (o.on_table) return o.instance;
    return 0;
  }
  static std::unique_ptr<sim::World> world_;
};
std::unique_ptr<sim::World> CollisionMonitorTest::world_;

TEST_F(CollisionMonitorTest, DisplacedObjectNextToTheHandIsDetectedWithTheFacingJaw) {
  sim::SimRobot robot(*world_);
  CollisionMonitor monitor(world_->handGeometry());
  for (int jaw : {0, 1}) {
    std::vector<MonitorResult> approach;
    const eval::HandBesideObject setup = eval::approachBeside(
        *world_, robot, monitor, firstObject(), 0.015, 0.05, jaw, 0.04, 0.05, 1.0 / 30.0, &approach);
    ASSERT_GT(approach.size(), 10u);
    EXPECT_EQ(approach.front().status, MonitorStatus::kFirstFrame);
    int vision = 0, tracked = 0;
    for (const MonitorResult& r : approach) {
      vision += r.detection.vision_collision ? 1 : 0;
      tracked += r.tracker_status == collision::HandTrackStatus::kTracked ? 1 : 0;
    }
    EXPECT_EQ(vision, 0) << "no contact during the approach";
    EXPECT_GT(tracked, static_cast<int>(approach.size()) / 2);
    // The motion direction is the approach's: towards the object (-side).
    EXPECT_GT(approach.back().motion_dir_W.dot(-setup.side_W), 0.95);
    // The tracked pose is the true one within 1 cm.
    EXPECT_LT((approach.back().X_WG.translation() - world_->trueHandPose().translation()).norm(), 0.01);

    const MonitorResult r = eval::displaceAndCheck(*world_, robot, monitor, setup, -0.005 * setup.side_W);
    std::printf("  jaw %d: %s\n", jaw, r.message.c_str());
    EXPECT_EQ(r.status, MonitorStatus::kOk);
    EXPECT_TRUE(r.collision);
    EXPECT_EQ(r.source, collision::CollisionSource::kVision);
    EXPECT_EQ(r.colliding_jaw, setup.facing_jaw);
    // The frame after the move back is static again: nothing.
    const MonitorResult still = monitor.update(world_->captureFrame(), robot.sense());
    EXPECT_FALSE(still.collision) << still.message;
  }
}

TEST_F(CollisionMonitorTest, HeadMotionWithoutContactIsNotACollision) {
  sim::SimRobot robot(*world_);
  CollisionMonitor monitor(world_->handGeometry());
  eval::approachBeside(*world_, robot, monitor, firstObject(), 0.02, 0.05, 0, 0.03, 0.05, 1.0 / 30.0);
  const Proprioception p = robot.sense();
  world_->setHeadTarget(p.head_pan_rad + 0.08, p.head_tilt_rad + 0.05);
  int ok = 0, fired = 0;
  for (int k = 0; k < 12; ++k) {
    // 1/30 s per frame: the head turns at 0.8 rad/s, ~1.5 deg per frame.
    world_->step(static_cast<int>(std::lround(1.0 / 30.0 / world_->timestep())));
    const MonitorResult r = monitor.update(world_->captureFrame(), robot.sense());
    ok += r.status == MonitorStatus::kOk ? 1 : 0;
    if (r.collision) {
      ++fired;
      std::printf("  frame %d: %s\n", k, r.message.c_str());
    }
  }
  double pan = 0, tilt = 0;
  world_->headAngles(&pan, &tilt);
  EXPECT_GT(std::abs(pan - p.head_pan_rad), 0.05) << "the head did move";
  EXPECT_EQ(ok, 12);
  EXPECT_EQ(fired, 0);
  world_->setHeadTarget(p.head_pan_rad, p.head_tilt_rad);
}

// The hand's shadow on the table moves with the hand, beside it, in the window (scene 102 of
// nudge eval collision, where it made most of the false positives): without the hand-coupled
// test (coupled_memory_checks = 0 leaves only the warm-up of a move) 8 cm approaches towards
// each object that stop 2 cm short fire on it; with the default they do not.
TEST(CollisionMonitorShadowTest, ShadowOfTheApproachingHandIsNotACollision) {
  sim::SceneConfig sc;
  sc.seed = 102;
  sc.count = 3;
  sc.layout = sim::Layout::kSpread;
  auto world = sim::World::create(sc);
  sim::SimRobot robot(*world);
  auto count = [&](int memory) {
    CollisionMonitorConfig c;
    c.coupled_memory_checks = memory;
    CollisionMonitor monitor(world->handGeometry(), c);
    int vision = 0;
    for (const sim::GroundTruthObject& o : world->objects()) {
      if (!o.on_table) continue;
      std::vector<MonitorResult> approach;
      eval::approachBeside(*world, robot, monitor, o.instance, 0.02, 0.05, 0, 0.08, 0.05,
                           1.0 / 30.0, &approach);
      for (const MonitorResult& r : approach) vision += r.detection.vision_collision ? 1 : 0;
    }
    return vision;
  };
  const int without = count(0), with = count(8);
  std::printf("  vision detections in the approaches: %d without the hand-coupled test, %d with\n",
              without, with);
  EXPECT_GT(without, 0);
  EXPECT_EQ(with, 0);
  EXPECT_EQ(world->warningCount(), 0);
}

TEST_F(CollisionMonitorTest, BadFramesAreReportedNotThrown) {
  sim::SimRobot robot(*world_);
  CollisionMonitor monitor(world_->handGeometry());
  eval::approachBeside(*world_, robot, monitor, firstObject(), 0.02, 0.05, 1, 0.02, 0.05, 1.0 / 30.0);
  Proprioception p = robot.sense();
  // Black frame: the tracker loses the hand (reported), the flow into black explains nothing
  // beside the hand: no collision, no throw.
  RgbdFrame black = world_->captureFrame();
  black.color.setTo(cv::Scalar::all(0));
  const MonitorResult rb = monitor.update(black, p);
  EXPECT_FALSE(rb.collision) << rb.message;
  EXPECT_EQ(rb.tracker_status, collision::HandTrackStatus::kLost) << rb.message;
  // Another size: restart (only F/T), then the next frame of that size works again.
  RgbdFrame small = world_->captureFrame();
  cv::resize(small.color, small.color, cv::Size(320, 240));
  cv::resize(small.depth_m, small.depth_m, cv::Size(320, 240), 0, 0, cv::INTER_NEAREST);
  small.camera.width = 320;
  small.camera.height = 240;
  small.camera.fx *= 0.5;
  small.camera.fy *= 0.5;
  small.camera.cx = 0.5 * (small.camera.cx + 0.5) - 0.5;
  small.camera.cy = 0.5 * (small.camera.cy + 0.5) - 0.5;
  EXPECT_EQ(monitor.update(small, p).status, MonitorStatus::kFrameRestart);
  // An unreadable frame (colour and depth of different sizes): skipped.
  RgbdFrame broken = world_->captureFrame();
  broken.depth_m = cv::Mat(10, 10, CV_32FC1, cv::Scalar(1.0));
  EXPECT_EQ(monitor.update(broken, p).status, MonitorStatus::kBadFrame);
  // F/T still decides on a skipped frame: 6 N > 4 N.
  p.wrench.force_W_N = Eigen::Vector3d(0, 0, 6.0);
  const MonitorResult rf = monitor.update(broken, p);
  EXPECT_TRUE(rf.collision);
  EXPECT_EQ(rf.source, collision::CollisionSource::kForceTorque);
  // The hand out of view: the head turned away by 0.9 rad.
  p = robot.sense();
  monitor.update(world_->captureFrame(), p);
  world_->setHeadTarget(p.head_pan_rad + 0.9, p.head_tilt_rad);
  world_->step(500);
  MonitorResult ro = monitor.update(world_->captureFrame(), robot.sense());
  ro = monitor.update(world_->captureFrame(), robot.sense());
  EXPECT_EQ(ro.status, MonitorStatus::kHandNotInView) << ro.message;
  EXPECT_FALSE(ro.collision);
  world_->setHeadTarget(p.head_pan_rad, p.head_tilt_rad);
  world_->step(500);
}

TEST(CollisionMonitorConfigTest, InvalidConfigNamesTheField) {
  CollisionMonitorConfig c;
  EXPECT_TRUE(c.validate().empty());
  c.object_extent_m = -1;
  EXPECT_NE(c.validate().find("object_extent_m"), std::string::npos);
  EXPECT_THROW(CollisionMonitor(HandGeometry{}, c), Error);
  c = {};
  c.coupled_memory_checks = -1;
  EXPECT_NE(c.validate().find("coupled_memory_checks"), std::string::npos);
}

// The object being approached can change between moves: its extent sizes the window from then
// on; a non-positive or non-finite one is refused and leaves the last one.
TEST(CollisionMonitorConfigTest, ObjectExtentCanBeSetPerObject) {
  CollisionMonitor monitor{HandGeometry{}};
  EXPECT_DOUBLE_EQ(monitor.config().object_extent_m, CollisionMonitorConfig{}.object_extent_m);
  monitor.setObjectExtent(0.21);
  EXPECT_DOUBLE_EQ(monitor.config().object_extent_m, 0.21);
  EXPECT_THROW(monitor.setObjectExtent(0.0), Error);
  EXPECT_THROW(monitor.setObjectExtent(std::nan("")), Error);
  EXPECT_DOUBLE_EQ(monitor.config().object_extent_m, 0.21);
}

TEST(CollisionMonitorConfigTest, HandModelFromGeometryKeepsTheCadNumbers) {
  HandGeometry g;
  g.max_width_m = 0.08;
  g.marker_p_G = Eigen::Vector3d(0, 0, -0.2);
  const collision::HandModel m = toHandModel(g);
  EXPECT_DOUBLE_EQ(m.max_width_m, 0.08);
  EXPECT_DOUBLE_EQ(m.marker_p_G.z(), -0.2);
  EXPECT_TRUE((m.fingertipCenter(1, 0.05) - g.fingertipCenter(1, 0.05)).norm() < 1e-12);
  EXPECT_TRUE(m.validate().empty());
}

}  // namespace
}  // namespace nudge::robot
