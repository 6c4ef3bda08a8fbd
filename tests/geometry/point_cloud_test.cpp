#include "nudge/geometry/point_cloud.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "geometry/synthetic_scene.hpp"
#include "nudge/core/check.hpp"
#include "nudge/core/pose.hpp"

namespace nudge {
namespace {

/// A small frame with a depth ramp, a few invalid pixels and a per-pixel colour code.
RgbdFrame makeFrame(int w, int h) {
  RgbdFrame f;
  f.camera.width = w;
  f.camera.height = h;
  f.camera.fx = 50.0;
  f.camera.fy = 55.0;
  f.camera.cx = (w - 1) / 2.0;
  f.camera.cy = (h - 1) / 2.0;
  f.depth_m = cv::Mat(h, w, CV_32FC1);
  f.color = cv::Mat(h, w, CV_8UC3);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      f.depth_m.at<float>(v, u) = 0.5f + 0.01f * u + 0.02f * v;
      f.color.at<cv::Vec3b>(v, u) = cv::Vec3b(static_cast<uchar>(u), static_cast<uchar>(v), 7);
    }
  }
  f.depth_m.at<float>(0, 0) = 0.0f;                                       // invalid
  f.depth_m.at<float>(1, 2) = std::numeric_limits<float>::quiet_NaN();    // invalid
  f.depth_m.at<float>(2, 3) = 9.0f;                                       // beyond max depth
  f.depth_m.at<float>(3, 4) = 0.05f;                                      // below min depth
  f.X_WC = makePose({0.3, -0.2, 1.1}, 0.4, -0.3, 1.2);
  return f;
}

TEST(OrganizedCloud, BackProjectsEveryValidPixelIntoTheWorld) {
  const RgbdFrame f = makeFrame(20, 12);
  const OrganizedCloud oc = makeOrganizedCloud(f);
  ASSERT_EQ(oc.width, 20);
  ASSERT_EQ(oc.height, 12);
  ASSERT_EQ(oc.index.size(), 240u);
  EXPECT_EQ(oc.cloud.size(), 240u - 4u);
  EXPECT_TRUE(oc.cloud.validate().empty());
  EXPECT_FALSE(oc.cloud.hasNormals());
  EXPECT_EQ(oc.at(0, 0), -1);
  EXPECT_EQ(oc.at(2, 1), -1);
  EXPECT_EQ(oc.at(3, 2), -1);
  EXPECT_EQ(oc.at(4, 3), -1);
  int expected_index = 0;
  for (int v = 0; v < 12; ++v) {
    for (int u = 0; u < 20; ++u) {
      const int i = oc.at(u, v);
      if (i < 0) continue;
      EXPECT_EQ(i, expected_index++) << "valid cells are numbered row-major";
      const double z = f.depth_m.at<float>(v, u);
      const Eigen::Vector3d p_W = f.X_WC * f.camera.backProject(u, v, z);
      EXPECT_LT((oc.cloud.points_W[i].cast<double>() - p_W).norm(), 1e-5);
      EXPECT_EQ(oc.cloud.pixels[i], Eigen::Vector2i(u, v));
      EXPECT_EQ(oc.cloud.colors[i], Rgb8(7, static_cast<uint8_t>(v), static_cast<uint8_t>(u)))
          << "BGR must become RGB";
      EXPECT_EQ(oc.atPixel(u, v), i);
    }
  }
  EXPECT_EQ(oc.atPixel(-1, 0), -1);
  EXPECT_EQ(oc.atPixel(20, 0), -1);
  EXPECT_TRUE(oc.cameraOrigin_W().isApprox(f.X_WC.translation()));
}

TEST(OrganizedCloud, StrideKeepsEveryKthPixel) {
  const RgbdFrame f = makeFrame(20, 11);
  CloudConfig config;
  config.pixel_stride = 3;
  const OrganizedCloud oc = makeOrganizedCloud(f, config);
  EXPECT_EQ(oc.width, 7);   // ceil(20 / 3)
  EXPECT_EQ(oc.height, 4);  // ceil(11 / 3)
  EXPECT_EQ(oc.stride, 3);
  EXPECT_EQ(oc.cloud.size(), 7u * 4u - 1u);  // (0, 0) is invalid; (3, 4)-type holes are off-grid
  for (std::size_t i = 0; i < oc.cloud.size(); ++i) {
    EXPECT_EQ(oc.cloud.pixels[i].x() % 3, 0);
    EXPECT_EQ(oc.cloud.pixels[i].y() % 3, 0);
  }
  EXPECT_EQ(oc.atPixel(3, 3), oc.at(1, 1));
  EXPECT_EQ(oc.atPixel(4, 3), -1) << "off-grid pixel";
}

