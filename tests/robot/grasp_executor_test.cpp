// Reactive grasp execution (thesis Fig. 5.1, §5.2.2): each strategy's corrective offset has the
// stated direction and size (closed form); the wrist torque names the jaw that landed on an
// object; in the world, a grasp whose pose is off by 2.5 cm makes the thumb land on a can, which
// triggers the retreat, one correction towards the thumb and a second approach that grasps and
// lifts the can (ground truth); a grasp at the right pose holds without a correction; a grasp
// beside the object closes on nothing; bad configs are rejected.

#include "nudge/robot/grasp_executor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "nudge/core/check.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/core/triangle_mesh.hpp"
#include "nudge/sim/sim_robot.hpp"
#include "nudge/sim/world.hpp"
#include "support/shared_paths.hpp"

namespace nudge::robot {
namespace {

double angleDeg(const Eigen::Isometry3d& X) {
  return Eigen::AngleAxisd(X.linear()).angle() * 180.0 / M_PI;
}

/// Where a point p_G of the hand goes under the offset (X_WG' = X_WG * offset, so p moves to
/// offset * p in G's coordinates).
Eigen::Vector3d moved(const Eigen::Isometry3d& offset, const Eigen::Vector3d& p_G) {
  return offset * p_G;
}

TEST(CorrectiveOffset, TranslateMovesTheHandTowardsTheCollidingJawBy25mm) {
  Rng rng(1);
  const ReactionConfig c;
  for (int jaw : {0, 1}) {
    const Eigen::Isometry3d X = correctiveOffset(ReactionStrategy::kTranslate, jaw, c, rng);
    const double s = jaw == 1 ? 1.0 : -1.0;
    EXPECT_TRUE(X.translation().isApprox(Eigen::Vector3d(0, s * 0.025, 0), 1e-12));
    EXPECT_NEAR(angleDeg(X), 0.0, 1e-9);
  }
}

TEST(CorrectiveOffset, RotateTurnsTheCollidingFingertipAwayBy25DegAboutX) {
  Rng rng(1);
  const ReactionConfig c;
  const Eigen::Vector3d pivot(0, 0, c.pivot_z_m);
  for (int jaw : {0, 1}) {
    const Eigen::Isometry3d X = correctiveOffset(ReactionStrategy::kRotate, jaw, c, rng);
    const double s = jaw == 1 ? 1.0 : -1.0;
    EXPECT_NEAR(angleDeg(X), 25.0, 1e-9);
    const Eigen::AngleAxisd aa(X.linear());
    EXPECT_NEAR(std::abs(aa.axis().x()), 1.0, 1e-9);  // about x_G: perpendicular to approach
    EXPECT_TRUE(moved(X, pivot).isApprox(pivot, 1e-12));  // through the palm centre
    // The colliding fingertip (at s * 3 cm) moves outwards, towards its own side, by
    // |pivot_z| * sin(25 deg) (closed form for a point on the z axis) ...
    const Eigen::Vector3d tip(0, s * 0.03, 0);
    const double dy = moved(X, tip).y() - tip.y();
    EXPECT_GT(s * dy, 0.0);
    const Eigen::Vector3d centre_moved = moved(X, Eigen::Vector3d::Zero());
    EXPECT_NEAR(s * centre_moved.y(), -c.pivot_z_m * std::sin(25.0 * M_PI / 180.0), 1e-12);
  }
}

TEST(CorrectiveOffset, CombinedIs15DegAnd10mmTowardsTheCollidingJaw) {
  Rng rng(1);
  ReactionConfig c;
  c.pivot_z_m = 0.0;  // rotation about the grasp centre: the translation shows alone
  for (int jaw : {0, 1}) {
    const Eigen::Isometry3d X = correctiveOffset(ReactionStrategy::kCombined, jaw, c, rng);
    const double s = jaw == 1 ? 1.0 : -1.0;
    EXPECT_NEAR(angleDeg(X), 15.0, 1e-9);
    EXPECT_TRUE(X.translation().isApprox(Eigen::Vector3d(0, s * 0.010, 0), 1e-12));
    // The rotation turns the approach axis z towards the jaw's own side, as kRotate does.
    EXPECT_GT(s * (X.linear() * Eigen::Vector3d::UnitZ()).y(), 0.0);
  }
}

TEST(CorrectiveOffset, RandomRotationIs25DegAboutAnAxisPerpendicularToTheApproach) {
  Rng rng(7);
  const ReactionConfig c;
  Eigen::Vector3d axis_sum = Eigen::Vector3d::Zero();
  for (int k = 0; k < 200; ++k) {
    const Eigen::Isometry3d X = correctiveOffset(ReactionStrategy::kRandomRotation, -1, c, rng);
    EXPECT_NEAR(angleDeg(X), 25.0, 1e-9);
    const Eigen::AngleAxisd aa(X.linear());
    EXPECT_NEAR(aa.axis().z(), 0.0, 1e-9);
    axis_sum += aa.axis();
  }
  EXPECT_LT(axis_sum.norm() / 200.0, 0.15);  // no preferred direction
}

// A flip of the colliding jaw halves this and every later offset; the direction follows the jaw.
TEST(CorrectionSequence, HalvesTheStepWhenTheCollidingJawFlips) {
  CorrectionSequence seq(ReactionStrategy::kTranslate, ReactionConfig{}, 1);
  EXPECT_TRUE(seq.next(0).translation().isApprox(Eigen::Vector3d(0, -0.025, 0), 1e-12));
  EXPECT_TRUE(seq.next(0).translation().isApprox(Eigen::Vector3d(0, -0.025, 0), 1e-12));
  EXPECT_TRUE(seq.next(1).translation().isApprox(Eigen::Vector3d(0, 0.0125, 0), 1e-12));
  EXPECT_DOUBLE_EQ(seq.scale(), 0.5);
  EXPECT_TRUE(seq.next(1).translation().isApprox(Eigen::Vector3d(0, 0.0125, 0), 1e-12));
  EXPECT_TRUE(seq.next(0).translation().isApprox(Eigen::Vector3d(0, -0.00625, 0), 1e-12));
  // Rotations are scaled in angle about the same pivot.
  const ReactionConfig c;
  CorrectionSequence rot(ReactionStrategy::kRotate, c, 1);
  EXPECT_NEAR(angleDeg(rot.next(1)), 25.0, 1e-9);
  const Eigen::Isometry3d half = rot.next(0);
  EXPECT_NEAR(angleDeg(half), 12.5, 1e-9);
  const Eigen::Vector3d pivot(0, 0, c.pivot_z_m);
  EXPECT_TRUE(moved(half, pivot).isApprox(pivot, 1e-12));
  // The thesis's fixed steps with reversal_scale = 1.
  ReactionConfig fixed;
  fixed.reversal_scale = 1.0;
  CorrectionSequence f(ReactionStrategy::kTranslate, fixed, 1);
  f.next(0);
  EXPECT_TRUE(f.next(1).translation().isApprox(Eigen::Vector3d(0, 0.025, 0), 1e-12));
}

TEST(CorrectiveOffset, NamesAndBadInput) {
  for (const char* n : {"random", "translate", "rotate", "combined", "tracked"})
    EXPECT_STREQ(toString(parseReactionStrategy(n)), n);
  EXPECT_THROW(parseReactionStrategy("wiggle"), Error);
  Rng rng(1);
  ReactionConfig bad;
  bad.rotate_deg = -3;
  EXPECT_THROW(correctiveOffset(ReactionStrategy::kRotate, 0, bad, rng), Error);
  EXPECT_THROW(correctiveOffset(ReactionStrategy::kRotate, 2, ReactionConfig{}, rng), Error);
  GraspExecutorConfig e;
  e.max_corrections = -1;
  EXPECT_NE(e.validate().find("max_corrections"), std::string::npos);
  e = {};
  e.retreat_m = 0;
  EXPECT_NE(e.validate().find("retreat_m"), std::string::npos);
  e = {};
  e.close_correction_max_m = e.close_correction_min_m;
  EXPECT_NE(e.validate().find("close_correction_max_m"), std::string::npos);
  e = {};
  e.close_correction_min_deg = -1;
  EXPECT_NE(e.validate().find("close_correction_min_deg"), std::string::npos);
}

// The target of a top-down grasp 3 cm below the top of a 6 x 4 x 12 cm box: the pads' front
// (1.4 cm ahead of G) first reaches the top 4.4 cm before the grasp pose; the extent is 12 cm.
TEST(GraspTarget, FirstContactAndExtentFromThePlannedPoints) {
  std::vector<Eigen::Vector3f> box;
  for (float x = -0.03f; x <= 0.0301f; x += 0.005f)
    for (float y = -0.02f; y <= 0.0201f; y += 0.005f)
      for (float z : {0.75f, 0.87f}) box.emplace_back(0.5f + x, y, z);
  grasp::GraspCandidate c;
  c.X_WG.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  c.X_WG.translation() = Eigen::Vector3d(0.5, 0, 0.84);
  c.X_WG_pregrasp = c.X_WG * Eigen::Translation3d(0, 0, -0.1);
  c.width_m = 0.08;
  const GraspTarget t = GraspTarget::fromCandidate(c, box, toGripperModel(HandGeometry{}));
  EXPECT_NEAR(t.first_contact_m, 0.014 + 0.03, 1e-6);
  EXPECT_NEAR(t.object_extent_m, 0.12, 1e-6);
  EXPECT_DOUBLE_EQ(t.width_m, 0.08);
  EXPECT_TRUE(t.X_WG_pregrasp.isApprox(c.X_WG_pregrasp));
}

TEST(MeanPose, AveragesTranslationsAndRotations) {
  Eigen::Isometry3d a = Eigen::Isometry3d::Identity(), b = a;
  a.translation() = Eigen::Vector3d(0.01, 0, 0);
  b.translation() = Eigen::Vector3d(0.03, 0.02, 0);
  a.linear() = Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  b.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Isometry3d m = meanPose({a, b});
  EXPECT_TRUE(m.translation().isApprox(Eigen::Vector3d(0.02, 0.01, 0), 1e-12));
  EXPECT_NEAR(Eigen::AngleAxisd(m.linear()).angle(), 0.2, 1e-9);
  EXPECT_TRUE(meanPose({}).isApprox(Eigen::Isometry3d::Identity()));
}

TEST(JawFromWrench, TorqueSignNamesTheJaw) {
  Eigen::Isometry3d X_WG = Eigen::Isometry3d::Identity();
  X_WG.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();  // down
  // A pad landing on an object at y_G = -3 cm (thumb) loads it with 5 N along +z_G (the wrench is
  // the load the hand applies, robot.hpp), the wrist 21.5 cm behind the grasp centre: torque =
  // r x f with r from the wrist to the contact.
  for (int jaw : {0, 1}) {
    const double s = jaw == 1 ? 1.0 : -1.0;
    const Eigen::Vector3d r_W = X_WG.linear() * Eigen::Vector3d(0, s * 0.03, 0.215);
    const Eigen::Vector3d f_W = X_WG.linear() * Eigen::Vector3d(0, 0, 5.0);
    Wrench w;
    w.force_W_N = f_W;
    w.torque_W_Nm = r_W.cross(f_W);
    EXPECT_EQ(jawFromWrench(w, X_WG), jaw);
  }
  EXPECT_EQ(jawFromWrench(Wrench{}, X_WG), -1);
}

/// A top-down grasp of the soup can standing alone, its closing axis along the camera's x.
class GraspInWorldTest : public ::testing::Test {
 protected:
  // The tests set the error in the grasp pose itself, unless they build a world with one.
  void SetUp() override { build(0.0, 0.0); }
  void build(double calibration_error_m, double calibration_error_deg,
             const std::vector<std::string>& others = {}) {
    sim::SceneConfig c;
    c.seed = 3;
    c.objects_dir = test::ycbDir();
    c.object_ids = {"005_tomato_soup_can"};
    c.object_ids.insert(c.object_ids.end(), others.begin(), others.end());
    c.layout = sim::Layout::kSpread;
    c.calibration_error_m = calibration_error_m;
    c.calibration_error_deg = calibration_error_deg;
    world_ = sim::World::create(c);
    can_ = world_->objects()[0];
    const TriangleMesh mesh = readObj(can_.asset.visual);
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = -lo;
    for (const Eigen::Vector3d& v : mesh.vertices) {
      lo = lo.cwiseMin(can_.X_WO * v);
      hi = hi.cwiseMax(can_.X_WO * v);
    }
    centre_ = 0.5 * (lo + hi);
    top_z_ = hi.z();
  }
  void TearDown() override { EXPECT_EQ(world_->warningCount(), 0); }

