// Hand tracking by particle filter (thesis §5.1.1) in the simulated world, against the world's
// ground truth (the tests may read World::trueHandPose(); the tracker sees only frames and
// proprioception, SimRobot::sense()). One world for all tests, with the scene's calibration error
// set to 2 cm / 5 deg (believed = true * E, SimRobot): the tracker converges from it within 5
// frames to 5 mm / 2 deg and keeps that while the hand moves; its mask covers the rendered hand;
// a hand out of view, a black frame and unusable frames are reported, never thrown.

#include "nudge/collision/hand_tracker.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "nudge/core/check.hpp"
#include "nudge/core/pose.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/sim/sim_robot.hpp"
#include "nudge/sim/world.hpp"
#include "support/shared_paths.hpp"

namespace nudge::collision {
namespace {

/// Position [m] and rotation [deg] error of an estimate against the truth; the rotation also
/// split into the tilt of the approach axis z and the turn about it.
struct PoseError {
  double position_m = 0;
  double rotation_deg = 0;
  double tilt_deg = 0;
  double turn_deg = 0;
};

PoseError poseError(const Eigen::Isometry3d& estimate, const Eigen::Isometry3d& truth) {
  const Eigen::Matrix3d R = truth.linear().transpose() * estimate.linear();  // in G's axes
  const double tilt = std::acos(std::clamp(R(2, 2), -1.0, 1.0));
  // The turn about z that remains after the shortest rotation taking z to R z.
  const Eigen::Matrix3d tilt_R =
      Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), R.col(2)).toRotationMatrix();
  return {(estimate.translation() - truth.translation()).norm(), rotationAngleDeg(R),
          tilt * 180.0 / M_PI, rotationAngleDeg(tilt_R.transpose() * R)};
}

class HandTrackerTest : public ::testing::Test {
 protected:
  /// Three YCB objects spread on the table (a red box and a blue pitcher among them: colour
  /// distractors for the marker and the pads), calibration error 2 cm / 5 deg in a direction
  /// drawn from the seed.
  static void SetUpTestSuite() {
    sim::SceneConfig c;
    c.seed = 4;
    c.objects_dir = test::ycbDir();
    c.count = 3;
    c.layout = sim::Layout::kSpread;
    c.calibration_error_m = 0.02;
    c.calibration_error_deg = 5.0;
    world_ = sim::World::create(c);
  }
  static void TearDownTestSuite() { world_.reset(); }
  void TearDown() override { EXPECT_EQ(world_->warningCount(), 0); }