TEST(OrganizedCloud, DepthRangeIsApplied) {
  const RgbdFrame f = makeFrame(20, 12);
  CloudConfig config;
  config.min_depth_m = 0.6;
  config.max_depth_m = 0.7;
  const OrganizedCloud oc = makeOrganizedCloud(f, config);
  ASSERT_GT(oc.cloud.size(), 0u);
  for (std::size_t c = 0; c < oc.index.size(); ++c) {
    const int u = static_cast<int>(c) % oc.width, v = static_cast<int>(c) / oc.width;
    const float z = f.depth_m.at<float>(v, u);
    EXPECT_EQ(oc.index[c] >= 0, z >= 0.6f && z <= 0.7f) << "pixel " << u << "," << v;
  }
}

TEST(OrganizedCloud, RejectsInvalidInputWithAMessage) {
  RgbdFrame f = makeFrame(20, 12);
  CloudConfig bad;
  bad.pixel_stride = 0;
  try {
    makeOrganizedCloud(f, bad);
    FAIL() << "expected nudge::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("pixel_stride = 0"), std::string::npos) << e.what();
  }
  bad = CloudConfig{};
  bad.max_depth_m = 0.05;
  EXPECT_THROW(makeOrganizedCloud(f, bad), Error);
  f.depth_m = cv::Mat(5, 5, CV_32FC1, cv::Scalar(1.0));
  EXPECT_THROW(makeOrganizedCloud(f), Error);
}

TEST(PointCloud, PushBackSubsetAndInvariant) {
  PointCloud c;
  c.push_back({1, 2, 3}, Rgb8(1, 2, 3), {4, 5});
  c.push_back({4, 5, 6});
  EXPECT_EQ(c.size(), 2u);
  EXPECT_TRUE(c.validate().empty());
  EXPECT_EQ(c.pixels[1], PointCloud::noPixel());
  EXPECT_THROW(c.push_back({0, 0, 0}, {0, 0, 1}, Rgb8::Zero(), PointCloud::noPixel()), Error)
      << "adding a normal to a cloud without normals breaks the invariant";

  PointCloud with_n;
  with_n.push_back({1, 0, 0}, {0, 0, 1}, Rgb8(9, 9, 9), PointCloud::noPixel());
  with_n.push_back({2, 0, 0}, {0, 1, 0}, Rgb8(8, 8, 8), {3, 4});
  EXPECT_THROW(with_n.push_back({0, 0, 0}), Error);
  const std::vector<int> idx = {1, 1, 0};
  const PointCloud s = with_n.subset(idx);
  ASSERT_EQ(s.size(), 3u);
  EXPECT_TRUE(s.validate().empty());
  EXPECT_EQ(s.points_W[0], Eigen::Vector3f(2, 0, 0));
  EXPECT_EQ(s.normals_W[2], Eigen::Vector3f(0, 0, 1));
  EXPECT_EQ(s.pixels[0], Eigen::Vector2i(3, 4));
  const std::vector<int> bad = {2};
  EXPECT_THROW(with_n.subset(bad), Error);

  PointCloud broken = with_n;
  broken.colors.pop_back();
  EXPECT_FALSE(broken.validate().empty());
}

TEST(PointCloud, TransformedMapsPointsAndNormals) {
  PointCloud c;
  c.push_back({1, 0, 0}, {0, 0, 1}, Rgb8::Zero(), PointCloud::noPixel());
  const Eigen::Isometry3d X = makePose({0.1, 0.2, 0.3}, 0.0, 0.0, M_PI / 2);
  const PointCloud t = c.transformed(X);
  EXPECT_LT((t.points_W[0] - Eigen::Vector3f(0.1f, 1.2f, 0.3f)).norm(), 1e-6f);
  EXPECT_LT((t.normals_W[0] - Eigen::Vector3f(0, 0, 1)).norm(), 1e-6f);
  const PointCloud f = PointCloud::fromPoints({{1, 2, 3}, {4, 5, 6}});
  EXPECT_EQ(f.size(), 2u);
  EXPECT_TRUE(f.validate().empty());
}

}  // namespace
}  // namespace nudge