  /// Fingers down, grasp centre 3 cm below the top, shifted by `shift_m` along y_G.
  GraspTarget target(double shift_m) const {
    GraspTarget t;
    t.X_WG.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
    t.X_WG.translation() = Eigen::Vector3d(centre_.x(), centre_.y(), top_z_ - 0.03) +
                           shift_m * t.X_WG.linear().col(1);
    t.X_WG_pregrasp = t.X_WG;
    t.X_WG_pregrasp.translation().z() += 0.10;
    t.width_m = 0.09;
    t.object_extent_m = 0.10;
    return t;
  }
  double liftedBy() const { return world_->objects()[0].X_WO.translation().z() - can_.X_WO.translation().z(); }

  std::unique_ptr<sim::World> world_;
  sim::GroundTruthObject can_;
  Eigen::Vector3d centre_;
  double top_z_ = 0;
};

TEST_F(GraspInWorldTest, RightPoseHoldsWithoutCorrection) {
  sim::SimRobot robot(*world_);
  sim::SimCamera camera(*world_);
  const GraspExecutionResult r = executeGrasp(robot, camera, world_->handGeometry(), target(0.0));
  EXPECT_EQ(r.outcome, GraspExecutionResult::Outcome::kHeld) << r.message;
  EXPECT_EQ(r.corrections, 0);
  EXPECT_TRUE(r.collisions.empty());
  EXPECT_NEAR(r.held_width_m, 0.067, 0.006);  // the can's diameter
  EXPECT_GT(liftedBy(), 0.08);
  EXPECT_GT(r.frames, 30);
}

/// The can's mesh vertices where `object` stands now, in W.
std::vector<Eigen::Vector3f> verticesW(const sim::GroundTruthObject& object) {
  std::vector<Eigen::Vector3f> points;
  for (const Eigen::Vector3d& v : readObj(object.asset.visual).vertices)
    points.push_back((object.X_WO * v).cast<float>());
  return points;
}

// The lift check's evidence on the can's own points: after a lift that held it, most of the
// points that tell the two places apart are where the hand took them; a frame of the can still
// standing, tested for a 10 cm lift, says it stayed.
TEST_F(GraspInWorldTest, LiftCheckTellsARisenObjectFromOneThatStayed) {
  sim::SimRobot robot(*world_);
  sim::SimCamera camera(*world_);
  const std::vector<Eigen::Vector3f> can = verticesW(can_);
  robot.lookAt(centre_);
  robot.wait(2.0);
  const LiftEvidence stayed = checkLift(camera.capture(), can, {0, 0, 0.10}, 0.01, 0.02, 0.015);
  EXPECT_GT(stayed.stayed, 50);
  EXPECT_GT(stayed.stayedShare(), 0.9);
  EXPECT_LT(stayed.lagged, 0.1 * stayed.stayed);  // where it was, the can is seen: not lagged

  GraspTarget t = target(0.0);
  t.object_W = can;
  const GraspExecutionResult r = executeGrasp(robot, camera, world_->handGeometry(), t);
  ASSERT_EQ(r.outcome, GraspExecutionResult::Outcome::kHeld) << r.message;
  EXPECT_GT(liftedBy(), 0.08);
  EXPECT_GT(r.lift_rose_points, 50);
  EXPECT_LT(r.lift_stayed_points, 0.1 * r.lift_rose_points);
  EXPECT_GE(r.lift_lagged_points, 0);
  EXPECT_LT(r.lift_lagged_points, 0.1 * r.lift_rose_points);  // held upright: all rose the lift
  EXPECT_NE(r.message.find("lift check"), std::string::npos);
  EXPECT_EQ(checkLift(RgbdFrame{}, can, {0, 0, 0.1}, 0.01, 0.02, 0.015).stayedShare(), -1.0);
  // The contact test: the surface grown from the jaws is the can alone, its low point the lift
  // higher (less the hidden rim of its bottom).
  EXPECT_GT(r.lift_contact_grown, 100);
  EXPECT_EQ(r.lift_contact_support, 0);
  EXPECT_GT(r.lift_low_rise_m, 0.08) << r.message;
  EXPECT_LT(r.lift_low_rise_m, 0.11) << r.message;
}

// The contact test's evidence (liftContact) on frames rendered with the can where the test puts
// it: standing where it was (the jaws around it, no lift), the surface grown from the jaws runs
// down its side onto the table; lying and lifted 10 cm, it is bounded by depth jumps and its low
// point is 10 cm higher (measured 11.2 cm: the lying can's lowest line is hidden); lifted and
// turned 55 deg about the jaws 2 cm from one end, its far end hangs lower: its low point rose
// 6.0 cm, below the 0.7 of the lift the executor asks (at 35 deg: 7.6 cm; at 45: 6.9). With
// planned points on the jaws' half of the can only, the depth change against the frame before
// the lift carries the growth to the far end.
TEST_F(GraspInWorldTest, ContactTestTellsAnObjectClearOfItsSupportFromOneResting) {
  const std::vector<Eigen::Vector3f> standing = verticesW(can_);
  sim::SimRobot robot(*world_);
  sim::SimCamera camera(*world_);
  robot.lookAt(centre_);
  robot.wait(2.0);
  const double step = 0.006, fit = 0.01, band = 0.015;
  // The closing axis: horizontal, across the view (the can lying below lies along the view's x).
  Eigen::Vector3d across_view = camera.capture().X_WC.linear().col(0);
  across_view.z() = 0;
  const Eigen::Vector3d closing = Eigen::Vector3d::UnitZ().cross(across_view.normalized());
  const LiftContact rests =
      liftContact(camera.capture(), nullptr, standing, Eigen::Vector3d::Zero(), centre_, closing, 60.0, 0.02, 0.055, fit, step,
                  0.2, band);
  EXPECT_GT(rests.seeds, 50);
  EXPECT_GE(rests.at_support, 20);
  EXPECT_LT(rests.low_rise_m, band);

  // Lying across the view (along the camera's horizontal x) on the table, where it stood: the
  // camera sees it from the side, both ends in view.
  const RgbdFrame view = camera.capture();
  Eigen::Vector3d across = view.X_WC.linear().col(0);
  across.z() = 0;
  across.normalize();
  const double table_z = centre_.z() - (top_z_ - centre_.z());
  const double half_length = top_z_ - centre_.z();
  Eigen::Isometry3d lying = can_.X_WO;
  lying.linear() =
      Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), across).toRotationMatrix() *
      can_.X_WO.linear();
  auto centreAt = [&](const Eigen::Isometry3d& X) {
    return X * (can_.X_WO.inverse() * centre_);
  };
  lying.translation() += centre_ - centreAt(lying);
  const std::vector<Eigen::Vector3d> vertices = readObj(can_.asset.visual).vertices;
  double low = 1e9;
  for (const Eigen::Vector3d& v : vertices) low = std::min(low, (lying * v).z());
  lying.translation().z() += table_z - low;
  std::vector<Eigen::Vector3f> object_W;
  for (const Eigen::Vector3d& v : vertices) object_W.push_back((lying * v).cast<float>());
  const Eigen::Vector3d lift(0, 0, 0.10);
  // The jaws 2 cm in from one end, the closing axis horizontal across the can.
  const Eigen::Vector3d jaws = centreAt(lying) - (half_length - 0.02) * across + lift;

