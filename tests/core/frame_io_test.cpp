// Frame directories: round trip, both layouts of ../shared/real, and broken files.

#include "nudge/core/frame_io.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"
#include "nudge/core/pose.hpp"
#include "support/shared_paths.hpp"
#include "support/temp_dir.hpp"

namespace nudge {
namespace {
namespace fs = std::filesystem;

RgbdFrame syntheticFrame() {
  RgbdFrame f;
  f.camera = CameraModel{64, 48, 50.0, 51.0, 31.5, 23.5};
  f.color = cv::Mat(48, 64, CV_8UC3);
  cv::randu(f.color, 0, 255);
  f.depth_m = cv::Mat(48, 64, CV_32FC1);
  for (int v = 0; v < 48; ++v)
    for (int u = 0; u < 64; ++u) f.depth_m.at<float>(v, u) = 0.5f + 0.001f * static_cast<float>(u + v);
  f.depth_m.at<float>(3, 3) = 0.0f;
  f.X_WC = makePose({0.1, -0.2, 1.3}, 0.3, -0.2, 1.1);
  return f;
}

TEST(FrameIo, RoundTripKeepsColourDepthToTheMillimetreAndPose) {
  const nudge::test::TempDir scratch_dir("frame-io-roundtrip");
  const fs::path& dir = scratch_dir.path();
  const RgbdFrame f = syntheticFrame();
  saveFrame(f, dir);
  EXPECT_EQ(listFrames(dir), std::vector<std::string>{""});
  const RgbdFrame g = loadFrame(dir);
  EXPECT_EQ(cv::norm(f.color, g.color, cv::NORM_INF), 0.0);
  EXPECT_LE(cv::norm(f.depth_m, g.depth_m, cv::NORM_INF), 0.0005 + 1e-6);
  EXPECT_EQ(g.depth_m.at<float>(3, 3), 0.0f);
  EXPECT_TRUE(g.X_WC.isApprox(f.X_WC, 1e-9));
  EXPECT_TRUE(g.pose_known);
  EXPECT_DOUBLE_EQ(g.camera.fy, 51.0);
}

TEST(FrameIo, ReadsTheRealSequencesWithTheirIntrinsicsAndMotion) {
  const fs::path ucn = test::realDir() / "ucn_demo";
  const auto names = listFrames(ucn);
  ASSERT_EQ(names.size(), 9u);
  const RgbdFrame f = loadFrame(ucn, names[0]);
  EXPECT_EQ(f.color.cols, 640);
  EXPECT_NEAR(f.camera.fx, 612.937, 1e-9);
  EXPECT_FALSE(f.pose_known);
  // Median valid depth of the RealSense frames is about 0.85 m (README).
  cv::Mat valid = f.depth_m > 0;
  EXPECT_GT(cv::countNonZero(valid), 0.8 * 640 * 480);
  // pcl_kinect_static: frame 2 is 12.8 mm and 1.18 deg from frame 0 (frame_poses.json).
  const RgbdFrame k2 = loadFrame(test::realDir() / "pcl_kinect_static", "000002");
  EXPECT_NEAR(k2.X_WC.translation().norm(), 0.0128, 0.0005);
  EXPECT_NEAR(rotationAngleDeg(k2.X_WC.linear()), 1.18, 0.02);
}

void expectErrorMentioning(const fs::path& dir, const std::string& needle) {
  try {
    loadFrame(dir);
    FAIL() << "expected an error mentioning " << needle;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(FrameIo, BrokenFilesGiveErrorsNamingTheFileOrField) {
  const nudge::test::TempDir scratch_dir("frame-io-broken");
  const fs::path& dir = scratch_dir.path();
  saveFrame(syntheticFrame(), dir);
  // Missing depth.
  fs::rename(dir / "depth.png", dir / "depth.bak");
  expectErrorMentioning(dir, "depth.png");
  fs::rename(dir / "depth.bak", dir / "depth.png");
  // Garbage colour image.
  fs::copy_file(dir / "color.png", dir / "color.bak");
  std::ofstream(dir / "color.png") << "this is not a png";
  expectErrorMentioning(dir, "color.png");
  fs::remove(dir / "color.png");
  fs::rename(dir / "color.bak", dir / "color.png");
  // Depth of the wrong type (8-bit).
  fs::copy_file(dir / "depth.png", dir / "depth.bak");
  cv::imwrite((dir / "depth.png").string(), cv::Mat(48, 64, CV_8UC1, cv::Scalar(3)));
  expectErrorMentioning(dir, "16-bit");
  fs::remove(dir / "depth.png");
  fs::rename(dir / "depth.bak", dir / "depth.png");
  // Depth of another size.
  fs::copy_file(dir / "depth.png", dir / "depth.bak");
  cv::imwrite((dir / "depth.png").string(), cv::Mat(10, 10, CV_16UC1, cv::Scalar(500)));
  expectErrorMentioning(dir, "depth.png");
  fs::remove(dir / "depth.png");
  fs::rename(dir / "depth.bak", dir / "depth.png");
  // camera.json: malformed, missing field, bad values, non-rotation X_WC.
  const std::string good = readTextFile(dir / "camera.json");
  std::ofstream(dir / "camera.json") << "{ \"width\": 64, ";
  expectErrorMentioning(dir, "camera.json");
  std::ofstream(dir / "camera.json") << R"({"width": 64, "height": 48, "fx": 50, "fy": 51, "cx": 31.5})";
  expectErrorMentioning(dir, "'cy'");
  std::ofstream(dir / "camera.json") << R"({"width": 64, "height": 48, "fx": -5, "fy": 51, "cx": 31.5, "cy": 23.5})";
  expectErrorMentioning(dir, "focal");
  std::ofstream(dir / "camera.json") << R"({"width": 64, "height": 48, "fx": 50, "fy": 51, "cx": 31.5, "cy": 23.5, "X_WC": [2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]})";
  expectErrorMentioning(dir, "X_WC");
  std::ofstream(dir / "camera.json") << R"({"width": 65, "height": 48, "fx": 50, "fy": 51, "cx": 31.5, "cy": 23.5})";
  expectErrorMentioning(dir, "camera.json says");
  std::ofstream(dir / "camera.json") << good;
  EXPECT_NO_THROW(loadFrame(dir));
  // Not a directory at all.
  EXPECT_THROW(loadFrame(dir / "nope"), Error);
  EXPECT_THROW(listFrames(dir / "nope"), Error);
}

}  // namespace
}  // namespace nudge
