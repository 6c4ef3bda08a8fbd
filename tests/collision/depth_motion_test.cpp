// The depth test for motion along the line of sight (collision/depth_motion.hpp) on synthetic
// depth images: a table at 0.7 m with a 6 x 6 cm box standing 5 cm proud of it, per-pixel
// Gaussian noise of 1.5 mm (Kinect v1 at 0.7 m). The box moved 5 mm towards the camera is found
// with its size and change; noise alone, a turning head over the static scene, a hand mask over
// the box and a change above max_change_m are not; bad images are reported.

#include "nudge/collision/depth_motion.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "nudge/core/check.hpp"
#include "nudge/core/rng.hpp"

namespace nudge::collision {
namespace {

CameraModel camera() {
  CameraModel c;
  c.width = 640;
  c.height = 480;
  c.fx = c.fy = 525.0;
  c.cx = 319.5;
  c.cy = 239.5;
  return c;
}

/// The depth seen by camera C0 = X_C0 of a table plane z_C = 0.7 (fronto-parallel) with a box
/// face at 0.65 m + `box_shift_m` over pixels [280, 360) x [200, 280) as seen from C0; `noise`
/// in metres (0 = none).
cv::Mat scene(double box_shift_m, double noise, Rng& rng, const Eigen::Isometry3d& X_C0 = Eigen::Isometry3d::Identity()) {
  const CameraModel cam = camera();
  cv::Mat d(cam.height, cam.width, CV_32FC1);
  const Eigen::Isometry3d X_0 = X_C0.inverse();  // C0 frame -> reference frame
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      // The ray of (u, v) in the reference frame, intersected with z = 0.7 (or the box face).
      const Eigen::Vector3d o = X_0.translation();
      const Eigen::Vector3d dir = X_0.linear() * Eigen::Vector3d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
      double t = (0.7 - o.z()) / dir.z();
      const double bz = 0.65 + box_shift_m;
      const double tb = (bz - o.z()) / dir.z();
      const Eigen::Vector3d pb = o + tb * dir;
      // The box face spans x, y in [-0.03, 0.03] at the reference depth.
      if (std::abs(pb.x()) <= 0.03 && std::abs(pb.y()) <= 0.03) t = tb;
      const double z = (X_C0 * (o + t * dir)).z();
      d.at<float>(v, u) = static_cast<float>(z + (noise > 0 ? noise * rng.normal() : 0.0));
    }
  return d;
}

const std::array<Eigen::Vector2d, 2> kTips{Eigen::Vector2d(250, 240), Eigen::Vector2d(400, 240)};
const cv::Rect kWindow(220, 140, 200, 200);

TEST(DepthMotion, ABoxPushedTowardsTheCameraIsFound) {
  Rng rng(1);
  const cv::Mat d0 = scene(0.0, 0.0015, rng);
  const cv::Mat d1 = scene(-0.005, 0.0015, rng);
  const DepthMotion m = detectDepthMotion(d0, d1, camera(), Eigen::Isometry3d::Identity(), kWindow,
                                          cv::Mat(), kTips);
  ASSERT_TRUE(m.measured) << m.message;
  EXPECT_TRUE(m.moved) << m.message;
  EXPECT_NEAR(m.sigma_m, std::sqrt(2.0) * 0.0015, 0.0004);
  EXPECT_NEAR(m.mean_change_m, -0.005, 0.0008);
  // The box face is ~48 x 48 px at 0.65 m; the cells along its outline are left out (edges).
  EXPECT_GT(m.area_px, 0.4 * 48 * 48);
  EXPECT_LT(m.area_px, 1.2 * 48 * 48);
  EXPECT_NEAR(m.centroid_px.x(), 320.0, 8.0);
  EXPECT_NEAR(m.centroid_px.y(), 240.0, 8.0);
  // The thumb tip (250, 240) is nearer to the box than the finger tip (400, 240).
  EXPECT_LT(m.jaw_distance_px[0], m.jaw_distance_px[1]);
}

TEST(DepthMotion, NoiseAloneAndAStaticSceneUnderAHeadTurnDoNotMove) {
  Rng rng(2);
  int fired = 0;
  for (int k = 0; k < 20; ++k) {
    const cv::Mat d0 = scene(0.0, 0.0015, rng);
    const cv::Mat d1 = scene(0.0, 0.0015, rng);
    fired += detectDepthMotion(d0, d1, camera(), Eigen::Isometry3d::Identity(), kWindow, cv::Mat(), kTips).moved;
  }
  EXPECT_EQ(fired, 0);
  // The head turns by 1.5 deg and moves 3 mm between the frames: the static box moves ~14 px
  // in the image; its depth, predicted from the motion, is where it was.
  Eigen::Isometry3d X_C1 = Eigen::Isometry3d::Identity();
  X_C1.linear() = Eigen::AngleAxisd(1.5 * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
  X_C1.translation() = Eigen::Vector3d(0.003, 0.0, 0.001);
  const cv::Mat d0 = scene(0.0, 0.0015, rng);
  const cv::Mat d1 = scene(0.0, 0.0015, rng, X_C1);
  const DepthMotion m = detectDepthMotion(d0, d1, camera(), X_C1, kWindow, cv::Mat(), kTips);
  ASSERT_TRUE(m.measured) << m.message;
  EXPECT_FALSE(m.moved) << m.message;
  // ... and pushed by 5 mm under the same head turn it is found.
  const cv::Mat d1p = scene(-0.005, 0.0015, rng, X_C1);
  EXPECT_TRUE(detectDepthMotion(d0, d1p, camera(), X_C1, kWindow, cv::Mat(), kTips).moved);
}

TEST(DepthMotion, MaskedAndLargeChangesDoNotCount) {
  Rng rng(3);
  const cv::Mat d0 = scene(0.0, 0.0015, rng);
  // The hand covers the box: nothing left to measure there.
  cv::Mat mask(480, 640, CV_8UC1, cv::Scalar(0));
  mask(cv::Rect(270, 190, 100, 100)).setTo(255);
  EXPECT_FALSE(detectDepthMotion(d0, scene(-0.005, 0.0015, rng), camera(), Eigen::Isometry3d::Identity(),
                                 kWindow, mask, kTips).moved);
  // 4 cm is not a push (the hand arriving, something uncovered).
  EXPECT_FALSE(detectDepthMotion(d0, scene(-0.04, 0.0015, rng), camera(), Eigen::Isometry3d::Identity(),
                                 kWindow, cv::Mat(), kTips).moved);
}

TEST(DepthMotion, BadImagesAreReportedAndBadConfigsThrow) {
  Rng rng(4);
  const cv::Mat d0 = scene(0.0, 0.0015, rng);
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  DepthMotion m = detectDepthMotion(d0, cv::Mat(), camera(), I, kWindow, cv::Mat(), kTips);
  EXPECT_FALSE(m.measured);
  EXPECT_NE(m.message.find("depth"), std::string::npos);
  m = detectDepthMotion(d0, cv::Mat(240, 320, CV_32FC1, cv::Scalar(0.7)), camera(), I, kWindow, cv::Mat(), kTips);
  EXPECT_FALSE(m.measured);
  m = detectDepthMotion(d0, cv::Mat(480, 640, CV_32FC1, cv::Scalar(0)), camera(), I, kWindow, cv::Mat(), kTips);
  EXPECT_FALSE(m.measured);  // a black (invalid) depth image
  EXPECT_FALSE(m.moved);
  m = detectDepthMotion(d0, d0, camera(), I, cv::Rect(-500, -500, 10, 10), cv::Mat(), kTips);
  EXPECT_FALSE(m.measured);
  EXPECT_FALSE(detectDepthMotion(d0, d0, camera(), I, kWindow, cv::Mat(10, 10, CV_8UC1), kTips).measured);
  DepthMotionConfig bad;
  bad.min_change_m = 0.05;  // above max_change_m
  EXPECT_THROW(detectDepthMotion(d0, d0, camera(), I, kWindow, cv::Mat(), kTips, bad), Error);
  bad = {};
  bad.cell_px = 1;
  EXPECT_NE(bad.validate().find("cell_px"), std::string::npos);
}

}  // namespace
}  // namespace nudge::collision