  Eigen::Isometry3d lifted = lying;
  lifted.translation() += lift;
  world_->setObjectPose(can_.instance, lifted);
  const LiftContact clear =
      liftContact(camera.capture(), nullptr, object_W, lift, jaws, closing, 60.0, 0.02, 0.04, fit, step, 0.2, band);
  EXPECT_GT(clear.seeds, 20);
  EXPECT_EQ(clear.at_support, 0);
  EXPECT_NEAR(clear.low_rise_m, 0.10, 0.015);

  // Turned about the closing axis through the jaws: the far end goes down.
  Eigen::Isometry3d turn = Eigen::Isometry3d::Identity();
  turn.linear() =
      Eigen::AngleAxisd(55.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ().cross(across)).toRotationMatrix();
  turn.translation() = jaws - turn.linear() * jaws;
  world_->setObjectPose(can_.instance, turn * lifted);
  const LiftContact turned =
      liftContact(camera.capture(), nullptr, object_W, lift, jaws, closing, 60.0, 0.02, 0.04, fit, step, 0.2, band);
  EXPECT_GT(turned.seeds, 20);
  EXPECT_GT(turned.grown, 2 * turned.seeds);  // the growth reached the far end
  EXPECT_LT(turned.low_rise_m, 0.7 * lift.z());
  EXPECT_GT(turned.low_rise_m, 0.02);
  // Planned points on the jaws' half only (a partial segmentation): the turned poses of that
  // half do not reach the far end, the depth change the lift made there does.
  std::vector<Eigen::Vector3f> near_half;
  for (const Eigen::Vector3f& p : object_W)
    if ((p.cast<double>() - centreAt(lying)).dot(across) < 0.0) near_half.push_back(p);
  world_->setObjectPose(can_.instance, lying);
  const RgbdFrame closed = camera.capture();
  world_->setObjectPose(can_.instance, turn * lifted);
  const RgbdFrame after_turn = camera.capture();
  const LiftContact half_alone = liftContact(after_turn, nullptr, near_half, lift, jaws, closing,
                                             60.0, 0.02, 0.04, fit, step, 0.2, band);
  const LiftContact half_changed = liftContact(after_turn, &closed, near_half, lift, jaws, closing,
                                               60.0, 0.02, 0.04, fit, step, 0.2, band);
  EXPECT_GT(half_changed.grown, half_alone.grown);
  EXPECT_LT(half_changed.low_rise_m, half_alone.low_rise_m - 0.01);  // measured 6.8 / 8.1 cm
  ::testing::Test::RecordProperty("half_alone_low_rise_m", std::to_string(half_alone.low_rise_m));
  ::testing::Test::RecordProperty("half_changed_low_rise_m", std::to_string(half_changed.low_rise_m));
  ::testing::Test::RecordProperty("clear_low_rise_m", std::to_string(clear.low_rise_m));
  ::testing::Test::RecordProperty("turned_low_rise_m", std::to_string(turned.low_rise_m));