  /// The true hand pose of test pose `k`: fingers down 10-20 cm above the table around the heap
  /// centre, turned about the vertical by up to 45 deg and tilted by up to 17 deg, jaws 3-9 cm
  /// apart (drawn from Rng(77 k), as the poses the defaults were tuned on).
  static Eigen::Isometry3d testPose(int k, double* width_m) {
    Rng rng(77 * static_cast<std::uint64_t>(k));
    Eigen::Isometry3d X = world_->environment().hand_park_W;
    X.translation() =
        world_->environment().heap_center_W +
        Eigen::Vector3d(rng.uniform(-0.15, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(0.1, 0.2));
    X.linear() = Eigen::AngleAxisd(rng.uniform(-0.8, 0.8), Eigen::Vector3d::UnitZ()) *
                 Eigen::AngleAxisd(rng.uniform(-0.3, 0.3), Eigen::Vector3d::UnitY()) *
                 Eigen::AngleAxisd(rng.uniform(-0.3, 0.3), Eigen::Vector3d::UnitX()) * X.linear();
    *width_m = rng.uniform(0.03, 0.09);
    return X;
  }

  /// Puts the hand at X_WG_true with the jaws at width_m (test setup: a teleport), points the
  /// head at the palm and lets head and servos settle.
  static void placeHand(const Eigen::Isometry3d& X_WG_true, double width_m) {
    world_->setGripperTarget(width_m);
    world_->resetHand(X_WG_true);
    double pan = 0, tilt = 0;
    world_->lookAtAngles(X_WG_true * Eigen::Vector3d(0, 0, -0.10), &pan, &tilt);
    world_->setHeadTarget(pan, tilt);
    world_->step(500);  // 2 s: the head turns at 0.8 rad/s
  }

  /// Tracks `frames` fresh frames of the still hand from reset(); returns the errors per frame.
  static std::vector<PoseError> trackStill(HandTracker& tracker, int frames,
                                           std::vector<HandTrackResult>* results = nullptr) {
    sim::SimRobot robot(*world_);
    const robot::Proprioception p0 = robot.sense();
    tracker.reset(p0.X_WG, p0.gripper_width_m);
    std::vector<PoseError> errors;
    for (int k = 0; k < frames; ++k) {
      const robot::Proprioception p = robot.sense();
      const HandTrackResult r = tracker.update(world_->captureFrame(), p.X_WG, p.gripper_width_m);
      EXPECT_EQ(r.status, HandTrackStatus::kTracked) << "frame " << k << ": " << r.message;
      errors.push_back(poseError(r.X_WG, world_->trueHandPose()));
      if (results != nullptr) results->push_back(r);
    }
    return errors;
  }

  static std::unique_ptr<sim::World> world_;
};

std::unique_ptr<sim::World> HandTrackerTest::world_;

// The rating function alone (§5.1.1's p(z|s)): the true configuration rates higher than the
// configuration moved by 5 mm along any axis of G or turned by 3 deg about any axis through the
// marker, in a frame of the scene.
TEST_F(HandTrackerTest, TrueConfigurationRatesAboveOffsetOnes) {
  double width = 0;
  placeHand(testPose(5, &width), width);
  const RgbdFrame frame = world_->captureFrame();
  const Eigen::Isometry3d truth = world_->trueHandPose();
  const HandTrackerConfig config;
  auto rating = [&](const Eigen::Isometry3d& X) {
    const HandCues q = rateHandConfiguration(config, frame, X, world_->gripperWidth());
    return config.weight_marker * q.marker + config.weight_blue_count * q.blue_count +
           config.weight_blue_coverage * q.blue_coverage + config.weight_edge * q.edge +
           config.weight_edge_direction * q.edge_direction + config.weight_depth * q.depth;
  };
  const HandCues at_truth = rateHandConfiguration(config, frame, truth, world_->gripperWidth());
  // The marker is found and the pads are blue where the model puts them.
  EXPECT_GT(at_truth.marker, 0.7);
  EXPECT_GT(at_truth.blue_coverage, 0.85);
  const double best = rating(truth);
  const Eigen::Vector3d m = config.hand.marker_p_G;
  for (int axis = 0; axis < 3; ++axis) {
    for (double sign : {-1.0, 1.0}) {
      Eigen::Isometry3d D = Eigen::Isometry3d::Identity();
      D.translation() = sign * 0.005 * Eigen::Vector3d::Unit(axis);
      EXPECT_LT(rating(truth * D), best) << "moved along " << axis << " by " << sign * 5 << " mm";
      D.linear() = Eigen::AngleAxisd(sign * 3.0 * M_PI / 180.0, Eigen::Vector3d::Unit(axis))
                       .toRotationMatrix();
      D.translation() = m - D.linear() * m;  // about the marker
      EXPECT_LT(rating(truth * D), best) << "turned about " << axis << " by " << sign * 3 << " deg";
    }
  }
}

// From proprioception with the 2 cm / 5 deg calibration error, in three hand poses (one of them
// seen along the closing axis, one jaw hiding the other): within 5 frames (frame index <= 4) the
// estimate is within 5 mm / 2 deg of the truth and stays there until frame 8, with a median of
// at most 2 mm / 1 deg over frames 5-8; the estimated offset is the calibration error's inverse
// and the fingertips are where the true ones are.
TEST_F(HandTrackerTest, ConvergesFromA2cm5degCalibrationErrorWithin5Frames) {
  const Eigen::Isometry3d E = world_->calibrationError();
  ASSERT_NEAR(E.translation().norm(), 0.02, 1e-9);
  ASSERT_NEAR(rotationAngleDeg(E.linear()), 5.0, 1e-6);
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return 0.5 * (v[(v.size() - 1) / 2] + v[v.size() / 2]);
  };
  for (int pose : {4, 6, 7}) {
    double width = 0;
    placeHand(testPose(pose, &width), width);
    HandTracker tracker;
    std::vector<HandTrackResult> results;
    const std::vector<PoseError> errors = trackStill(tracker, 8, &results);
    int converged = -1;  // first frame from which every later one is within 5 mm / 2 deg
    for (int k = static_cast<int>(errors.size()) - 1; k >= 0; --k) {
      const PoseError& e = errors[static_cast<std::size_t>(k)];
      if (e.position_m > 0.005 || e.rotation_deg > 2.0) break;
      converged = k;
    }
    std::vector<double> late_m, late_deg;
    for (std::size_t k = 4; k < errors.size(); ++k) {
      late_m.push_back(errors[k].position_m);
      late_deg.push_back(errors[k].rotation_deg);
    }
    std::printf(
        "  pose %d: errors per frame (mm / deg = tilt of the approach axis + turn about it):",
        pose);
    for (const PoseError& e : errors)
      std::printf(" %.1f/%.1f(%.1f+%.1f)", 1000 * e.position_m, e.rotation_deg, e.tilt_deg,
                  e.turn_deg);
    std::printf("; within 5 mm / 2 deg from frame %d on; frames 5-8: median %.1f mm / %.2f deg\n",
                converged, 1000 * median(late_m), median(late_deg));
    EXPECT_GE(converged, 0) << "pose " << pose;
    EXPECT_LE(converged, 4) << "pose " << pose;
    EXPECT_LT(median(late_m), 0.002) << "pose " << pose;
    EXPECT_LT(median(late_deg), 1.0) << "pose " << pose;
    // The offset X_GbG is the calibration correction E^-1 (X_WG_true = X_WG_believed * E^-1).
    const HandTrackResult& last = results.back();
    const PoseError offset = poseError(last.X_GbG, E.inverse());
    EXPECT_LT(offset.position_m, 0.005) << "pose " << pose;
    EXPECT_LT(offset.rotation_deg, 2.0) << "pose " << pose;
    // Fingertip centres in W and in the image against the true ones.
    const Eigen::Isometry3d truth = world_->trueHandPose();
    const Eigen::Isometry3d X_CW = world_->cameraPose().inverse();
    for (int jaw = 0; jaw < 2; ++jaw) {
      const Eigen::Vector3d tip =
          truth * tracker.config().hand.fingertipCenter(jaw, world_->gripperWidth());
      const std::size_t j = static_cast<std::size_t>(jaw);
      EXPECT_LT((last.fingertip_W[j] - tip).norm(), 0.005) << "pose " << pose << " jaw " << jaw;
      ASSERT_TRUE(last.fingertip_in_image[j]);
      const auto uv = world_->cameraModel().project(X_CW * tip);
      ASSERT_TRUE(uv.has_value());
      EXPECT_LT((last.fingertip_px[j] - *uv).norm(), 5.0) << "pose " << pose << " jaw " << jaw;
    }
    EXPECT_TRUE(last.marker_detected);
    EXPECT_GT(last.confidence, 0.6) << last.message;
    EXPECT_NEAR(last.width_m, world_->gripperWidth(), 0.005);
  }
}

