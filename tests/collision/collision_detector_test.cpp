// Tests of the visual collision detection of thesis §5.1.3, its F/T fusion and the collision
// localization of §5.2.1: synthetic flow fields of a moving head camera (translation, rotation
// plus zoom, an exact pan homography) with seeded noise, with and without a small patch in the
// window in front of the hand that moves differently; the reported states for bad frames; and
// an end-to-end check on real DIS/Farneback flow of a rendered textured scene.

#include "nudge/collision/collision_detector.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <functional>
#include <numbers>
#include <opencv2/imgproc.hpp>

#include "nudge/collision/optical_flow.hpp"
#include "nudge/core/check.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/sim/textures.hpp"

namespace nudge::collision {
namespace {

constexpr int kW = 640, kH = 480;
constexpr double kFx = 579.4;  // the simulated head camera (docs/architecture.md)

using FlowFn = std::function<Eigen::Vector2d(double u, double v)>;

/// Flow field of `fn` with i.i.d. Gaussian noise of `sigma` px per component.
cv::Mat field(const FlowFn& fn, double sigma, std::uint64_t seed) {
  Rng rng(seed);
  cv::Mat flow(kH, kW, CV_32FC2);
  for (int v = 0; v < kH; ++v) {
    for (int u = 0; u < kW; ++u) {
      const Eigen::Vector2d f = fn(u, v);
      flow.at<cv::Vec2f>(v, u) = cv::Vec2f(static_cast<float>(f.x() + sigma * rng.normal()),
                                           static_cast<float>(f.y() + sigma * rng.normal()));
    }
  }
  return flow;
}

/// Ego-motion fields of a head camera.
FlowFn translation(double dx, double dy) {
  return [=](double, double) { return Eigen::Vector2d(dx, dy); };
}
/// Rotation about the image centre by `deg` and zoom by `zoom` (approach along the view).
FlowFn rotationZoom(double deg, double zoom) {
  const double c = std::cos(deg * std::numbers::pi / 180.0),
               s = std::sin(deg * std::numbers::pi / 180.0);
  return [=](double u, double v) {
    const Eigen::Vector2d p(u - 319.5, v - 239.5);
    const Eigen::Vector2d q = zoom * Eigen::Vector2d(c * p.x() - s * p.y(), s * p.x() + c * p.y());
    return Eigen::Vector2d(q - p);
  };
}
/// The exact image motion of a camera panning by `pan_deg` and tilting by `tilt_deg`: the
/// homography K R K^-1 (not a quadratic field; the model approximates it to first order).
FlowFn panTilt(double pan_deg, double tilt_deg) {
  const Eigen::Matrix3d k = (Eigen::Matrix3d() << kFx, 0, 319.5, 0, kFx, 239.5, 0, 0, 1).finished();
  const Eigen::Matrix3d r =
      (Eigen::AngleAxisd(pan_deg * std::numbers::pi / 180.0, Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(tilt_deg * std::numbers::pi / 180.0, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  const Eigen::Matrix3d h = k * r * k.inverse();
  return [=](double u, double v) {
    const Eigen::Vector3d q = h * Eigen::Vector3d(u, v, 1.0);
    return Eigen::Vector2d(q.x() / q.z() - u, q.y() / q.z() - v);
  };
}

/// The hand scene: the hand point at (320, 260) moving right in the image, an 8 cm object at
/// 60 cm (window of 77 px, spanning x 320..397, y 222..298), thumb tip above and finger tip
/// below the hand point, and the hand and arm (coming from the left) moving with the ego-motion
/// plus their own motion of (4, 0) px.
struct HandScene {
  Eigen::Vector2d hand{320.0, 260.0};
  Eigen::Vector2d motion{1.0, 0.0};
  std::array<Eigen::Vector2d, 2> tips{Eigen::Vector2d(322.0, 238.0), Eigen::Vector2d(322.0, 282.0)};
  cv::Rect arm{150, 236, 175, 48};  // forearm and palm up to the hand point
  cv::Rect thumb{316, 230, 14, 14}, finger{316, 276, 14, 14};
  cv::Mat mask = cv::Mat::zeros(kH, kW, CV_8UC1);
  HandScene() {
    for (const cv::Rect& r : {arm, thumb, finger}) mask(r).setTo(255);
  }
  /// Paints the hand's own motion (ego + (4, 0)) into `flow`: what the ignore mask must hide.
  void paintHand(cv::Mat& flow) const {
    for (int v = 0; v < kH; ++v)
      for (int u = 0; u < kW; ++u)
        if (mask.at<unsigned char>(v, u)) flow.at<cv::Vec2f>(v, u) += cv::Vec2f(4.0f, 0.0f);
  }
  CollisionInput input(const cv::Mat& flow) const {
    CollisionInput in;
    in.flow = flow;
    in.ignore_mask = mask;
    in.hand_px = hand;
    in.hand_motion_px = 30.0 * motion;
    in.window_side_px = collisionWindowSidePx(0.08, 0.6, kFx);
    in.jaw_tips_px = tips;
    return in;
  }
};

/// Adds `delta` to the flow inside `patch` (an object pushed by the hand).
void movePatch(cv::Mat& flow, const cv::Rect& patch, const Eigen::Vector2d& delta) {
  cv::Mat roi = flow(patch);
  roi += cv::Scalar(delta.x(), delta.y());
}

struct EgoCase {
  const char* name;
  FlowFn fn;
};

std::vector<EgoCase> egoCases() {
  return {{"translation", translation(3.0, -2.0)},
          {"rotation_zoom", rotationZoom(0.4, 1.015)},
          {"pan_tilt", panTilt(1.0, -0.6)},
          {"static", translation(0.0, 0.0)}};
}

// Pure ego-motion (with the hand's own motion under the ignore mask) never fires, for every
// field, noise level and seed; the test runs and reports kOk.
TEST(CollisionDetector, PureEgoMotionDoesNotFire) {
  const HandScene scene;
  for (const EgoCase& ego : egoCases()) {
    for (double noise : {0.1, 0.3, 0.6}) {
      for (std::uint64_t seed = 1; seed <= 3; ++seed) {
        cv::Mat flow = field(ego.fn, noise, seed);
        scene.paintHand(flow);
        const CollisionResult r = detectCollision(scene.input(flow));
        EXPECT_EQ(r.vision_status, VisionStatus::kOk) << ego.name << ": " << r.message;
        EXPECT_FALSE(r.vision_collision) << ego.name << " noise " << noise << ": " << r.message;
        EXPECT_FALSE(r.collision);
        EXPECT_EQ(r.source, CollisionSource::kNone);
        EXPECT_EQ(r.colliding_jaw, -1);
        // The ego-motion model explains the field: the residual spread is the noise's (the
        // Rayleigh-median estimate of sigma), floored at 0.15 px.
        EXPECT_NEAR(r.residual_sigma_px, std::max(0.15, noise), 0.05 + 0.15 * noise) << ego.name;
      }
    }
  }
}

// Without the ignore mask the hand's own motion (4 px more than the background, right at the
// window) would be a distinct cluster inside the window — the reason §5.1.3 masks hand and arm.
TEST(CollisionDetector, HandMotionWithoutMaskFires) {
  HandScene scene;  // with jaws of 30x24 px reaching into the window
  scene.thumb = cv::Rect(316, 222, 30, 24);
  scene.finger = cv::Rect(316, 276, 30, 24);
  for (const cv::Rect& r : {scene.thumb, scene.finger}) scene.mask(r).setTo(255);
  cv::Mat flow = field(translation(3.0, -2.0), 0.2, 4);
  // Only the jaws move; the arm moves with the background.
  movePatch(flow, scene.thumb, {4.0, 0.0});
  movePatch(flow, scene.finger, {4.0, 0.0});
  CollisionInput in = scene.input(flow);
  const CollisionResult masked = detectCollision(in);
  EXPECT_EQ(masked.vision_status, VisionStatus::kOk);
  EXPECT_FALSE(masked.vision_collision) << masked.message;
  in.ignore_mask = cv::Mat();
  const CollisionResult bare = detectCollision(in);
  EXPECT_TRUE(bare.vision_collision) << bare.message;
}

struct PatchCase {
  cv::Rect patch;
  int jaw;
};

// A small patch in the window moving differently from the ego-motion fires, for every ego field
// and relative motion from 1.5 px (7.5 noise sigmas; the detector's limit is ~7) to 5 px, and
// the nearest jaw is the one whose fingertip the patch touches (§5.2.1): the thumb above the
// hand point, the finger below it.
TEST(CollisionDetector, PatchInWindowFiresAndLocalizesJaw) {
  const HandScene scene;
  const PatchCase patches[] = {{cv::Rect(332, 222, 44, 28), 0},   // against the thumb
                               {cv::Rect(332, 270, 44, 28), 1}};  // against the finger
  const Eigen::Vector2d deltas[] = {{1.2, -0.9}, {2.0, 1.5}, {-1.5, -4.0}, {5.0, 0.0}};
  std::uint64_t seed = 10;
  for (const EgoCase& ego : egoCases()) {
    for (const PatchCase& pc : patches) {
      for (const Eigen::Vector2d& d : deltas) {
        cv::Mat flow = field(ego.fn, 0.2, ++seed);
        scene.paintHand(flow);
        movePatch(flow, pc.patch, d);
        const CollisionResult r = detectCollision(scene.input(flow));
        ASSERT_EQ(r.vision_status, VisionStatus::kOk) << r.message;
        EXPECT_TRUE(r.vision_collision)
            << ego.name << " delta " << d.transpose() << ": " << r.message;
        if (!r.vision_collision) continue;
        EXPECT_EQ(r.source, CollisionSource::kVision);
        const FlowMotion& c = r.motions[static_cast<size_t>(r.colliding_motion)];
        EXPECT_GT(c.window_fraction, 0.5);
        // The motion is the patch: its relative flow is the patch's, its centroid in it.
        EXPECT_NEAR(c.relative_flow_px.x(), d.x(), 0.25) << ego.name;
        EXPECT_NEAR(c.relative_flow_px.y(), d.y(), 0.25) << ego.name;
        EXPECT_TRUE(pc.patch.contains(
            cv::Point(static_cast<int>(c.centroid_px.x()), static_cast<int>(c.centroid_px.y()))));
        EXPECT_EQ(r.colliding_jaw, pc.jaw) << ego.name << ": " << r.message;
        EXPECT_LT(r.jaw_distance_px[pc.jaw], r.jaw_distance_px[1 - pc.jaw]);
        // The patch touches that fingertip: its nearest usable vector is within the dilated
        // mask (6 px) plus one grid step (8 px) and the grid's offset.
        EXPECT_LT(r.jaw_distance_px[pc.jaw], 24.0);
      }
    }
  }
}

// The same patch outside the window (a moving thing elsewhere in the view) does not fire: most
// of its vectors are outside the window (a_i / n_i ~ 0).
TEST(CollisionDetector, PatchOutsideWindowDoesNotFire) {
  const HandScene scene;
  for (const EgoCase& ego : egoCases()) {
    cv::Mat flow = field(ego.fn, 0.2, 31);
    scene.paintHand(flow);
    movePatch(flow, cv::Rect(60, 60, 60, 50), {3.0, 2.0});
    movePatch(flow, cv::Rect(500, 380, 60, 50), {-2.0, 2.5});
    const CollisionResult r = detectCollision(scene.input(flow));
    EXPECT_EQ(r.vision_status, VisionStatus::kOk);
    EXPECT_FALSE(r.vision_collision) << ego.name << ": " << r.message;
  }
}

// An object larger than the window that moves as a whole (a_i / n_i < 0.5) is not a collision
// under §5.1.3's rule; the same object within the window is.
TEST(CollisionDetector, WindowFractionRule) {
  const HandScene scene;
  cv::Mat flow = field(translation(2.0, 1.0), 0.2, 41);
  movePatch(flow, cv::Rect(330, 120, 260, 300), {3.0, 0.0});  // mostly outside the window
  EXPECT_FALSE(detectCollision(scene.input(flow)).vision_collision);
  flow = field(translation(2.0, 1.0), 0.2, 42);
  movePatch(flow, cv::Rect(332, 230, 60, 60), {3.0, 0.0});
  EXPECT_TRUE(detectCollision(scene.input(flow)).vision_collision);
}

// fraction_region_factor: an object beside the hand that reaches past the window by more than
// its side (a_i / n_i < 0.5 over the whole image) fires when n_i counts only the twice-window
// region about the window's centre (a_i / n_region > 0.5); a motion as large but away from the
// window still does not.
TEST(CollisionDetector, FractionRegionFactor) {
  const HandScene scene;
  CollisionConfig region;
  region.fraction_region_factor = 2.0;
  cv::Mat flow = field(translation(2.0, 1.0), 0.2, 43);
  const cv::Rect big(332, 230, 160, 60);  // the window spans x 320..397
  movePatch(flow, big, {3.0, 0.0});
  const CollisionResult whole = detectCollision(scene.input(flow));
  EXPECT_FALSE(whole.vision_collision) << whole.message;
  const CollisionResult local = detectCollision(scene.input(flow), region);
  EXPECT_TRUE(local.vision_collision) << local.message;
  if (local.vision_collision) {
    const FlowMotion& m = local.motions[static_cast<size_t>(local.colliding_motion)];
    EXPECT_LT(m.n_region, m.n);
    EXPECT_GT(static_cast<double>(m.a) / m.n_region, 0.5);
    EXPECT_LT(static_cast<double>(m.a) / m.n, 0.5);
  }
  flow = field(translation(2.0, 1.0), 0.2, 44);
  movePatch(flow, cv::Rect(60, 60, 160, 60), {3.0, 0.0});
  EXPECT_FALSE(detectCollision(scene.input(flow), region).vision_collision);
  CollisionConfig bad;
  bad.fraction_region_factor = 0.5;
  EXPECT_THROW(detectCollision(scene.input(flow), bad), Error);
}

// Relative motion below the distinctness threshold (0.75 px) does not fire; sigma_r sets it
// higher on noisy flow.
TEST(CollisionDetector, SubThresholdMotionDoesNotFire) {
  const HandScene scene;
  cv::Mat flow = field(translation(3.0, -2.0), 0.1, 51);
  movePatch(flow, cv::Rect(332, 230, 44, 44), {0.4, 0.3});
  const CollisionResult r = detectCollision(scene.input(flow));
  EXPECT_FALSE(r.vision_collision) << r.message;
  EXPECT_DOUBLE_EQ(r.motion_threshold_px, 0.75);
  flow = field(translation(3.0, -2.0), 0.5, 52);
  const CollisionResult noisy = detectCollision(scene.input(flow));
  EXPECT_NEAR(noisy.motion_threshold_px, 3.0 * 0.5, 0.15);
}

// A textured, motionless object in the window on an untextured table: with the texture mask
// its vectors are an island that X-means makes a cluster of its own, entirely inside the window
// (a_i / n_i = 1) but with the ego-motion's flow. It must not fire — and does when the
// distinctness test is switched off, which shows that test is what stops it.
TEST(CollisionDetector, StaticTexturedIslandInWindowDoesNotFire) {
  const HandScene scene;
  cv::Mat valid = cv::Mat::zeros(kH, kW, CV_8UC1);
  valid(cv::Rect(0, 0, kW, 110)).setTo(255);   // the textured wall
  valid(cv::Rect(0, 430, kW, 50)).setTo(255);  // the table's near edge
  valid(cv::Rect(0, 0, 60, kH)).setTo(255);
  valid(cv::Rect(580, 0, 60, kH)).setTo(255);
  valid(cv::Rect(336, 232, 48, 48)).setTo(255);  // the object in the window
  CollisionConfig no_distinctness;
  no_distinctness.min_relative_motion_px = 0.0;
  no_distinctness.min_relative_motion_sigma = 0.0;
  std::uint64_t seed = 300;
  for (const EgoCase& ego : egoCases()) {
    CollisionInput in = scene.input(field(ego.fn, 0.2, ++seed));
    in.valid_mask = valid;
    const CollisionResult r = detectCollision(in);
    EXPECT_EQ(r.vision_status, VisionStatus::kOk);
    EXPECT_FALSE(r.vision_collision) << ego.name << ": " << r.message;
    // Of the island's 36 vectors, clusters entirely in the window (a_i / n_i = 1) with enough
    // vectors to fire are formed, moving with the ego-motion.
    int island = 0;
    for (const FlowCluster& c : r.clusters) {
      if (c.a != c.n || c.n < 6) continue;
      island += c.n;
      EXPECT_LT(c.relative_flow_px.norm(), 0.3) << ego.name;
      EXPECT_FALSE(c.distinct);
    }
    EXPECT_GE(island, 12) << ego.name;
    EXPECT_TRUE(detectCollision(in, no_distinctness).vision_collision) << ego.name;
  }
}

// Under rotation and zoom the thesis's reading (no ego-motion model) sees flow that varies over
// the image as spread: its threshold grows several-fold and a 3 px push goes unseen, while the
// quadratic model explains the field and keeps the 0.75 px threshold.
TEST(CollisionDetector, DominantClusterGoesBlindUnderZoom) {
  const HandScene scene;
  cv::Mat flow = field(rotationZoom(0.4, 1.015), 0.2, 65);
  scene.paintHand(flow);
  movePatch(flow, cv::Rect(332, 222, 44, 28), {3.0, 0.0});
  CollisionConfig dominant;
  dominant.ego_motion = EgoMotionModel::kDominantCluster;
  const CollisionResult rd = detectCollision(scene.input(flow), dominant);
  const CollisionResult rq = detectCollision(scene.input(flow));
  EXPECT_GT(rd.motion_threshold_px, 3.0) << rd.message;
  EXPECT_FALSE(rd.vision_collision) << rd.message;
  EXPECT_DOUBLE_EQ(rq.motion_threshold_px, 0.75);
  EXPECT_TRUE(rq.vision_collision) << rq.message;
}

// The thesis's reading (largest cluster = ego-motion) works for a translating camera.
TEST(CollisionDetector, DominantClusterModelOnTranslation) {
  const HandScene scene;
  CollisionConfig config;
  config.ego_motion = EgoMotionModel::kDominantCluster;
  cv::Mat flow = field(translation(3.0, -2.0), 0.2, 61);
  scene.paintHand(flow);
  CollisionResult r = detectCollision(scene.input(flow), config);
  EXPECT_EQ(r.vision_status, VisionStatus::kOk);
  EXPECT_FALSE(r.vision_collision) << r.message;
  for (double a : r.ego_params) EXPECT_EQ(a, 0.0);
  movePatch(flow, cv::Rect(332, 222, 44, 28), {2.0, 1.0});
  r = detectCollision(scene.input(flow), config);
  EXPECT_TRUE(r.vision_collision) << r.message;
  EXPECT_EQ(r.colliding_jaw, 0);
}

// The quadratic ego-model recovers a pure translation exactly (a0 = dx, a3 = dy, the rest 0).
TEST(CollisionDetector, EgoModelParameters) {
  const HandScene scene;
  const cv::Mat flow = field(translation(3.0, -2.0), 0.0, 1);
  const CollisionResult r = detectCollision(scene.input(flow));
  EXPECT_NEAR(r.ego_params[0], 3.0, 1e-6);
  EXPECT_NEAR(r.ego_params[3], -2.0, 1e-6);
  for (int i : {1, 2, 4, 5, 6, 7}) EXPECT_NEAR(r.ego_params[static_cast<size_t>(i)], 0.0, 1e-6);
  EXPECT_DOUBLE_EQ(r.residual_sigma_px, 0.15);  // the floor: the field is noise-free
  EXPECT_FALSE(r.vision_collision);
}

// F/T fusion: either sensor fires => collision, and the source says which.
TEST(CollisionDetector, ForceTorqueFusion) {
  const HandScene scene;
  cv::Mat still = field(translation(1.0, 0.5), 0.2, 71);
  cv::Mat pushed = still.clone();
  movePatch(pushed, cv::Rect(332, 222, 44, 28), {2.0, 1.0});
  CollisionInput in = scene.input(still);
  EXPECT_EQ(detectCollision(in).source, CollisionSource::kNone);  // no sensor reading
  in.wrist_force_n = 1.0;
  EXPECT_EQ(detectCollision(in).source, CollisionSource::kNone);
  in.wrist_force_n = 10.0;
  CollisionResult r = detectCollision(in);
  EXPECT_TRUE(r.collision);
  EXPECT_TRUE(r.ft_collision);
  EXPECT_FALSE(r.vision_collision);
  EXPECT_EQ(r.source, CollisionSource::kForceTorque);
  EXPECT_EQ(r.colliding_jaw, -1);  // the F/T sensor does not say which jaw
  in.flow = pushed;
  EXPECT_EQ(detectCollision(in).source, CollisionSource::kBoth);
  in.wrist_force_n = 2.0;
  EXPECT_EQ(detectCollision(in).source, CollisionSource::kVision);
  in.wrist_force_n = std::nan("");
  r = detectCollision(in);
  EXPECT_EQ(r.source, CollisionSource::kVision);
  EXPECT_NE(r.message.find("not finite"), std::string::npos) << r.message;
}

// Bad frames give a reported state, never a throw; the F/T test still decides.
TEST(CollisionDetector, ReportedStates) {
  const HandScene scene;
  const cv::Mat good = field(translation(2.0, 1.0), 0.2, 81);
  auto expectState = [&](CollisionInput in, VisionStatus status, const char* what) {
    in.wrist_force_n = 10.0;
    CollisionResult r;
    ASSERT_NO_THROW(r = detectCollision(in)) << what;
    EXPECT_EQ(r.vision_status, status) << what << ": " << r.message;
    EXPECT_FALSE(r.vision_collision) << what;
    EXPECT_EQ(r.source, CollisionSource::kForceTorque) << what;
    EXPECT_FALSE(r.message.empty());
    EXPECT_EQ(r.message.find('\n'), std::string::npos);
    in.wrist_force_n.reset();
    EXPECT_EQ(detectCollision(in).source, CollisionSource::kNone) << what;
  };
  CollisionInput in = scene.input(good);

  CollisionInput empty = in;
  empty.flow = cv::Mat();
  expectState(empty, VisionStatus::kInvalidInput, "empty flow");
  CollisionInput one_channel = in;
  one_channel.flow = cv::Mat(kH, kW, CV_32FC1, cv::Scalar(0));
  expectState(one_channel, VisionStatus::kInvalidInput, "CV_32FC1 flow");
  CollisionInput other_size = in;  // a frame of another size than its mask
  cv::resize(good, other_size.flow, cv::Size(320, 240));
  expectState(other_size, VisionStatus::kInvalidInput, "flow 320x240, mask 640x480");
  CollisionInput bad_valid = in;
  bad_valid.valid_mask = cv::Mat(kH, kW, CV_32FC1, cv::Scalar(1));
  expectState(bad_valid, VisionStatus::kInvalidInput, "valid mask CV_32FC1");
  CollisionInput no_window = in;
  no_window.window_side_px = 0.0;
  expectState(no_window, VisionStatus::kInvalidInput, "window side 0");
  no_window.window_side_px = std::nan("");
  expectState(no_window, VisionStatus::kInvalidInput, "window side NaN");

  CollisionInput zero = in;
  zero.flow = cv::Mat(kH, kW, CV_32FC2, cv::Scalar(0, 0));
  expectState(zero, VisionStatus::kNoMotion, "all-zero flow");

  CollisionInput black = in;  // a black frame: its flow is zero and no pixel has texture
  black.flow = cv::Mat(kH, kW, CV_32FC2, cv::Scalar(0, 0));
  black.valid_mask = cv::Mat::zeros(kH, kW, CV_8UC1);
  expectState(black, VisionStatus::kTooFewVectors, "black frame");
  CollisionInput nan_flow = in;
  nan_flow.flow = cv::Mat(kH, kW, CV_32FC2, cv::Scalar(std::nan(""), 0));
  expectState(nan_flow, VisionStatus::kTooFewVectors, "NaN flow");
  CollisionInput covered = in;  // the hand fills the window
  covered.ignore_mask = cv::Mat::zeros(kH, kW, CV_8UC1);
  covered.ignore_mask(cv::Rect(300, 200, 120, 120)).setTo(255);
  expectState(covered, VisionStatus::kTooFewVectors, "window covered by the hand");

  for (const Eigen::Vector2d& p : {Eigen::Vector2d(-50, 100), Eigen::Vector2d(700, 100),
                                   Eigen::Vector2d(300, 480), Eigen::Vector2d(std::nan(""), 1)}) {
    CollisionInput away = in;
    away.hand_px = p;
    expectState(away, VisionStatus::kHandNotInView, "hand outside the image");
  }

  // A flow field of another size without masks is fine: the detector works at any resolution.
  CollisionInput small;
  cv::resize(good, small.flow, cv::Size(320, 240));
  small.hand_px = {160, 130};
  small.window_side_px = 40;
  EXPECT_EQ(detectCollision(small).vision_status, VisionStatus::kOk);
}

// No hand motion direction (approach along the line of sight): the window is centred on the hand.
// Hand-coupled motion (the hand's shadow): a patch in the window that moves with the hand's own
// relative flow in every check of a move is never a collision once the detector is given the
// history (as CollisionMonitor does), in the warm-up of the move (current marks) and after it
// (marks of >= 2 previous checks); the same checks without history fire on it in all 12, which
// is what nudge eval collision measured before (the shadow's false positives).
TEST(CollisionDetector, HandCoupledMotionIsNotACollision) {
  const HandScene scene;
  const cv::Rect shadow(332, 250, 40, 32);  // in the window, beside the hand point
  std::vector<std::vector<Eigen::Vector2d>> history;
  int moving = 0, fired_with = 0, fired_without = 0;
  for (int check = 0; check < 12; ++check) {
    cv::Mat flow = field(panTilt(0.3 * check, -0.2), 0.2, 300 + check);
    scene.paintHand(flow);  // hand: ego + (4, 0)
    movePatch(flow, shadow, {4.0, 0.0});
    CollisionInput in = scene.input(flow);
    const CollisionResult bare = detectCollision(in);
    fired_without += bare.vision_collision ? 1 : 0;
    in.hand_coupled_history = history;
    in.hand_moving_checks = moving;
    const CollisionResult r = detectCollision(in);
    ASSERT_EQ(r.vision_status, VisionStatus::kOk) << r.message;
    EXPECT_TRUE(r.hand_moves);
    EXPECT_NEAR(r.hand_relative_flow_px.x(), 4.0, 0.1);
    EXPECT_NEAR(r.hand_relative_flow_px.y(), 0.0, 0.1);
    EXPECT_FALSE(r.vision_collision) << "check " << check << ": " << r.message;
    fired_with += r.vision_collision ? 1 : 0;
    // The shadow's vectors are marked: 5 x 4 grid points of the patch.
    EXPECT_GE(r.hand_coupled_offsets_px.size(), 16u) << check;
    history.push_back(r.hand_coupled_offsets_px);
    if (history.size() > 8) history.erase(history.begin());
    moving = r.hand_moves ? moving + 1 : 0;
  }
  EXPECT_EQ(fired_with, 0);
  EXPECT_EQ(fired_without, 12);
}

// An object that the moving hand begins to push moves with the hand too, but it was at rest in
// the previous checks: after the warm-up it fires on its first moving check, also when one
// previous check marked it (coupled_min_checks = 2), and not any more once two did.
TEST(CollisionDetector, OnsetOfMotionBesideMovingHandFires) {
  const HandScene scene;
  const cv::Rect object(332, 250, 40, 32);
  std::vector<std::vector<Eigen::Vector2d>> history;
  int moving = 0;
  auto check = [&](bool object_moves, std::uint64_t seed) {
    cv::Mat flow = field(translation(2.0, -1.0), 0.2, seed);
    scene.paintHand(flow);
    if (object_moves) movePatch(flow, object, {4.0, 0.0});
    CollisionInput in = scene.input(flow);
    in.hand_coupled_history = history;
    in.hand_moving_checks = moving;
    const CollisionResult r = detectCollision(in);
    history.push_back(r.hand_coupled_offsets_px);
    if (history.size() > 8) history.erase(history.begin());
    moving = r.hand_moves ? moving + 1 : 0;
    return r;
  };
  for (int k = 0; k < 8; ++k) {  // the hand moves, the object rests: no marks on it
    const CollisionResult r = check(false, 400 + static_cast<std::uint64_t>(k));
    EXPECT_FALSE(r.vision_collision) << r.message;
    EXPECT_LE(r.hand_coupled_offsets_px.size(), 2u) << "noise marks only";
  }
  const CollisionResult first = check(true, 410);
  EXPECT_TRUE(first.vision_collision) << first.message;
  const CollisionResult second = check(true, 411);  // one previous check marked it
  EXPECT_TRUE(second.vision_collision) << second.message;
  const CollisionResult third = check(true, 412);  // two did: it moves with the hand now
  EXPECT_FALSE(third.vision_collision) << third.message;
  ASSERT_FALSE(third.motions.empty());
  EXPECT_TRUE(third.motions.front().hand_coupled);
  EXPECT_GT(third.motions.front().coupled_share, 0.9);
}

// A resting hand couples nothing: with marks all over the window from a previous move, an
// object displaced beside the still hand (the §6.3.1 setup) fires, and no marks are made.
TEST(CollisionDetector, RestingHandNeverSuppresses) {
  const HandScene scene;
  const cv::Rect object(332, 250, 40, 32);
  std::vector<Eigen::Vector2d> everywhere;
  for (int v = -60; v <= 60; v += 8)
    for (int u = -20; u <= 100; u += 8) everywhere.emplace_back(u, v);
  cv::Mat flow = field(translation(2.0, -1.0), 0.2, 500);  // no paintHand: the hand rests
  movePatch(flow, object, {2.0, 0.0});
  CollisionInput in = scene.input(flow);
  in.hand_coupled_history = {everywhere, everywhere, everywhere};
  in.hand_moving_checks = 10;
  const CollisionResult r = detectCollision(in);
  EXPECT_FALSE(r.hand_moves);
  EXPECT_LT(r.hand_relative_flow_px.norm(), 0.1);
  EXPECT_TRUE(r.hand_coupled_offsets_px.empty());
  EXPECT_TRUE(r.vision_collision) << r.message;
}

TEST(CollisionDetector, WindowPlacement) {
  const HandScene scene;
  const cv::Mat flow = field(translation(1.0, 1.0), 0.2, 91);
  CollisionInput in = scene.input(flow);
  const int side = static_cast<int>(std::floor(in.window_side_px));
  CollisionResult r = detectCollision(in);
  EXPECT_NEAR(r.window.x, 320, 1);  // centre 320 + 0.5 * 77 = 358.6, left edge 320.1
  EXPECT_NEAR(r.window.y, 260 - in.window_side_px / 2, 1);
  EXPECT_NEAR(r.window.width, side, 1);
  in.hand_motion_px = {0.3, -0.2};
  r = detectCollision(in);
  EXPECT_NEAR(r.window.x + r.window.width / 2.0, 320, 1);
  EXPECT_NEAR(r.window.y + r.window.height / 2.0, 260, 1);
  in.hand_motion_px = {0.0, -50.0};  // hand moving up in the image
  r = detectCollision(in);
  EXPECT_NEAR(r.window.y + r.window.height, 261, 1.5);
  in.hand_px = {5.0, 5.0};  // near the corner: clipped
  in.hand_motion_px = {-10.0, -10.0};
  r = detectCollision(in);
  EXPECT_EQ(r.window.x, 0);
  EXPECT_EQ(r.window.y, 0);
  EXPECT_LT(r.window.width, side / 2);
}

// Jaw tips not visible: no jaw is named, or the visible one.
TEST(CollisionDetector, LocalizationWithHiddenJaw) {
  HandScene scene;
  cv::Mat flow = field(translation(2.0, 1.0), 0.2, 95);
  movePatch(flow, cv::Rect(332, 270, 44, 28), {2.0, -1.0});
  CollisionInput in = scene.input(flow);
  in.jaw_tips_px[1] = Eigen::Vector2d::Constant(std::nan(""));
  CollisionResult r = detectCollision(in);
  ASSERT_TRUE(r.vision_collision) << r.message;
  EXPECT_EQ(r.colliding_jaw, 0);  // only the thumb is visible
  EXPECT_TRUE(std::isnan(r.jaw_distance_px[1]));
  in.jaw_tips_px[0] = Eigen::Vector2d::Constant(std::nan(""));
  r = detectCollision(in);
  ASSERT_TRUE(r.vision_collision);
  EXPECT_EQ(r.colliding_jaw, -1);
}

TEST(CollisionDetector, WindowSideFromObjectSize) {
  EXPECT_NEAR(collisionWindowSidePx(0.08, 0.6, kFx), 77.2533, 1e-3);
  EXPECT_NEAR(collisionWindowSidePx(0.05, 1.0, 500.0), 25.0, 1e-12);
  EXPECT_THROW(collisionWindowSidePx(0.0, 0.6, kFx), Error);
  EXPECT_THROW(collisionWindowSidePx(0.08, -1.0, kFx), Error);
  EXPECT_THROW(collisionWindowSidePx(0.08, 0.6, std::nan("")), Error);
}

TEST(CollisionDetector, InvalidConfigThrows) {
  const HandScene scene;
  const CollisionInput in = scene.input(field(translation(1.0, 0.0), 0.2, 99));
  auto expectField = [&](const CollisionConfig& config, const char* name) {
    try {
      detectCollision(in, config);
      ADD_FAILURE() << "expected nudge::Error naming " << name;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  };
  CollisionConfig c;
  c.grid_stride_px = 0;
  expectField(c, "grid_stride_px");
  c = {};
  c.min_window_fraction = 1.0;
  expectField(c, "min_window_fraction");
  c = {};
  c.flow_noise_floor_px = 0.0;
  expectField(c, "flow_noise_floor_px");
  c = {};
  c.xmeans.k_max = 0;
  expectField(c, "xmeans");
  c = {};
  c.ft_threshold_n = -1.0;
  expectField(c, "ft_threshold_n");
  c = {};
  c.coupled_min_checks = 0;
  expectField(c, "coupled_min_checks");
  c = {};
  c.coupled_fraction = 0.0;
  expectField(c, "coupled_fraction");
  c = {};
  c.min_hand_vectors = 0;
  expectField(c, "min_hand_vectors");
}

// ---- Kinematic ego-motion: the head's camera poses and the depth image ---------------------

CameraModel testCamera() {
  CameraModel c;
  c.width = kW;
  c.height = kH;
  c.fx = c.fy = kFx;
  c.cx = 319.5;
  c.cy = 239.5;
  return c;
}

/// X_C1C0 of a head that pans by `pan_deg` (about the camera's y axis), tilts by `tilt_deg`
/// (about x) and translates the camera by t_C [m].
Eigen::Isometry3d headMotion(double pan_deg, double tilt_deg, const Eigen::Vector3d& t_C) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = (Eigen::AngleAxisd(pan_deg * std::numbers::pi / 180.0, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(tilt_deg * std::numbers::pi / 180.0, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  X.translation() = t_C;
  return X;
}

/// Closed form for a point on the fronto-parallel plane z = depth of C0: it maps by the plane
/// homography H = K (R + t e3^T / depth) K^-1 (Hartley & Zisserman, eq. 13.2).
Eigen::Vector2d planeHomographyFlow(const Eigen::Isometry3d& X_C1C0, double depth, double u,
                                    double v) {
  const Eigen::Matrix3d k = (Eigen::Matrix3d() << kFx, 0, 319.5, 0, kFx, 239.5, 0, 0, 1).finished();
  const Eigen::Matrix3d h = k *
                            (X_C1C0.linear() + X_C1C0.translation() *
                                                   Eigen::RowVector3d(0.0, 0.0, 1.0 / depth)) *
                            k.inverse();
  const Eigen::Vector3d q = h * Eigen::Vector3d(u, v, 1.0);
  return {q.x() / q.z() - u, q.y() / q.z() - v};
}

// The predicted flow of a static point: a camera translation over a plane gives fx t / Z, a pan
// gives fx tan(pan) at the principal point whatever the depth, and a general head motion (pan,
// tilt and a translation of a few mm) over planes at 0.45-1.2 m agrees with the plane
// homography everywhere in the image to 1e-9 px.
TEST(KinematicEgoMotion, PredictedFlowMatchesClosedForm) {
  const CameraModel cam = testCamera();
  const Eigen::Isometry3d shift = headMotion(0.0, 0.0, {0.004, -0.002, 0.0});
  for (double z : {0.5, 0.8}) {
    const auto f = predictedEgoFlow(cam, shift, 100.0, 400.0, z);
    ASSERT_TRUE(f);
    EXPECT_NEAR(f->x(), kFx * 0.004 / z, 1e-9);
    EXPECT_NEAR(f->y(), -kFx * 0.002 / z, 1e-9);
  }
  const Eigen::Isometry3d pan = headMotion(1.5, 0.0, Eigen::Vector3d::Zero());
  for (double z : {0.3, 3.0}) {
    const auto f = predictedEgoFlow(cam, pan, 319.5, 239.5, z);
    ASSERT_TRUE(f);
    EXPECT_NEAR(f->x(), kFx * std::tan(1.5 * std::numbers::pi / 180.0), 1e-9);
    EXPECT_NEAR(f->y(), 0.0, 1e-9);
  }
  const Eigen::Isometry3d head = headMotion(1.2, -0.7, {0.006, 0.003, -0.004});
  for (double z : {0.45, 0.7, 1.2})
    for (double u : {0.0, 200.0, 639.0})
      for (double v : {0.0, 300.0, 479.0}) {
        const auto f = predictedEgoFlow(cam, head, u, v, z);
        ASSERT_TRUE(f);
        const Eigen::Vector2d h = planeHomographyFlow(head, z, u, v);
        EXPECT_NEAR(f->x(), h.x(), 1e-9) << u << "," << v << " at " << z;
        EXPECT_NEAR(f->y(), h.y(), 1e-9) << u << "," << v << " at " << z;
      }
  EXPECT_FALSE(predictedEgoFlow(cam, head, 10.0, 10.0, 0.0));
  EXPECT_FALSE(predictedEgoFlow(cam, head, 10.0, 10.0, std::nan("")));
  EXPECT_FALSE(predictedEgoFlow(cam, headMotion(0, 0, {0, 0, -1.0}), 10.0, 10.0, 0.5));
}

/// A head-camera scene with depth: a wall at 1.2 m behind a table plane at 0.8 m, and a box at
/// 0.5 m in the window in front of the hand (its near face holds the window's vectors). The
/// flow is the exact image motion of each static point under the head motion, plus seeded
/// noise; flowWithPush adds a push of the box.
struct DepthScene {
  HandScene hand;
  cv::Rect box{332, 230, 60, 60};  // inside the window (x 320..397, y 222..298)
  cv::Mat depth = cv::Mat(kH, kW, CV_32FC1, cv::Scalar(0.0));
  DepthScene() {
    depth(cv::Rect(0, 0, kW, 150)).setTo(1.2);
    depth(cv::Rect(0, 150, kW, kH - 150)).setTo(0.8);
    depth(box).setTo(0.5);
    depth(cv::Rect(0, 440, 40, 40)).setTo(0.0);  // a hole: the median depth stands in
  }
  cv::Mat flow(const Eigen::Isometry3d& X_C1C0, double sigma, std::uint64_t seed) const {
    Rng rng(seed);
    cv::Mat f(kH, kW, CV_32FC2);
    const CameraModel cam = testCamera();
    for (int v = 0; v < kH; ++v)
      for (int u = 0; u < kW; ++u) {
        const float d = depth.at<float>(v, u);
        const Eigen::Vector2d e = *predictedEgoFlow(cam, X_C1C0, u, v, d > 0.0f ? d : 0.8);
        f.at<cv::Vec2f>(v, u) = cv::Vec2f(static_cast<float>(e.x() + sigma * rng.normal()),
                                          static_cast<float>(e.y() + sigma * rng.normal()));
      }
    hand.paintHand(f);
    return f;
  }
  CollisionInput input(const cv::Mat& f, const Eigen::Isometry3d& X_C1C0) const {
    CollisionInput in = hand.input(f);
    in.depth_m = depth;
    in.camera = testCamera();
    in.X_C1C0 = X_C1C0;
    return in;
  }
};

CollisionConfig kinematicConfig(EgoCorrection correction = EgoCorrection::kTranslation) {
  CollisionConfig c;
  c.ego_motion = EgoMotionModel::kKinematic;
  c.kinematic_correction = correction;
  c.ego_fit_region = EgoFitRegion::kOutsideWindow;
  return c;
}

// Head motions with a translation of a few mm make the near box in the window move against
// the table by fx t (1/0.5 - 1/0.8) ~ 2 px (parallax): the image-based quadratic model cannot
// explain that and fires on the static box, the kinematic prediction explains it (sigma_r the
// noise's, the correction ~0) and fires on the box only when it is pushed, by its push.
TEST(KinematicEgoMotion, ExplainsParallaxAndFindsThePush) {
  const DepthScene scene;
  const Eigen::Isometry3d motions[] = {headMotion(0.8, -0.4, {0.006, 0.002, 0.0}),
                                       headMotion(-0.5, 0.6, {-0.007, 0.0, 0.003}),
                                       headMotion(0.0, 0.0, {0.0, -0.006, -0.002})};
  CollisionConfig quadratic;
  quadratic.ego_motion = EgoMotionModel::kQuadratic;
  quadratic.ego_fit_region = EgoFitRegion::kAll;
  std::uint64_t seed = 700;
  int quadratic_fired = 0;
  for (const Eigen::Isometry3d& X : motions) {
    const cv::Mat still = scene.flow(X, 0.2, ++seed);
    const CollisionInput in = scene.input(still, X);
    const CollisionResult k = detectCollision(in, kinematicConfig());
    ASSERT_EQ(k.vision_status, VisionStatus::kOk) << k.message;
    EXPECT_EQ(k.ego_motion_used, EgoMotionModel::kKinematic);
    EXPECT_FALSE(k.vision_collision) << k.message;
    EXPECT_NEAR(k.residual_sigma_px, 0.2, 0.05) << k.message;
    EXPECT_NEAR(k.ego_params[0], 0.0, 0.05);
    EXPECT_NEAR(k.ego_params[3], 0.0, 0.05);
    EXPECT_NEAR(k.ego_fallback_depth_m, 0.8, 1e-6);  // the table: most of the grid
    // The hand's own relative flow is its painted (4, 0) px.
    EXPECT_NEAR(k.hand_relative_flow_px.x(), 4.0, 0.1);
    EXPECT_NEAR(k.hand_relative_flow_px.y(), 0.0, 0.1);
    if (detectCollision(in, quadratic).vision_collision) ++quadratic_fired;

    cv::Mat pushed = still.clone();
    // 3.4 px: above 0.15 of the box's predicted flow (up to 14 px here).
    movePatch(pushed, scene.box, {3.0, -1.5});
    const CollisionResult p = detectCollision(scene.input(pushed, X), kinematicConfig());
    EXPECT_TRUE(p.vision_collision) << p.message;
    if (!p.vision_collision) continue;
    const FlowMotion& m = p.motions[static_cast<size_t>(p.colliding_motion)];
    EXPECT_NEAR(m.relative_flow_px.x(), 3.0, 0.25);
    EXPECT_NEAR(m.relative_flow_px.y(), -1.5, 0.25);
    // egoFlowAt() gives back what was subtracted: at the box the prediction at 0.5 m.
    const Eigen::Vector2d at = egoFlowAt(scene.input(pushed, X), p, 360, 260);
    const Eigen::Vector2d want = *predictedEgoFlow(testCamera(), X, 360, 260, 0.5);
    EXPECT_NEAR(at.x(), want.x(), 0.05);
    EXPECT_NEAR(at.y(), want.y(), 0.05);
  }
  EXPECT_EQ(quadratic_fired, 3) << "the parallax of the near box fires the image model";
}

// Failure (a) of nudge eval collision: the moved object holds most of the textured vectors.
// Only the box (96x80 px, 90 of its vectors in the window, 30 beside it) and a strip of the wall
// are textured, the hand masks a few box vectors, and the box is pushed by 2.5 px while the
// camera pans or rests. The image fit to all vectors follows the box and the push is missed;
// the kinematic prediction, corrected and measured outside the window, finds it.
TEST(KinematicEgoMotion, FindsAnObjectThatHoldsMostVectors) {
  DepthScene scene;
  scene.box = cv::Rect(324, 222, 96, 80);
  scene.depth(cv::Rect(0, 150, kW, kH - 150)).setTo(0.8);
  scene.depth(scene.box).setTo(0.5);
  cv::Mat valid = cv::Mat::zeros(kH, kW, CV_8UC1);
  valid(scene.box).setTo(255);
  valid(cv::Rect(0, 16, 560, 8)).setTo(255);  // a strip of the wall: 70 vectors
  CollisionConfig quadratic;
  quadratic.ego_motion = EgoMotionModel::kQuadratic;
  quadratic.ego_fit_region = EgoFitRegion::kAll;
  int kinematic_found = 0, quadratic_found = 0;
  std::uint64_t seed = 800;
  for (const Eigen::Isometry3d& X :
       {headMotion(0.4, 0.2, {0.002, 0.0, 0.0}), headMotion(-0.3, 0.0, {0.0, 0.0, 0.0}),
        headMotion(0.0, 0.0, {0.0, 0.0, 0.0})}) {
    cv::Mat flow = scene.flow(X, 0.2, ++seed);
    movePatch(flow, scene.box, {2.5, 0.0});
    CollisionInput in = scene.input(flow, X);
    in.valid_mask = valid;
    const CollisionResult k = detectCollision(in, kinematicConfig());
    ASSERT_EQ(k.vision_status, VisionStatus::kOk) << k.message;
    EXPECT_GE(k.num_window_vectors, 64) << k.message;  // the box holds most vectors
    EXPECT_LE(k.num_vectors - k.num_window_vectors, 100) << k.message;
    EXPECT_EQ(k.num_fit_vectors, k.num_vectors - k.num_window_vectors);
    // The noise's 0.2 px, raised by the 30 box vectors beside the window in the fit set (the
    // median of a 30 % contaminated sample); the image fit's is no larger: it explains the box.
    EXPECT_GT(k.residual_sigma_px, 0.15) << k.message;
    EXPECT_LT(k.residual_sigma_px, 0.32) << k.message;
    EXPECT_TRUE(k.vision_collision) << k.message;
    if (k.vision_collision) ++kinematic_found;
    const CollisionResult q = detectCollision(in, quadratic);
    if (q.vision_collision) ++quadratic_found;
  }
  EXPECT_EQ(kinematic_found, 3);
  EXPECT_EQ(quadratic_found, 0);
}

// What the encoders get wrong: the detector is given a pose whose pan is off by 0.1 deg
// (fx tan 0.1 deg = 1.01 px of image shift at the centre, up to 1.3 px at the edges). The
// translation correction recovers the mean shift over the fitted vectors and nothing fires;
// without a correction the whole image is off by a pixel against the prediction and sigma_r
// no longer is the flow's noise.
TEST(KinematicEgoMotion, CorrectionAbsorbsAPoseError) {
  const DepthScene scene;
  const Eigen::Isometry3d truth = headMotion(0.9, -0.3, {0.005, 0.001, 0.0});
  const Eigen::Isometry3d believed = headMotion(0.8, -0.3, {0.005, 0.001, 0.0});
  const cv::Mat flow = scene.flow(truth, 0.2, 901);
  const CollisionInput in = scene.input(flow, believed);
  const CollisionResult t = detectCollision(in, kinematicConfig(EgoCorrection::kTranslation));
  EXPECT_FALSE(t.vision_collision) << t.message;
  // Least-squares shift: the mean difference of the two predictions over the vectors outside
  // the window and the dilated hand mask (the fit set).
  Eigen::Vector2d shift = Eigen::Vector2d::Zero();
  int count = 0;
  cv::Mat ignore;
  cv::dilate(scene.hand.mask, ignore, cv::getStructuringElement(cv::MORPH_ELLIPSE, {13, 13}));
  for (int v = 4; v < kH; v += 8)
    for (int u = 4; u < kW; u += 8) {
      if (ignore.at<unsigned char>(v, u) || t.window.contains(cv::Point(u, v))) continue;
      const float d = scene.depth.at<float>(v, u);
      const double z = d > 0.0f ? d : t.ego_fallback_depth_m;
      shift += *predictedEgoFlow(testCamera(), truth, u, v, z) -
               *predictedEgoFlow(testCamera(), believed, u, v, z);
      ++count;
    }
  shift /= count;
  EXPECT_GT(shift.x(), 1.0);
  EXPECT_NEAR(t.ego_params[0], shift.x(), 0.02);
  EXPECT_NEAR(t.ego_params[3], shift.y(), 0.02);
  EXPECT_NEAR(t.residual_sigma_px, 0.2, 0.05);
  const CollisionResult a = detectCollision(in, kinematicConfig(EgoCorrection::kAffine));
  EXPECT_FALSE(a.vision_collision) << a.message;
  EXPECT_NEAR(a.residual_sigma_px, 0.2, 0.05);
  const CollisionResult none = detectCollision(in, kinematicConfig(EgoCorrection::kNone));
  for (double p : none.ego_params) EXPECT_EQ(p, 0.0);
  EXPECT_GT(none.residual_sigma_px, 0.6) << none.message;
}

// The distinctness threshold grows with the predicted flow: under a fast head turn (2 deg per
// frame, ~20 px of image motion) a 1.5 px discrepancy in the window (a shimmering shadow edge,
// a late pose) is no collision, a 4 px push is; with the head at rest the same 1.5 px fires.
TEST(KinematicEgoMotion, ThresholdGrowsWithPredictedFlow) {
  const DepthScene scene;
  const Eigen::Isometry3d fast = headMotion(2.0, 0.3, {0.004, 0.0, 0.0});
  const Eigen::Isometry3d rest = Eigen::Isometry3d::Identity();
  CollisionConfig fixed = kinematicConfig();
  fixed.min_relative_motion_ego_fraction = 0.0;
  std::uint64_t seed = 1000;
  for (const Eigen::Vector2d& d : {Eigen::Vector2d(1.5, 0.0), Eigen::Vector2d(0.0, -1.5)}) {
    cv::Mat flow = scene.flow(fast, 0.2, ++seed);
    movePatch(flow, scene.box, d);
    const CollisionResult r = detectCollision(scene.input(flow, fast), kinematicConfig());
    ASSERT_EQ(r.vision_status, VisionStatus::kOk) << r.message;
    EXPECT_FALSE(r.vision_collision) << r.message;
    EXPECT_TRUE(detectCollision(scene.input(flow, fast), fixed).vision_collision);
    // Predicted flow at the box: ~20 px, so the threshold there is ~3 px.
    const Eigen::Vector2d e = *predictedEgoFlow(testCamera(), fast, 360, 260, 0.5);
    EXPECT_GT(e.norm(), 18.0);
    cv::Mat still = scene.flow(rest, 0.2, ++seed);
    movePatch(still, scene.box, d);
    EXPECT_TRUE(detectCollision(scene.input(still, rest), kinematicConfig()).vision_collision);
    cv::Mat pushed = scene.flow(fast, 0.2, ++seed);
    movePatch(pushed, scene.box, 4.0 / 1.5 * d);
    const CollisionResult p = detectCollision(scene.input(pushed, fast), kinematicConfig());
    EXPECT_TRUE(p.vision_collision) << p.message;
  }
}

// Without the poses or the depth the kinematic model falls back to the quadratic fit (and says
// so); a depth image of the wrong type or a camera of another size is an invalid input.
// CollisionConfig::depth_veto: the box's flow says it moved by (3, -2) px. With the current
// depth showing the box moved by the same, the motion fires; with the depth unchanged (a
// shadow or flow error over still geometry) its outline fits the ego-motion, not the flow, and
// the motion is vetoed. Without the current depth nothing is vetoed.
TEST(KinematicEgoMotion, DepthVetoesAFlowThatTheGeometryDoesNotFollow) {
  const DepthScene scene;
  const Eigen::Isometry3d still_head = Eigen::Isometry3d::Identity();
  cv::Mat pushed = scene.flow(still_head, 0.2, 901);
  movePatch(pushed, scene.box, {3.0, -2.0});
  CollisionConfig config = kinematicConfig();
  config.depth_motion.enabled = false;  // the flow's decision alone
  CollisionInput in = scene.input(pushed, still_head);
  const CollisionResult without = detectCollision(in, config);
  ASSERT_TRUE(without.vision_collision) << without.message;

  cv::Mat moved(scene.depth.size(), CV_32FC1, cv::Scalar(0.8));
  scene.depth(cv::Rect(0, 0, kW, 150)).copyTo(moved(cv::Rect(0, 0, kW, 150)));
  moved(scene.box + cv::Point(3, -2)).setTo(0.5);
  in.depth1_m = moved;
  const CollisionResult follows = detectCollision(in, config);
  EXPECT_TRUE(follows.vision_collision) << follows.message;
  const FlowMotion& m = follows.motions[static_cast<size_t>(follows.colliding_motion)];
  EXPECT_GT(m.depth_flow_better, 20);
  EXPECT_EQ(m.depth_ego_better, 0);

  in.depth1_m = scene.depth;  // the geometry did not move
  const CollisionResult still = detectCollision(in, config);
  EXPECT_FALSE(still.vision_collision) << still.message;
  ASSERT_FALSE(still.motions.empty());
  EXPECT_TRUE(still.motions.front().depth_vetoed);
  EXPECT_GT(still.motions.front().depth_ego_better, 20);
  EXPECT_NE(still.message.find("depth does not move"), std::string::npos);
}

// CollisionConfig::depth_confirm_min_pixels: the flow moves a patch inside the box's flat face
// by (3, -2) px, the depth does not move (a highlight sliding over a glossy face). Both the
// flow and the ego-motion put every patch pixel on the face at 0.5 m, so nothing vetoes the
// motion, and nothing confirms it: it does not fire. Where the sensor saw no depth on the face
// (both frames 0 there) the motion is not held to the test and fires.
TEST(KinematicEgoMotion, DepthMustConfirmAFlowWhereItIsValid) {
  const DepthScene scene;
  const Eigen::Isometry3d still_head = Eigen::Isometry3d::Identity();
  const cv::Rect face(342, 240, 40, 40);  // inside the box, 10 px from its outline
  cv::Mat slid = scene.flow(still_head, 0.2, 902);
  movePatch(slid, face, {3.0, -2.0});
  CollisionConfig config = kinematicConfig();
  config.depth_motion.enabled = false;  // the flow's decision alone
  CollisionInput in = scene.input(slid, still_head);
  in.depth1_m = scene.depth;
  const CollisionResult still = detectCollision(in, config);
  EXPECT_FALSE(still.vision_collision) << still.message;
  ASSERT_FALSE(still.motions.empty());
  const FlowMotion& m = still.motions.front();
  EXPECT_TRUE(m.depth_unconfirmed);
  EXPECT_FALSE(m.depth_vetoed);
  EXPECT_EQ(m.depth_flow_better, 0);
  EXPECT_EQ(m.depth_ego_better, 0);
  EXPECT_GE(m.depth_checked, config.depth_confirm_min_checked);
  EXPECT_NE(still.message.find("depth does not confirm"), std::string::npos) << still.message;

  config.depth_confirm_min_pixels = 0;  // off: the motion fires as before
  EXPECT_TRUE(detectCollision(in, config).vision_collision);
  config.depth_confirm_min_pixels = CollisionConfig{}.depth_confirm_min_pixels;

  cv::Mat unseen = scene.depth.clone();
  unseen(scene.box).setTo(0.0);
  in.depth_m = unseen;
  in.depth1_m = unseen;
  const CollisionResult blind = detectCollision(in, config);
  EXPECT_TRUE(blind.vision_collision) << blind.message;
  ASSERT_GE(blind.colliding_motion, 0);
  EXPECT_EQ(blind.motions[static_cast<size_t>(blind.colliding_motion)].depth_checked, 0);

  config.depth_confirm_min_pixels = -1;
  EXPECT_THROW(detectCollision(in, config), Error);
}

// predictedEgoFlowField is predictedEgoFlow at every pixel: on the box, the table and the
// wall, and in the hole (0 depth), where the given fallback depth stands in. A depth of
// another type or size than the camera's throws.
TEST(KinematicEgoMotion, FlowFieldIsThePerPixelPrediction) {
  const DepthScene scene;
  const CameraModel cam = testCamera();
  const Eigen::Isometry3d X = headMotion(1.5, -0.8, {0.004, -0.002, 0.003});
  const cv::Mat field = predictedEgoFlowField(cam, X, scene.depth, 0.9);
  ASSERT_EQ(field.type(), CV_32FC2);
  ASSERT_EQ(field.size(), scene.depth.size());
  for (const auto& [u, v] : {std::pair{0, 0}, {350, 250}, {639, 479}, {100, 100}, {10, 450}}) {
    const float d = scene.depth.at<float>(v, u);
    const Eigen::Vector2d e = *predictedEgoFlow(cam, X, u, v, d > 0.0f ? d : 0.9);
    const cv::Vec2f f = field.at<cv::Vec2f>(v, u);
    EXPECT_NEAR(f[0], e.x(), 1e-3) << u << "," << v;
    EXPECT_NEAR(f[1], e.y(), 1e-3) << u << "," << v;
  }
  EXPECT_THROW(predictedEgoFlowField(cam, X, cv::Mat(kH, kW, CV_16UC1, cv::Scalar(0))), Error);
  EXPECT_THROW(predictedEgoFlowField(cam, X, cv::Mat(kH / 2, kW, CV_32FC1, cv::Scalar(1))),
               Error);
}

TEST(KinematicEgoMotion, FallbackAndInvalidInputs) {
  const DepthScene scene;
  const Eigen::Isometry3d X = headMotion(0.5, 0.0, Eigen::Vector3d::Zero());
  const cv::Mat flow = scene.flow(X, 0.2, 950);
  CollisionInput no_pose = scene.input(flow, X);
  no_pose.X_C1C0.reset();
  CollisionResult r = detectCollision(no_pose, kinematicConfig());
  EXPECT_EQ(r.vision_status, VisionStatus::kOk);
  EXPECT_EQ(r.ego_motion_used, EgoMotionModel::kQuadratic);
  EXPECT_NE(r.message.find("no camera poses"), std::string::npos) << r.message;
  CollisionInput no_depth = scene.input(flow, X);
  no_depth.depth_m = cv::Mat::zeros(kH, kW, CV_32FC1);
  r = detectCollision(no_depth, kinematicConfig());
  EXPECT_EQ(r.ego_motion_used, EgoMotionModel::kQuadratic);
  EXPECT_NE(r.message.find("no valid depth"), std::string::npos) << r.message;
  CollisionInput bad_depth = scene.input(flow, X);
  bad_depth.depth_m = cv::Mat::zeros(kH, kW, CV_16UC1);
  EXPECT_EQ(detectCollision(bad_depth, kinematicConfig()).vision_status,
            VisionStatus::kInvalidInput);
  CollisionInput bad_camera = scene.input(flow, X);
  bad_camera.camera.width = 320;
  EXPECT_EQ(detectCollision(bad_camera, kinematicConfig()).vision_status,
            VisionStatus::kInvalidInput);
}

// The aperture problem in closed form: on vertical stripes (grey level a function of x only) a
// flow vector slid along the stripes by 2 px explains as much as the ego-motion, so its
// photometric support is ~0 (only the images' noise differs) and it does not fire; a patch
// that the images show moved across them by 2 px does. Images of another size are reported, not used.
// CollisionConfig::border_margin_px: with the whole image moving 20 px down (a head tilt), the
// grid rows whose points leave the view (v + 20 > 480 - 2: v = 460, 468, 476, 80 vectors each)
// are not used; with 0.5 px every row is, and with no margin v = 460 (ending at 480) is.
TEST(CollisionDetector, VectorsWhosePointsLeaveTheImageAreNotUsed) {
  const HandScene scene;
  cv::Mat slow = field(translation(0.0, 0.5), 0.0, 31);
  cv::Mat fast = field(translation(0.0, 20.0), 0.0, 31);
  scene.paintHand(slow);
  scene.paintHand(fast);
  const CollisionResult a = detectCollision(scene.input(slow));
  const CollisionResult b = detectCollision(scene.input(fast));
  EXPECT_EQ(b.num_vectors, a.num_vectors - 3 * 80);
  CollisionConfig none;
  none.border_margin_px = 0;
  EXPECT_EQ(detectCollision(scene.input(fast), none).num_vectors, a.num_vectors - 2 * 80);
  none.border_margin_px = -1;
  EXPECT_THROW(detectCollision(scene.input(fast), none), Error);
}

// The same with the kinematic ego-motion, where the flow at the rows that left the view is
// garbage that ends inside it (here 2 px, against the head's ~20): the prediction says those
// points left, so they are not used and make no motion.
TEST(KinematicEgoMotion, PointsPredictedToLeaveTheImageAreNotUsed) {
  const DepthScene scene;
  const Eigen::Isometry3d still = Eigen::Isometry3d::Identity();
  const Eigen::Isometry3d tilt = headMotion(0.0, -2.0, Eigen::Vector3d::Zero());
  const std::optional<Eigen::Vector2d> e = predictedEgoFlow(testCamera(), tilt, 320, 470, 0.8);
  ASSERT_TRUE(e.has_value());
  ASSERT_GT(e->y(), 15.0);  // the image moves down
  cv::Mat flow = scene.flow(tilt, 0.05, 34);
  flow(cv::Rect(0, 456, kW, kH - 456)).setTo(cv::Vec2f(0.0f, 2.0f));
  const CollisionResult r = detectCollision(scene.input(flow, tilt), kinematicConfig());
  const CollisionResult rest =
      detectCollision(scene.input(scene.flow(still, 0.05, 34), still), kinematicConfig());
  EXPECT_LE(r.num_vectors, rest.num_vectors - 3 * 80);
  for (const FlowMotion& m : r.motions) EXPECT_LT(m.centroid_px.y(), 440.0);
}

TEST(CollisionDetector, PhotometricSupportOfAnApertureError) {
  const HandScene scene;
  const cv::Rect patch(336, 236, 48, 48);
  Rng rng(5);
  auto stripes = [&](int shift) {
    cv::Mat img(kH, kW, CV_8UC1);
    for (int v = 0; v < kH; ++v)
      for (int u = 0; u < kW; ++u) {
        const double x = u - shift;
        img.at<unsigned char>(v, u) = cv::saturate_cast<unsigned char>(
            128.0 + 60.0 * std::sin(2.0 * std::numbers::pi * x / 9.0) + 2.0 * rng.normal());
      }
    return img;
  };
  const cv::Mat prev = stripes(0), next = stripes(3);  // ego-motion: 3 px to the right
  CollisionConfig config;
  config.min_photometric_support = 0.7;
  config.aperture_min_ratio = 0.0;  // the photometric test alone (the aperture weighting below)
  for (bool along : {true, false}) {
    cv::Mat flow = field(translation(3.0, 0.0), 0.05, 11);
    scene.paintHand(flow);
    // Along the stripes (y): no image evidence. Across them (x): a displacement the images do
    // show, the patch of the next image shifted by 2 px more than the ego-motion.
    cv::Mat next_img = next.clone();
    if (!along) {
      const cv::Mat moved = stripes(5);
      moved(patch).copyTo(next_img(patch));
    }
    movePatch(flow, patch, along ? Eigen::Vector2d(0.0, 2.0) : Eigen::Vector2d(2.0, 0.0));
    CollisionInput in = scene.input(flow);
    in.image0 = prev;
    in.image1 = next_img;
    const CollisionResult r = detectCollision(in, config);
    ASSERT_EQ(r.vision_status, VisionStatus::kOk) << r.message;
    ASSERT_FALSE(r.motions.empty()) << r.message;
    // CollisionConfig::aperture_min_ratio: on the stripes (structure tensor of rank ~1) the
    // slide along them is aperture-limited and does not fire, even without the photometric
    // test; the move across them is not, and fires.
    CollisionConfig aperture;
    aperture.min_photometric_support = 0.0;
    const CollisionResult weighted = detectCollision(in, aperture);
    ASSERT_FALSE(weighted.motions.empty()) << weighted.message;
    EXPECT_EQ(weighted.motions.front().aperture_limited, along) << weighted.message;
    const double kept = weighted.motions.front().aperture_flow_px.norm();
    if (along) EXPECT_LT(kept, 0.3) << weighted.message;
    else EXPECT_GT(kept, 1.5) << weighted.message;  // of the 2 px across the stripes
    EXPECT_EQ(weighted.vision_collision, !along) << weighted.message;
    const FlowMotion& m = r.motions.front();
    ASSERT_TRUE(std::isfinite(m.photometric_support)) << r.message;
    if (along) {
      EXPECT_NEAR(m.photometric_support, 0.0, 0.3) << r.message;
      EXPECT_FALSE(r.vision_collision) << r.message;
    } else {
      // Below 1: the flow's 0.05 px noise on the steep stripes, and patches that reach past
      // the moved patch's border.
      EXPECT_GT(m.photometric_support, 0.7) << r.message;
      EXPECT_TRUE(r.vision_collision) << r.message;
    }
  }
  CollisionInput bad = scene.input(field(translation(3.0, 0.0), 0.05, 12));
  bad.image0 = prev;
  bad.image1 = cv::Mat(kH / 2, kW / 2, CV_8UC1, cv::Scalar(0));
  EXPECT_EQ(detectCollision(bad, config).vision_status, VisionStatus::kInvalidInput);
  bad.image1 = cv::Mat(kH, kW, CV_32FC1, cv::Scalar(0));
  EXPECT_EQ(detectCollision(bad, config).vision_status, VisionStatus::kInvalidInput);
  bad.image1 = cv::Mat();  // one image only
  EXPECT_EQ(detectCollision(bad, config).vision_status, VisionStatus::kInvalidInput);
}

// ---- End to end: real optical flow of a rendered scene -------------------------------------

/// A rendered textured scene pair: a wall/table background (the simulator's textures) moved by
/// the head's ego-motion `ego` (integer px), a 60x44 px object (a 6 cm object at 60 cm) in front
/// of the hand's thumb moved by ego + `push`, and camera noise of 2.5 levels.
struct RenderedPair {
  cv::Mat prev, next;
};
RenderedPair renderPair(cv::Point ego, cv::Point push, std::uint64_t seed) {
  Rng rng(seed);
  const cv::Mat table = sim::makeTableTexture(sim::TableTexture::kSpeckledLaminate, rng, 1024);
  const cv::Mat wall = sim::makeBackgroundTexture(rng, 1024);
  // A gingham cloth crop: checks of 10-18 px, a printed pattern of realistic scale.
  const cv::Mat object =
      sim::makeTableTexture(sim::TableTexture::kGingham, rng, 256)(cv::Rect(0, 0, 60, 44)).clone();
  // The background canvas, larger than the frame so that the ego-shift invents no border.
  cv::Mat canvas(kH + 64, kW + 64, CV_8UC3);
  wall(cv::Rect(0, 0, canvas.cols, 200)).copyTo(canvas(cv::Rect(0, 0, canvas.cols, 200)));
  table(cv::Rect(0, 0, canvas.cols, canvas.rows - 200))
      .copyTo(canvas(cv::Rect(0, 200, canvas.cols, canvas.rows - 200)));
  const cv::Point obj_prev(332, 220);
  auto frame = [&](cv::Point shift, cv::Point obj_at, std::uint64_t noise_seed) {
    cv::Mat f = canvas(cv::Rect(32 - shift.x, 32 - shift.y, kW, kH)).clone();
    object.copyTo(f(cv::Rect(obj_at.x, obj_at.y, object.cols, object.rows)));
    Rng n(noise_seed);
    for (size_t i = 0; i < f.total() * 3; ++i)
      f.data[i] = cv::saturate_cast<unsigned char>(std::lround(f.data[i] + 2.5 * n.normal()));
    return f;
  };
  return {frame({0, 0}, obj_prev, seed + 1), frame(ego, obj_prev + ego + push, seed + 2)};
}

class EndToEnd : public ::testing::TestWithParam<FlowMethod> {};

// DIS or Farneback flow of the rendered pair, texture mask and hand mask as the monitor would
// pass them: the pushed object fires and the thumb is named; without the push nothing fires.
TEST_P(EndToEnd, RenderedSceneWithPush) {
  FlowConfig flow_config;
  flow_config.method = GetParam();
  OpticalFlow estimator(flow_config);
  HandScene scene;
  for (std::uint64_t seed : {1, 2, 3, 4}) {
    for (bool pushed : {false, true}) {
      const RenderedPair pair =
          renderPair({3, 1}, pushed ? cv::Point(3, -2) : cv::Point(0, 0), seed);
      const FlowResult flow = estimator.compute(pair.prev, pair.next);
      CollisionInput in = scene.input(flow.flow);
      in.valid_mask = flow.valid;
      const CollisionResult r = detectCollision(in);
      ASSERT_EQ(r.vision_status, VisionStatus::kOk) << r.message;
      EXPECT_EQ(r.vision_collision, pushed) << "seed " << seed << ": " << r.message;
      if (pushed && r.vision_collision) {
        EXPECT_EQ(r.colliding_jaw, 0) << r.message;
        const FlowMotion& c = r.motions[static_cast<size_t>(r.colliding_motion)];
        EXPECT_NEAR(c.relative_flow_px.x(), 3.0, 0.6);
        EXPECT_NEAR(c.relative_flow_px.y(), -2.0, 0.6);
      }
    }
  }
}

// The photometric confirmation (CollisionConfig::min_photometric_support): a pushed object's
// real flow explains the image change (support near 1) and fires; the same flow laid over the
// pair without the push (a flow error in the window: the images say nothing moved) has no
// support and does not fire, though it passes every flow test.
TEST_P(EndToEnd, PhotometricConfirmationOfThePush) {
  FlowConfig flow_config;
  flow_config.method = GetParam();
  OpticalFlow estimator(flow_config);
  HandScene scene;
  CollisionConfig config;
  config.min_photometric_support = 0.7;
  for (std::uint64_t seed : {1, 2, 3}) {
    const RenderedPair pushed = renderPair({3, 1}, {3, -2}, seed);
    const RenderedPair still = renderPair({3, 1}, {0, 0}, seed);
    const FlowResult flow = estimator.compute(pushed.prev, pushed.next);
    for (bool real : {true, false}) {
      CollisionInput in = scene.input(flow.flow);
      in.valid_mask = flow.valid;
      const CollisionResult bare = detectCollision(in, config);  // no images: test off
      ASSERT_TRUE(bare.vision_collision) << bare.message;
      in.image0 = real ? pushed.prev : still.prev;
      in.image1 = real ? pushed.next : still.next;
      const CollisionResult r = detectCollision(in, config);
      ASSERT_EQ(r.vision_status, VisionStatus::kOk) << r.message;
      EXPECT_EQ(r.vision_collision, real) << "seed " << seed << ": " << r.message;
      // The motion that fired without images, measured now.
      const FlowMotion* m = nullptr;
      for (const FlowMotion& c : r.motions)
        if (c.a >= config.min_cluster_vectors && (m == nullptr || c.a > m->a)) m = &c;
      ASSERT_NE(m, nullptr) << r.message;
      ASSERT_TRUE(std::isfinite(m->photometric_support)) << r.message;
      if (real) EXPECT_GT(m->photometric_support, 0.85) << r.message;
      else EXPECT_LT(m->photometric_support, 0.3) << r.message;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Methods, EndToEnd,
                         ::testing::Values(FlowMethod::kDis, FlowMethod::kFarneback),
                         [](const auto& param_info) {
                           return std::string(param_info.param == FlowMethod::kDis ? "Dis"
                                                                                   : "Farneback");
                         });

}  // namespace
}  // namespace nudge::collision