  EXPECT_EQ(liftContact(RgbdFrame{}, nullptr, object_W, lift, jaws, closing, 60.0, 0.02, 0.055, fit, step, 0.2, band).grown, 0);
  GraspExecutorConfig bad;
  bad.lift_min_low_rise_fraction = 1.5;
  EXPECT_NE(bad.validate().find("lift_min_low_rise_fraction"), std::string::npos);
  bad = GraspExecutorConfig{};
  bad.lift_contact_max_step_m = 0.0;
  EXPECT_NE(bad.validate().find("lift_contact_max_step_m"), std::string::npos);
}

// Jaws that hold something the planned points do not follow: the grasp closes on the soup can,
// but the points it was planned on are the master chef can's beside it, which stays on the
// table. The lift check finds them where they were, the hand sets the soup can down and lets go.
TEST_F(GraspInWorldTest, AnObjectThatDidNotRiseWithTheHandIsSetDownAndReported) {
  build(0.0, 0.0, {"002_master_chef_can"});
  ASSERT_EQ(world_->objects()[0].asset.id, "005_tomato_soup_can");
  sim::SimRobot robot(*world_);
  sim::SimCamera camera(*world_);
  GraspTarget t = target(0.0);
  t.object_W = verticesW(world_->objects()[1]);
  const GraspExecutionResult r = executeGrasp(robot, camera, world_->handGeometry(), t);
  EXPECT_EQ(r.outcome, GraspExecutionResult::Outcome::kNotLifted) << r.message;
  EXPECT_GT(r.lift_stayed_points, 20);
  EXPECT_NE(r.message.find("did not rise"), std::string::npos);
  EXPECT_LT(std::abs(liftedBy()), 0.01);  // back on the table
  EXPECT_GT(world_->gripperWidth(), 0.08);  // let go
  GraspExecutorConfig off;
  off.verify_lift = false;
  EXPECT_TRUE(off.validate().empty());
  off.lift_max_stayed_share = 1.0;
  EXPECT_NE(off.validate().find("lift_max_stayed_share"), std::string::npos);
}