// §5.1.1: "the relative hand motion since the last iteration is applied" to the particles. The
// hand moves 4 cm in a straight line at 0.1 m/s (33 ms, 3.3 mm per frame) after the filter
// converged; every frame of the move stays within 5 mm / 2 deg.
TEST_F(HandTrackerTest, FollowsAMovingHand) {
  double width = 0;
  const Eigen::Isometry3d start = testPose(6, &width);
  placeHand(start, width);
  HandTracker tracker;
  trackStill(tracker, 4);
  sim::SimRobot robot(*world_);
  Eigen::Isometry3d target = start;
  const Eigen::Vector3d step_W(0.0025, 0.002, -0.001);  // 3.3 mm per frame
  const int steps_per_frame = static_cast<int>(std::lround(1.0 / 30.0 / world_->timestep()));
  double worst_m = 0, worst_deg = 0;
  for (int k = 0; k < 12; ++k) {
    target.translation() += step_W;
    world_->setHandTarget(target);
    world_->step(steps_per_frame);
    const robot::Proprioception p = robot.sense();
    const HandTrackResult r = tracker.update(world_->captureFrame(), p.X_WG, p.gripper_width_m);
    ASSERT_EQ(r.status, HandTrackStatus::kTracked) << "frame " << k << ": " << r.message;
    const PoseError e = poseError(r.X_WG, world_->trueHandPose());
    worst_m = std::max(worst_m, e.position_m);
    worst_deg = std::max(worst_deg, e.rotation_deg);
  }
  const double moved = (world_->trueHandPose().translation() - start.translation()).norm();
  std::printf("  hand moved %.1f mm; worst error while moving %.1f mm / %.2f deg\n", 1000 * moved,
              1000 * worst_m, worst_deg);
  EXPECT_GT(moved, 0.03);
  EXPECT_LT(worst_m, 0.005);
  EXPECT_LT(worst_deg, 2.0);
}

