// The report pictures of robot/pipeline_images.hpp against closed forms: a cube's orthographic
// silhouette, the projected contacts of a grasp, the window of a collision event.

#include "nudge/robot/pipeline_images.hpp"

#include <gtest/gtest.h>

#include "nudge/core/check.hpp"

namespace nudge::robot {
namespace {

TriangleMesh cube(double side) {
  TriangleMesh m;
  const double h = 0.5 * side;
  for (int i = 0; i < 8; ++i) m.vertices.emplace_back((i & 1) ? h : -h, (i & 2) ? h : -h, (i & 4) ? h : -h);
  // Two triangles per face (winding is irrelevant for the silhouette).
  const int faces[6][4] = {{0, 1, 3, 2}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 3, 7, 5}};
  for (const auto& f : faces) {
    m.faces.emplace_back(f[0], f[1], f[2]);
    m.faces.emplace_back(f[0], f[2], f[3]);
  }
  return m;
}

int nonWhite(const cv::Mat& bgr) {
  int n = 0;
  for (int y = 1; y < bgr.rows - 1; ++y)
    for (int x = 1; x < bgr.cols - 1; ++x) n += bgr.at<cv::Vec3b>(y, x) != cv::Vec3b(255, 255, 255);
  return n;
}

TEST(DrawMeshViews, ACubeFillsTheSquareOfItsSideInEachPanel) {
  // The camera looks along +x (its z axis), up is +z: every panel sees a face of the cube.
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
  X_WC.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  const int panel = 320;
  const cv::Mat img = drawMeshViews(cube(0.1), X_WC, Eigen::Vector3d::UnitZ(), panel);
  ASSERT_EQ(img.rows, panel);
  ASSERT_EQ(img.cols, 3 * panel);
  // Scale: the half extent 0.05 m with a 10 % margin spans half a panel -> the side covers
  // 320 / 1.1 = 291 px, i.e. (291 / 320)^2 = 82.6 % of a panel (less the 1-px border).
  const double expected = std::pow(panel / 1.1, 2);
  for (int k = 0; k < 3; ++k) {
    const cv::Mat p = img(cv::Rect(k * panel, 0, panel, panel));
    const int label = 30 * 60;  // generous bound on the panel name's pixels
    EXPECT_NEAR(nonWhite(p), expected, 0.02 * expected + label) << "panel " << k;
  }
  EXPECT_THROW(drawMeshViews(TriangleMesh{}, X_WC, Eigen::Vector3d::UnitZ()), Error);
}

RgbdFrame downwardFrame() {
  RgbdFrame f;
  f.camera = CameraModel{};
  f.color = cv::Mat(480, 640, CV_8UC3, cv::Scalar(128, 128, 128));
  f.depth_m = cv::Mat(480, 640, CV_32FC1, cv::Scalar(0.6f));
  // 60 cm above the origin looking straight down (C: x right, y down, z forward).
  f.X_WC.linear() << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  f.X_WC.translation() = Eigen::Vector3d(0, 0, 0.6);
  return f;
}

TEST(DrawGraspPlan, CirclesTheContactsWhereTheyProject) {
  const RgbdFrame frame = downwardFrame();
  grasp::GraspCandidate c;
  c.X_WG.linear() << 1, 0, 0, 0, -1, 0, 0, 0, -1;  // top-down, closing along -y_W
  c.X_WG.translation() = Eigen::Vector3d(0, 0, 0.05);
  c.X_WG_pregrasp = c.X_WG * Eigen::Translation3d(0, 0, -0.1);
  c.width_m = 0.06;
  c.contact_thumb_W = Eigen::Vector3d(0, 0.02, 0.05);
  c.contact_finger_W = Eigen::Vector3d(0, -0.02, 0.05);
  const cv::Mat img = drawGraspPlan(frame, grasp::GripperModel{}, c, {});
  for (const Eigen::Vector3d& p : {c.contact_thumb_W, c.contact_finger_W}) {
    const Eigen::Vector2d uv = *frame.camera.project(frame.X_WC.inverse() * p);
    // The ring of radius 6 px: its pixel to the right of the contact is pure red.
    const cv::Vec3b ring = img.at<cv::Vec3b>(static_cast<int>(std::lround(uv.y())),
                                             static_cast<int>(std::lround(uv.x())) + 6);
    EXPECT_GT(ring[2], 200);
    EXPECT_LT(ring[0], 60);
    EXPECT_LT(ring[1], 60);
  }
  EXPECT_THROW(drawGraspPlan(RgbdFrame{}, grasp::GripperModel{}, c, {}), Error);
}

TEST(DrawCollisionEvent, DrawsTheWindowAndNeedsAFrame) {
  GraspCollisionEvent e;
  e.frame_bgr = cv::Mat(480, 640, CV_8UC3, cv::Scalar(100, 100, 100));
  e.source = collision::CollisionSource::kForceTorque;  // no flow: an F/T-only event
  e.monitor.detection.window = cv::Rect(200, 150, 80, 60);
  const cv::Mat img = drawCollisionEvent(e);
  ASSERT_EQ(img.size(), e.frame_bgr.size());
  // The window's left edge (2 px wide) is yellow half-way down; the inside is only dimmed.
  const cv::Vec3b edge = img.at<cv::Vec3b>(180, 200);
  EXPECT_LT(edge[0], 60);
  EXPECT_GT(edge[1], 200);
  EXPECT_GT(edge[2], 200);
  const cv::Vec3b inside = img.at<cv::Vec3b>(180, 240);
  EXPECT_NEAR(inside[0], 0.55 * 100 + 30, 2);
  EXPECT_THROW(drawCollisionEvent(GraspCollisionEvent{}), Error);
}

}  // namespace
}  // namespace nudge::robot