// A 1.5 cm / 2 deg calibration error and an approach that meets nothing: with the tracked
// strategy the tracker's measured error puts the hand onto the planned grasp before the jaws
// close (GraspExecutorConfig::correct_before_close); without it the jaws close where the error
// put the hand. The can's axis is measured in the true gripper frame after the lift, across the
// pads (x_G; y_G is centred by the closing jaws).
TEST_F(GraspInWorldTest, TheTrackerPutsTheHandOnTheGraspBeforeTheJawsClose) {
  for (const bool correct : {true, false}) {
    SCOPED_TRACE(correct ? "corrected before closing" : "not corrected");
    build(0.015, 2.0);
    const Eigen::Vector3d error_W = world_->calibrationError().translation();
    sim::SimRobot robot(*world_);
    sim::SimCamera camera(*world_);
    GraspExecutorConfig config;
    config.strategy = ReactionStrategy::kTracked;
    config.correct_before_close = correct;
    const GraspTarget t = target(0.0);
    const GraspExecutionResult r = executeGrasp(robot, camera, world_->handGeometry(), t, config);
    ASSERT_EQ(r.outcome, GraspExecutionResult::Outcome::kHeld) << r.message;
    ASSERT_TRUE(r.collisions.empty());
    // The can's axis (its centre at the hand's height) in the true gripper frame.
    const Eigen::Isometry3d X_WG = world_->trueHandPose();
    const Eigen::Isometry3d X_WO = world_->objects()[0].X_WO;
    const Eigen::Vector3d axis_G = X_WG.inverse() * (X_WO * (can_.X_WO.inverse() * centre_));
    const double planned_x = 0.0;  // target(0.0) is on the axis
    if (correct) {
      EXPECT_GT(r.close_correction_frames, 5);
      // The move undid most of the error: the believed hand moved by about the error.
      EXPECT_GT(r.close_correction.translation().norm(), 0.5 * error_W.norm());
      EXPECT_LT(std::abs(axis_G.x() - planned_x), 0.003);
    } else {
      EXPECT_EQ(r.close_correction_frames, 0);
      EXPECT_TRUE(r.close_correction.isApprox(Eigen::Isometry3d::Identity()));
      // Off by about the error (its 1.5 cm and the 2 deg about the hand's frame: measured 21 mm
      // across the pads).
      EXPECT_GT(std::abs(axis_G.x() - planned_x), 0.01);
    }
    EXPECT_GT(liftedBy(), 0.08);
  }
}