// The mask of the tracked hand covers the hand's rendered pixels (those whose depth changes when
// the hand is taken out of the scene): at least 98 % of them, with at most as many other pixels
// (the dilation and the model's simplifications) as hand pixels.
TEST_F(HandTrackerTest, HandMaskCoversTheRenderedHand) {
  double width = 0;
  const Eigen::Isometry3d pose = testPose(4, &width);
  placeHand(pose, width);
  HandTracker tracker;
  std::vector<HandTrackResult> results;
  trackStill(tracker, 4, &results);
  const cv::Mat mask = results.back().hand_mask;
  ASSERT_EQ(mask.type(), CV_8UC1);
  ASSERT_EQ(mask.cols, world_->cameraModel().width);
  ASSERT_EQ(mask.rows, world_->cameraModel().height);
  cv::Mat color, with_hand, without_hand;
  world_->renderIdeal(0, &color, &with_hand);
  const Eigen::Isometry3d truth = world_->trueHandPose();
  world_->resetHand(world_->environment().hand_park_W);  // out of view
  world_->renderIdeal(0, &color, &without_hand);
  world_->resetHand(truth);
  int hand = 0, covered = 0, extra = 0;
  for (int v = 0; v < mask.rows; ++v) {
    for (int u = 0; u < mask.cols; ++u) {
      const float a = with_hand.at<float>(v, u), b = without_hand.at<float>(v, u);
      const bool is_hand = a > 0 && (b <= 0 || a < b - 0.003f);
      const bool in_mask = mask.at<unsigned char>(v, u) != 0;
      hand += is_hand;
      covered += is_hand && in_mask;
      extra += !is_hand && in_mask;
    }
  }
  std::printf("  hand pixels %d, covered %.2f %%, mask pixels outside the hand %d\n", hand,
              100.0 * covered / std::max(1, hand), extra);
  ASSERT_GT(hand, 5000);
  EXPECT_GE(static_cast<double>(covered) / hand, 0.98);
  EXPECT_LE(extra, hand);
}

