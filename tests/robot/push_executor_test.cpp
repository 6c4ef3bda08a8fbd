// Push execution (§3.2.2) in the simulated world: a free push moves a box along the planned
// direction; an obstacle under the start point makes the F/T-triggered descent retry closer and
// the push still succeeds; the default hand calibration error does not break it; every run ends
// parked. The hypotheses come from ground truth (tests only): the object's mesh vertices in W,
// without those within 1.2 cm of the table, as the hypothesis generator leaves them.

#include "nudge/robot/push_executor.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>
#include <utility>

#include "nudge/core/check.hpp"
#include "nudge/core/triangle_mesh.hpp"
#include "nudge/robot/push_planner.hpp"
#include "nudge/sim/sim_robot.hpp"
#include "nudge/sim/world.hpp"

namespace nudge::robot {
namespace {

using sim::GroundTruthObject;
using sim::World;

std::unique_ptr<World> spreadWorld(std::uint64_t seed, std::vector<std::string> ids,
                                   double calibration_m, double calibration_deg) {
  sim::SceneConfig c;
  c.seed = seed;
  c.objects_dir = std::filesystem::path(NUDGE_SHARED_DIR) / "assets" / "ycb";
  c.layout = sim::Layout::kSpread;
  c.object_ids = std::move(ids);
  c.calibration_error_m = calibration_m;
  c.calibration_error_deg = calibration_deg;
  return World::create(c);
}

/// The ground-truth object as a hypothesis: its mesh vertices in W above table + 1.2 cm.
ObjectHypothesis truthHypothesis(const GroundTruthObject& o, double table_z) {
  const TriangleMesh mesh = readObj(o.asset.visual);
  ObjectHypothesis h;
  h.id = o.instance;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    const Eigen::Vector3d p = o.X_WO * v;
    if (p.z() > table_z + 0.012) h.points.push_back(p.cast<float>());
  }
  updateHypothesisSummary(h);
  return h;
}

/// Centre of the object's bounding box in W.
Eigen::Vector3d centreW(const GroundTruthObject& o) {
  return o.X_WO * (0.5 * (o.asset.bbox_min + o.asset.bbox_max));
}

/// Angle between the horizontal parts of a and b [deg].
double horizontalAngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector2d u = a.head<2>().normalized(), v = b.head<2>().normalized();
  return std::acos(std::clamp(u.dot(v), -1.0, 1.0)) * 180.0 / M_PI;
}

/// The believed hand pose equals the parking pose (1 cm: the servo's settling error).
void expectParked(sim::SimRobot& robot) {
  const Eigen::Vector3d p = robot.sense().X_WG.translation();
  EXPECT_LT((p - robot.parkingPose().translation()).norm(), 0.01) << p.transpose();
}

struct Moved {
  double distance_m = 0;  ///< horizontal displacement of the bbox centre
  double angle_deg = 180;  ///< between that displacement and the planned direction
  double tilt_deg = 0;     ///< change of the object's up axis (it fell over if large)
};

/// Plans and executes a push of object `k`, returns how the object moved.
Moved pushAndMeasure(World& world, int k, const PushPlan& plan, PushExecutionResult* result) {
  sim::SimRobot robot(world);
  const GroundTruthObject o0 = world.objects()[static_cast<std::size_t>(k)];
  *result = executePush(robot, plan);
  world.settle(2.0);
  const GroundTruthObject o1 = world.objects()[static_cast<std::size_t>(k)];
  const Eigen::Vector3d before = centreW(o0), after = centreW(o1);
  const Eigen::Vector3d delta = after - before;
  expectParked(robot);
  EXPECT_EQ(world.warningCount(), 0);
  Moved m;
  m.distance_m = delta.head<2>().norm();
  if (m.distance_m > 1e-6) m.angle_deg = horizontalAngleDeg(delta, plan.direction_W);
  const double cos_tilt = o0.X_WO.linear().col(2).dot(o1.X_WO.linear().col(2));
  m.tilt_deg = std::acos(std::clamp(cos_tilt, -1.0, 1.0)) * 180.0 / M_PI;
  std::printf("  %s: retries %d, object moved %.1f mm at %.1f deg to the plan, tilted %.1f deg, "
              "peak %.1f N, %zu trajectory samples\n  %s\n",
              toString(result->outcome), result->descent_retries, m.distance_m * 1000,
              m.angle_deg, m.tilt_deg, result->peak_force_N, result->trajectory_W.size(),
              result->message.c_str());
  return m;
}