TEST_F(GraspInWorldTest, ThumbLandingOnTheCanIsCorrectedTowardsTheThumbAndTheSecondApproachLifts) {
  sim::SimRobot robot(*world_);
  sim::SimCamera camera(*world_);
  GraspExecutorConfig config;
  config.strategy = ReactionStrategy::kTranslate;
  // 2.5 cm towards the finger: the thumb pad (at -4.5 cm + 2.5 cm) lands on the can's top.
  const GraspExecutionResult r =
      executeGrasp(robot, camera, world_->handGeometry(), target(0.025), config);
  ASSERT_EQ(r.collisions.size(), 1u) << r.message;
  EXPECT_EQ(r.collisions[0].colliding_jaw, 0);
  EXPECT_EQ(r.corrections, 1);
  EXPECT_EQ(r.outcome, GraspExecutionResult::Outcome::kHeld) << r.message;
  // The corrected grasp is back on the can's axis.
  const Eigen::Vector3d d = r.X_WG_final.translation() - target(0.0).X_WG.translation();
  EXPECT_LT(d.norm(), 0.002);
  EXPECT_GT(liftedBy(), 0.08);
}

// A plan 2.5 cm off the can with no calibration error: the tracked strategy measures the hand
// where it was sent, so re-sending it there would land the thumb on the can again. It steps
// 1 cm towards the thumb instead (ReactionConfig::tracked_step_m), twice (1.5 cm off still puts
// the thumb on the can: 1.15 cm of room per side), and lifts at 0.5 cm. Without the step
// (tracked_step_below_m = 0) it repeats the approach and gives up.
TEST_F(GraspInWorldTest, TrackedReactionStepsWhenTheHandWasWhereItWasSent) {
  for (const bool step : {true, false}) {
    SCOPED_TRACE(step ? "stepping" : "not stepping");
    build(0.0, 0.0);
    sim::SimRobot robot(*world_);
    sim::SimCamera camera(*world_);
    GraspExecutorConfig config;
    config.strategy = ReactionStrategy::kTracked;
    config.max_corrections = 3;
    if (!step) config.tracked_step_below_m = 0.0;
    const GraspExecutionResult r =
        executeGrasp(robot, camera, world_->handGeometry(), target(0.025), config);
    ASSERT_FALSE(r.collisions.empty()) << r.message;
    EXPECT_EQ(r.collisions[0].colliding_jaw, 0);
    if (step) {
      EXPECT_EQ(r.outcome, GraspExecutionResult::Outcome::kHeld) << r.message;
      EXPECT_EQ(r.corrections, 2);
      for (const GraspCollisionEvent& e : r.collisions) EXPECT_TRUE(e.stepped);
      const Eigen::Vector3d d = r.X_WG_final.translation() - target(0.0).X_WG.translation();
      EXPECT_NEAR(d.norm(), 0.005, 0.003);
      EXPECT_GT(liftedBy(), 0.08);
    } else {
      EXPECT_EQ(r.outcome, GraspExecutionResult::Outcome::kGaveUp) << r.message;
      for (const GraspCollisionEvent& e : r.collisions) EXPECT_FALSE(e.stepped);
    }
  }
}