// A hand whose believed pose is the parking pose, beside and behind the head, is out of view.
TEST_F(HandTrackerTest, HandOutsideTheImageIsReportedNotInView) {
  world_->resetHand(world_->environment().hand_park_W * world_->calibrationError().inverse());
  world_->step(50);
  sim::SimRobot robot(*world_);
  const robot::Proprioception p = robot.sense();
  HandTracker tracker;
  const HandTrackResult r = tracker.update(world_->captureFrame(), p.X_WG, p.gripper_width_m);
  EXPECT_EQ(r.status, HandTrackStatus::kNotInView) << r.message;
  EXPECT_FALSE(r.fingertip_in_image[0]);
  EXPECT_FALSE(r.fingertip_in_image[1]);
  ASSERT_FALSE(r.hand_mask.empty());
  EXPECT_EQ(cv::countNonZero(r.hand_mask), 0);
  EXPECT_TRUE(r.X_WG.isApprox(p.X_WG, 1e-12));  // the prediction: nothing tracked yet
}

// A black frame (the camera's shutter closed, no depth) loses the hand; the next good frames
// restart the filter from proprioception and the marker and track it again.
TEST_F(HandTrackerTest, BlackFrameIsLostAndTrackingRestarts) {
  double width = 0;
  placeHand(testPose(7, &width), width);
  HandTracker tracker;
  trackStill(tracker, 3);
  sim::SimRobot robot(*world_);
  const robot::Proprioception p = robot.sense();
  RgbdFrame black = world_->captureFrame();
  black.color.setTo(cv::Scalar::all(0));
  black.depth_m.setTo(0.0f);
  const HandTrackResult lost = tracker.update(black, p.X_WG, p.gripper_width_m);
  EXPECT_TRUE(lost.status == HandTrackStatus::kLost || lost.status == HandTrackStatus::kBadFrame)
      << toString(lost.status) << ": " << lost.message;
  EXPECT_LT(lost.confidence, 0.1);
  EXPECT_FALSE(lost.marker_detected);
  EXPECT_FALSE(tracker.initialized());  // restarts from proprioception on the next frame
  HandTrackResult r;
  for (int k = 0; k < 5; ++k) r = tracker.update(world_->captureFrame(), p.X_WG, p.gripper_width_m);
  EXPECT_EQ(r.status, HandTrackStatus::kTracked) << r.message;
  EXPECT_EQ(r.frames_tracked, 5);
  const PoseError e = poseError(r.X_WG, world_->trueHandPose());
  std::printf("  5 frames after the black one: error %.1f mm / %.2f deg\n", 1000 * e.position_m,
              e.rotation_deg);
  EXPECT_LT(e.position_m, 0.005);
  EXPECT_LT(e.rotation_deg, 2.0);
}