// (a) A free-standing light box is pushed ≥ 3 cm within 30° of the planned direction.
TEST(PushExecutor, PushesAFreeStandingBoxAlongThePlannedDirection) {
  auto world = spreadWorld(6, {"009_gelatin_box"}, 0.0, 0.0);
  const double table_z = world->environment().table_center_W.z();
  const PushPlan plan = planPush(truthHypothesis(world->objects()[0], table_z), {});
  ASSERT_TRUE(plan.valid) << plan.reason;
  PushExecutionResult result;
  const Moved m = pushAndMeasure(*world, 0, plan, &result);
  EXPECT_EQ(result.outcome, PushExecutionResult::Outcome::kPushed) << result.message;
  EXPECT_EQ(result.descent_retries, 0);
  EXPECT_GE(m.distance_m, 0.03);
  EXPECT_LE(m.angle_deg, 30.0);
  // The recorded trajectory passes through the start and the end of the push (believed = true
  // here: no calibration error), and the push felt the box.
  auto nearest = [&](const Eigen::Vector3d& p) {
    double best = 1e9;
    for (const Eigen::Vector3d& q : result.trajectory_W) best = std::min(best, (q - p).norm());
    return best;
  };
  EXPECT_LT(nearest(plan.start_W), 0.005);
  EXPECT_LT(nearest(plan.end_W), 0.005);
  EXPECT_GT(result.peak_force_N, 0.3);
}