// The object check after a collision: the can's own points agree with a frame of the can; after
// the can was moved 20 cm away, most of them see through to the table behind (measured 0.80: the
// points of its lowest 2 cm lie within object_gone_m of the table).
TEST_F(GraspInWorldTest, ContradictedShareTellsWhetherTheObjectIsStillThere) {
  sim::SimRobot robot(*world_);
  sim::SimCamera camera(*world_);
  std::vector<Eigen::Vector3f> can;
  for (const Eigen::Vector3d& v : readObj(can_.asset.visual).vertices)
    can.push_back((can_.X_WO * v).cast<float>());
  robot.lookAt(centre_);
  robot.wait(2.0);
  const double there = contradictedShare(camera.capture(), can, 0.02);
  EXPECT_GE(there, 0.0);
  EXPECT_LT(there, 0.05);
  Eigen::Isometry3d away = can_.X_WO;
  away.translation().y() += 0.20;
  world_->setObjectPose(can_.instance, away);
  world_->step(10);
  EXPECT_GT(contradictedShare(camera.capture(), can, 0.02), 0.7);
  RgbdFrame empty;
  EXPECT_EQ(contradictedShare(empty, can, 0.02), -1.0);
}

TEST_F(GraspInWorldTest, GraspBesideTheCanClosesOnNothingAndReportsIt) {
  sim::SimRobot robot(*world_);
  sim::SimCamera camera(*world_);
  GraspTarget t = target(0.0);
  t.X_WG.translation() += 0.15 * t.X_WG.linear().col(0);  // 15 cm beside the can
  t.X_WG_pregrasp.translation() += 0.15 * t.X_WG.linear().col(0);
  const GraspExecutionResult r = executeGrasp(robot, camera, world_->handGeometry(), t);
  EXPECT_EQ(r.outcome, GraspExecutionResult::Outcome::kClosedOnNothing) << r.message;
  EXPECT_NE(r.message.find("nothing"), std::string::npos);
  EXPECT_LT(std::abs(liftedBy()), 0.005);
}

}  // namespace
}  // namespace nudge::robot