// Frames the tracker cannot read are reported as kBadFrame with the reason, never thrown, and
// leave the state alone; a consistent frame of another size (half resolution, intrinsics halved)
// is tracked.
TEST_F(HandTrackerTest, FramesOfAnotherSizeOrBrokenFramesAreReportedNeverThrown) {
  double width = 0;
  placeHand(testPose(6, &width), width);
  HandTracker tracker;
  trackStill(tracker, 4);
  sim::SimRobot robot(*world_);
  const robot::Proprioception p = robot.sense();
  const RgbdFrame good = world_->captureFrame();

  std::vector<std::pair<std::string, RgbdFrame>> broken;
  broken.emplace_back("empty", RgbdFrame{});
  RgbdFrame f = good;
  cv::resize(good.color, f.color, cv::Size(320, 240));
  broken.emplace_back("colour of another size than the camera", f);
  f = good;
  cv::resize(good.depth_m, f.depth_m, cv::Size(320, 240));
  broken.emplace_back("depth of another size", f);
  f = good;
  cv::cvtColor(good.color, f.color, cv::COLOR_BGR2GRAY);
  broken.emplace_back("grey colour image", f);
  f = good;
  f.camera.fx = -1;
  broken.emplace_back("bad intrinsics", f);
  f = good;
  f.pose_known = false;
  broken.emplace_back("unknown camera pose", f);
  for (const auto& [what, frame] : broken) {
    HandTrackResult r;
    EXPECT_NO_THROW(r = tracker.update(frame, p.X_WG, p.gripper_width_m)) << what;
    EXPECT_EQ(r.status, HandTrackStatus::kBadFrame) << what;
    EXPECT_NE(r.message.find("bad frame"), std::string::npos) << what << ": " << r.message;
    EXPECT_TRUE(r.hand_mask.empty()) << what;
  }
  // The state survived: the next good frame is tracked as before.
  const HandTrackResult again = tracker.update(good, p.X_WG, p.gripper_width_m);
  EXPECT_EQ(again.status, HandTrackStatus::kTracked) << again.message;
  EXPECT_LT(poseError(again.X_WG, world_->trueHandPose()).position_m, 0.005);

  // Half resolution with consistent intrinsics: a valid frame of another size.
  RgbdFrame half = good;
  cv::resize(good.color, half.color, cv::Size(320, 240), 0, 0, cv::INTER_AREA);
  cv::resize(good.depth_m, half.depth_m, cv::Size(320, 240), 0, 0, cv::INTER_NEAREST);
  half.camera.width = 320;
  half.camera.height = 240;
  half.camera.fx *= 0.5;
  half.camera.fy *= 0.5;
  half.camera.cx = (good.camera.cx + 0.5) * 0.5 - 0.5;
  half.camera.cy = (good.camera.cy + 0.5) * 0.5 - 0.5;
  HandTrackResult r;
  ASSERT_NO_THROW(r = tracker.update(half, p.X_WG, p.gripper_width_m));
  EXPECT_EQ(r.status, HandTrackStatus::kTracked) << r.message;
  EXPECT_EQ(r.hand_mask.cols, 320);
  EXPECT_EQ(r.hand_mask.rows, 240);
  const PoseError e = poseError(r.X_WG, world_->trueHandPose());
  std::printf("  half resolution: error %.1f mm / %.2f deg\n", 1000 * e.position_m, e.rotation_deg);
  EXPECT_LT(e.position_m, 0.005);
  EXPECT_LT(e.rotation_deg, 2.0);
}

// Same seed, same frames, same proprioception: bit-identical results.
TEST_F(HandTrackerTest, SameSeedAndFramesGiveIdenticalResults) {
  double width = 0;
  placeHand(testPose(5, &width), width);
  sim::SimRobot robot(*world_);
  const robot::Proprioception p = robot.sense();
  std::vector<RgbdFrame> frames;
  for (int k = 0; k < 3; ++k) frames.push_back(world_->captureFrame());
  HandTracker a, b;
  for (const RgbdFrame& f : frames) {
    const HandTrackResult ra = a.update(f, p.X_WG, p.gripper_width_m);
    const HandTrackResult rb = b.update(f, p.X_WG, p.gripper_width_m);
    EXPECT_TRUE(ra.X_WG.isApprox(rb.X_WG, 0.0));
    EXPECT_EQ(ra.width_m, rb.width_m);
    EXPECT_EQ(cv::norm(ra.hand_mask, rb.hand_mask, cv::NORM_INF), 0.0);
  }
  // reset() restarts the random stream.
  a.reset(p.X_WG, p.gripper_width_m);
  b.reset(p.X_WG, p.gripper_width_m);
  EXPECT_TRUE(a.update(frames[0], p.X_WG, p.gripper_width_m)
                  .X_WG.isApprox(b.update(frames[0], p.X_WG, p.gripper_width_m).X_WG, 0.0));
}