/// Stands the cracker box (object 1) upright with its thin side (x, 7.2 cm) along the push and
/// its bbox centre 3 cm behind the start point, so the start lies 6 mm inside its near face.
/// Returns the obstacle's centre after settling.
Eigen::Vector3d placeObstacleUnderStart(World& world, const PushPlan& plan, double table_z) {
  const GroundTruthObject cracker = world.objects()[1];
  const Eigen::Vector3d d = plan.direction_W;
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(std::atan2(d.y(), d.x()), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d c_O = 0.5 * (cracker.asset.bbox_min + cracker.asset.bbox_max);
  const Eigen::Vector3d target = plan.start_W - 0.03 * d;
  X.translation() = Eigen::Vector3d(target.x(), target.y(),
                                    table_z + 0.002 - cracker.asset.bbox_min.z()) -
                    X.linear() * Eigen::Vector3d(c_O.x(), c_O.y(), 0);
  world.setObjectPose(cracker.instance, X);
  world.settle(1.0);
  const Eigen::Vector3d placed = centreW(world.objects()[1]);
  EXPECT_LT((placed - target).head<2>().norm(), 0.01);
  return placed;
}

/// (b) for a world with the gelatin box (object 0) and the cracker box (object 1).
void expectRetriesThenPushOrSlide(World& world) {
  const double table_z = world.environment().table_center_W.z();
  const PushPlan plan = planPush(truthHypothesis(world.objects()[0], table_z), {});
  ASSERT_TRUE(plan.valid) << plan.reason;
  const Eigen::Vector3d obstacle_before = placeObstacleUnderStart(world, plan, table_z);
  PushExecutionResult result;
  const Moved m = pushAndMeasure(world, 0, plan, &result);
  EXPECT_GE(result.descent_retries, 1) << result.message;
  // Pushed beside the box, or slid over it (§3.2.2), and reported as such; either way it moves.
  ASSERT_NE(result.outcome, PushExecutionResult::Outcome::kGaveUp) << result.message;
  if (result.outcome == PushExecutionResult::Outcome::kSlid)
    EXPECT_NE(result.message.find("slid from contact"), std::string::npos) << result.message;
  else
    EXPECT_NE(result.message.find("pushed"), std::string::npos) << result.message;
  EXPECT_GE(m.distance_m, 0.03);
  EXPECT_LE(m.angle_deg, 30.0);
  // The descents felt the obstacle (above the 4-N limit), and it stays standing: the 4-N descent
  // limit does not knock it over.
  EXPECT_GT(result.peak_force_N, 4.0);
  EXPECT_LT((centreW(world.objects()[1]) - obstacle_before).norm(), 0.02);
}

// (b) An obstacle (a cracker box, 21 cm tall) under the start point stops the descent; the hand
// is lowered closer to the object, and finally pushes beside it or slides over it.
TEST(PushExecutor, ObstacleUnderTheStartTriggersRetriesAndThePushStillMovesTheBox) {
  auto world = spreadWorld(6, {"009_gelatin_box", "003_cracker_box"}, 0.0, 0.0);
  expectRetriesThenPushOrSlide(*world);
}

// (c) With the default calibration error (1 cm, 3°): free pushes of a tall and a flat box, and
// the obstacle case of (b), still work.
TEST(PushExecutor, WorksWithTheDefaultCalibrationError) {
  const std::pair<const char*, std::uint64_t> cases[] = {
      {"004_sugar_box", 3}, {"004_sugar_box", 8}, {"009_gelatin_box", 6}};
  for (const auto& [id, seed] : cases) {
    SCOPED_TRACE(std::string(id) + " seed " + std::to_string(seed));
    auto world = spreadWorld(seed, {id}, 0.01, 3.0);
    ASSERT_GT(world->calibrationError().translation().norm(), 0.009);
    const double table_z = world->environment().table_center_W.z();
    const PushPlan plan = planPush(truthHypothesis(world->objects()[0], table_z), {});
    ASSERT_TRUE(plan.valid) << plan.reason;
    PushExecutionResult result;
    const Moved m = pushAndMeasure(*world, 0, plan, &result);
    EXPECT_EQ(result.outcome, PushExecutionResult::Outcome::kPushed) << result.message;
    EXPECT_GE(m.distance_m, 0.03);
    EXPECT_LE(m.angle_deg, 30.0);
    EXPECT_LT(m.tilt_deg, 10.0);  // pushed low (tilted fingers): the tall box does not fall
  }
  auto world = spreadWorld(6, {"009_gelatin_box", "003_cracker_box"}, 0.01, 3.0);
  SCOPED_TRACE("obstacle");
  expectRetriesThenPushOrSlide(*world);
}

/// A robot without a world: every downward move limited to at most `block_at_N` (the descents)
/// stops on contact at once, as if an obstacle were everywhere; other moves reach their target.
/// Optionally throws on the n-th move.
class AlwaysBlockedRobot final : public Robot {
 public:
  int parks = 0;
  int moves = 0;
  int throw_on_move = -1;
  double block_at_N = PushExecutorConfig{}.descent_max_force_N;

  Proprioception sense() override {
    Proprioception p;
    p.X_WG = X_;
    return p;
  }
  MoveResult moveLinear(const LinearMove& move, const MoveObserver& observer, double) override {
    if (++moves == throw_on_move) throw Error("robot fault");
    MoveResult r;
    const bool down = move.X_WG_target.translation().z() < X_.translation().z() - 1e-9;
    if (move.max_force_N <= block_at_N && down) {
      r.status = MoveStatus::kContact;
      r.peak_force_N = move.max_force_N + 1.0;
      r.message = "blocked";
      X_.linear() = move.X_WG_target.linear();
    } else {
      X_ = move.X_WG_target;
    }
    r.end = sense();
    if (observer) observer(r.end);
    return r;
  }
  double setGripper(double width_m) override { return width_m; }
  double maxGripperWidth() const override { return 0.1; }
  MoveResult park() override {
    ++parks;
    X_ = parkingPose();
    MoveResult r;
    r.end = sense();
    return r;
  }
  Eigen::Isometry3d parkingPose() const override {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = Eigen::Vector3d(0.05, -0.55, 1.05);
    return X;
  }
  void setHead(double, double) override {}
  void lookAt(const Eigen::Vector3d&) override {}
  void wait(double) override {}

 private:
  Eigen::Isometry3d X_ = Eigen::Isometry3d::Identity();
};

PushPlan farPlan() {
  PushPlan plan;
  plan.valid = true;
  plan.object_center_W = {0.6, 0.0, 0.78};
  plan.direction_W = Eigen::Vector3d::UnitY();
  plan.start_W = {0.6, -0.20, 0.78};
  plan.end_W = {0.6, -0.05, 0.78};
  plan.above_start_W = {0.6, -0.20, 1.0};
  plan.above_end_W = {0.6, -0.05, 1.0};
  plan.X_WG_push.linear() = pushHandOrientation(plan.direction_W, 0.35);
  return plan;
}

// Blocked everywhere: the retries stop after max_descent_retries and the hand slides; it never
// loops and ends parked.
// (d) With the jaws open 8 cm (the segmentation episode's push) the 8.5-cm tuna can jams
// between them; the hand opens 1 cm before going up, so the can stays on the table.
// Without that release the hand carries the can up and out of the scene (YCB spread seed 501).
TEST(PushExecutor, AJammedCanIsLetGoBeforeTheHandGoesUp) {
  for (bool release : {true, false}) {
    SCOPED_TRACE(release ? "release before lift" : "straight up");
    auto world = spreadWorld(501, {"007_tuna_fish_can"}, 0.0, 0.0);
    const double table_z = world->environment().table_center_W.z();
    const PushPlan plan = planPush(truthHypothesis(world->objects()[0], table_z), {});
    ASSERT_TRUE(plan.valid) << plan.reason;
    PushExecutorConfig config;
    config.gripper_width_m = 0.08;
    config.release_before_lift = release;
    sim::SimRobot robot(*world);
    const PushExecutionResult result = executePush(robot, plan, config);
    EXPECT_EQ(result.outcome, PushExecutionResult::Outcome::kPushed) << result.message;
    world->settle(1.0);
    const GroundTruthObject can = world->objects()[0];
    const double above_table_m = centreW(can).z() - table_z;
    if (release) {
      EXPECT_LT(above_table_m, 0.03) << "the can left the table";
      EXPECT_TRUE(world->objectsTouchingHand().empty());
      expectParked(robot);
    } else {
      EXPECT_GT(above_table_m, 0.1) << "the can was expected to ride up with the jaws";
    }
  }
}

TEST(PushExecutor, RetriesAreBoundedAndEndInASlide) {
  AlwaysBlockedRobot robot;
  PushExecutorConfig config;
  const PushExecutionResult r = executePush(robot, farPlan(), config);
  EXPECT_EQ(r.outcome, PushExecutionResult::Outcome::kSlid) << r.message;
  EXPECT_EQ(r.descent_retries, config.max_descent_retries + 1) << r.message;
  EXPECT_NE(r.message.find("still colliding after 4 retries"), std::string::npos) << r.message;
  EXPECT_EQ(robot.parks, 2);  // before and after
  EXPECT_TRUE(robot.sense().X_WG.isApprox(robot.parkingPose()));
  // The hand moved 2 cm closer to the object per retry.
  double min_y = 1.0, max_y = -1.0;
  for (const Eigen::Vector3d& p : r.trajectory_W)
    if (p.z() > 0.9) min_y = std::min(min_y, p.y()), max_y = std::max(max_y, p.y());
  EXPECT_NEAR(min_y, -0.20, 1e-9);
  EXPECT_GE(max_y, -0.20 + 5 * config.retry_step_m - 1e-9);
}

// A robot that fails mid-behaviour: the exception reaches the caller, the hand is parked first.
TEST(PushExecutor, RobotFailureStillParksTheHand) {
  AlwaysBlockedRobot robot;
  robot.throw_on_move = 3;
  EXPECT_THROW(executePush(robot, farPlan()), Error);
  EXPECT_EQ(robot.parks, 2);
  EXPECT_TRUE(robot.sense().X_WG.isApprox(robot.parkingPose()));
}

// An invalid plan does not move the hand out of its parking pose and says why.
TEST(PushExecutor, InvalidPlanGivesUpParked) {
  auto world = spreadWorld(6, {"009_gelatin_box"}, 0.01, 3.0);
  sim::SimRobot robot(*world);
  PushPlan plan;
  plan.reason = "hypothesis 2: has no points";
  const PushExecutionResult r = executePush(robot, plan);
  EXPECT_EQ(r.outcome, PushExecutionResult::Outcome::kGaveUp);
  EXPECT_NE(r.message.find("has no points"), std::string::npos) << r.message;
  EXPECT_TRUE(r.trajectory_W.empty());
  expectParked(robot);
}

TEST(PushExecutor, InvalidConfigurationsThrowNamingTheField) {
  PushExecutorConfig c;
  EXPECT_EQ(c.validate(), "");
  c.descent_max_force_N = std::numeric_limits<double>::infinity();
  EXPECT_NE(c.validate().find("PushExecutorConfig.descent_max_force_N = inf must be > 0 and finite"),
            std::string::npos)
      << c.validate();
  c = {};
  c.max_descent_retries = -1;
  EXPECT_NE(c.validate().find("max_descent_retries = -1"), std::string::npos) << c.validate();
  c = {};
  c.retry_step_m = 0;
  auto world = spreadWorld(6, {"009_gelatin_box"}, 0.0, 0.0);
  sim::SimRobot robot(*world);
  EXPECT_THROW(executePush(robot, PushPlan{}, c), Error);
}

}  // namespace
}  // namespace nudge::robot