// Config and argument errors are thrown at the entry point, naming field, value and constraint.
TEST(HandTrackerConfig, ValidateNamesFieldValueAndConstraint) {
  EXPECT_EQ(HandTrackerConfig{}.validate(), "");
  HandTrackerConfig c;
  c.num_particles = 1;
  EXPECT_EQ(c.validate(), "HandTrackerConfig.num_particles = 1 must be in [2, 100000]");
  EXPECT_THROW(HandTracker{c}, Error);
  c = HandTrackerConfig{};
  c.survival_rate = 1.5;
  EXPECT_NE(c.validate().find("survival_rate = 1.5 must be in (0, 1)"), std::string::npos);
  c = HandTrackerConfig{};
  c.hand.marker_radius_m = -0.01;
  EXPECT_EQ(c.validate(),
            "HandTrackerConfig.hand: HandModel.marker_radius_m = -0.01 must be finite and > 0");
  c = HandTrackerConfig{};
  c.weight_marker = c.weight_blue_count = c.weight_blue_coverage = c.weight_edge =
      c.weight_edge_direction = c.weight_depth = 0.0;
  EXPECT_NE(c.validate().find("must be > 0"), std::string::npos) << c.validate();
  try {
    HandTrackerConfig bad;
    bad.hue_tolerance_deg = 120;
    HandTracker tracker(bad);
    FAIL() << "expected nudge::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("hue_tolerance_deg = 120"), std::string::npos) << e.what();
  }
  HandTracker tracker;
  EXPECT_THROW(tracker.reset(Eigen::Isometry3d::Identity(), -0.01), Error);
  Eigen::Isometry3d nan_pose = Eigen::Isometry3d::Identity();
  nan_pose.translation().x() = std::nan("");
  EXPECT_THROW(tracker.update(RgbdFrame{}, nan_pose, 0.05), Error);
}

// drawHandMask: a hand 50 cm in front of the camera, seen from the side (fingers pointing down
// the image, jaws left and right) covers both pads and the palm above them but not the gap between
// the jaws; behind the camera it draws nothing.
TEST(HandTrackerMask, DrawHandMaskProjectsTheModelAndClipsBehindTheCamera) {
  const HandModel hand;
  const CameraModel cam;  // 640 x 480, f = 525 px
  Eigen::Isometry3d X_CG = Eigen::Isometry3d::Identity();
  X_CG.linear() << 0, 1, 0,  // G's x along C's z, G's y along C's x, G's z along C's y
      0, 0, 1,               //
      1, 0, 0;
  X_CG.translation() = Eigen::Vector3d(0, 0, 0.5);
  const cv::Mat mask = drawHandMask(hand, cam, X_CG, 0.06, 0);
  ASSERT_EQ(mask.type(), CV_8UC1);
  ASSERT_EQ(mask.size(), cv::Size(640, 480));
  // Pad centres at y_G = +-(3 + 0.7) cm: u = 319.5 -+ 525 * 0.037 / 0.5 = 280.65, 358.35.
  EXPECT_EQ(mask.at<unsigned char>(240, 281), 255);
  EXPECT_EQ(mask.at<unsigned char>(240, 358), 255);
  EXPECT_EQ(mask.at<unsigned char>(240, 320), 0);  // between the jaws
  // Palm centre at z_G = -0.112: v = 239.5 - 525 * 0.112 / 0.5 = 121.9.
  EXPECT_EQ(mask.at<unsigned char>(122, 320), 255);
  EXPECT_EQ(mask.at<unsigned char>(20, 20), 0);
  const cv::Mat dilated = drawHandMask(hand, cam, X_CG, 0.06, 5);
  EXPECT_GT(cv::countNonZero(dilated), cv::countNonZero(mask));
  EXPECT_EQ(dilated.at<unsigned char>(240, 281 - 11), 255);  // pad half-width 7.4 px, + 5
  X_CG.translation() = Eigen::Vector3d(0, 0, -0.5);
  EXPECT_EQ(cv::countNonZero(drawHandMask(hand, cam, X_CG, 0.06, 5)), 0);
}

}  // namespace
}  // namespace nudge::collision
