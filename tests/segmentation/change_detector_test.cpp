// Tests of the change detector of thesis §3.3.1: synthetic static scenes with seeded colour and
// depth noise and known changed patches, and three real Kinect frames of a static scene.

#include "nudge/segmentation/change_detector.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "nudge/core/check.hpp"
#include "nudge/core/frame_io.hpp"
#include "nudge/core/rng.hpp"
#include "support/shared_paths.hpp"

namespace nudge {
namespace {

constexpr int kW = 640, kH = 480;

/// The ideal (noise-free) scene: a table-like layout of coloured, grey and dark areas, all at 1 m.
struct Scene {
  cv::Mat bgr = cv::Mat(kH, kW, CV_8UC3, cv::Scalar(60, 120, 170));  // light brown "table"
  cv::Mat depth = cv::Mat(kH, kW, CV_32FC1, cv::Scalar(1.0f));
  Scene() {
    cv::rectangle(bgr, cv::Rect(40, 40, 200, 160), cv::Scalar(40, 40, 200), cv::FILLED);     // red
    cv::rectangle(bgr, cv::Rect(300, 40, 200, 160), cv::Scalar(128, 128, 128), cv::FILLED);  // grey
    cv::rectangle(bgr, cv::Rect(40, 260, 200, 160), cv::Scalar(22, 25, 24), cv::FILLED);     // dark
    cv::rectangle(bgr, cv::Rect(300, 260, 200, 160), cv::Scalar(200, 90, 30), cv::FILLED);   // blue
    cv::rectangle(bgr, cv::Rect(540, 40, 80, 400), cv::Scalar(60, 200, 230), cv::FILLED);  // yellow
  }
  /// A deep copy (cv::Mat copies share their pixels).
  Scene clone() const {
    Scene s;
    s.bgr = bgr.clone();
    s.depth = depth.clone();
    return s;
  }
};

/// One capture of `ideal`: per-pixel noise of 2.5 levels, a per-frame brightness gain of 0.5 %
/// (the sensor model's defaults, docs/sensors.md) and 1 mm depth noise.
RgbdFrame capture(const cv::Mat& ideal_bgr, const cv::Mat& ideal_depth, Rng& rng) {
  RgbdFrame f;
  f.camera.width = kW;
  f.camera.height = kH;
  f.color.create(kH, kW, CV_8UC3);
  f.depth_m.create(kH, kW, CV_32FC1);
  const double gain = 1.0 + 0.005 * rng.normal();
  for (int r = 0; r < kH; ++r) {
    for (int c = 0; c < kW; ++c) {
      const cv::Vec3b in = ideal_bgr.at<cv::Vec3b>(r, c);
      cv::Vec3b out;
      for (int k = 0; k < 3; ++k)
        out[k] = cv::saturate_cast<unsigned char>(std::lround(gain * in[k] + 2.5 * rng.normal()));
      f.color.at<cv::Vec3b>(r, c) = out;
      f.depth_m.at<float>(r, c) =
          static_cast<float>(ideal_depth.at<float>(r, c) + 0.001 * rng.normal());
    }
  }
  return f;
}

/// A detector with the 5 background frames of §3.3.1 of the static scene.
ChangeDetector backgroundOf(const Scene& scene, Rng& rng, const ChangeDetectorConfig& config = {}) {
  ChangeDetector detector(config);
  for (int i = 0; i < 5; ++i) detector.addBackground(capture(scene.bgr, scene.depth, rng));
  return detector;
}

/// Fraction of the pixels of `region` flagged, and of the pixels outside it.
std::pair<double, double> flaggedInsideOutside(const cv::Mat& changed, const cv::Rect& region) {
  cv::Mat inside(changed.size(), CV_8UC1, cv::Scalar(0));
  inside(region).setTo(255);
  const double in =
      cv::countNonZero(cv::Mat(changed & inside)) / static_cast<double>(region.area());
  const double out = cv::countNonZero(cv::Mat(changed & ~inside)) /
                     static_cast<double>(changed.total() - region.area());
  return {in, out};
}

TEST(ChangeDetector, FlagsPatchThatChangedColour) {
  Rng rng(1);
  const Scene scene;
  const ChangeDetector detector = backgroundOf(scene, rng);
  // An orange object replaces part of the red area: hue 0 -> 30 deg at similar saturation.
  Scene after = scene.clone();
  const cv::Rect patch(80, 80, 60, 60);
  after.bgr(patch).setTo(cv::Scalar(30, 120, 220));
  const ChangeResult r = detector.detect(capture(after.bgr, after.depth, rng));
  const auto [in, out] = flaggedInsideOutside(r.changed, patch);
  std::printf("colour patch: %.1f %% of the patch, %.3f %% elsewhere; %s\n", 100 * in, 100 * out,
              r.message.c_str());
  EXPECT_GE(in, 0.95);
  EXPECT_LE(out, 0.01);
  EXPECT_TRUE(r.scene_changed);
  // §3.3.1: a hypothesis on the patch counts as moved, one beside it not.
  std::vector<cv::Point> on, beside;
  for (int y = 90; y < 130; ++y) {
    for (int x = 90; x < 130; ++x) {
      on.emplace_back(x, y);
      beside.emplace_back(x + 100, y);
    }
  }
  EXPECT_GT(changedFractionOf(r.changed, makeImageRegion(on)), 0.99);
  EXPECT_LT(changedFractionOf(r.changed, makeImageRegion(beside)), 0.01);
  ASSERT_EQ(r.regions.size(), 1u);
  EXPECT_LE(std::abs(r.regions[0].box.x - patch.x), 2);
  EXPECT_LE(std::abs(r.regions[0].box.width - patch.width), 4);
}

TEST(ChangeDetector, WrapsHueAroundRed) {
  // Red at hue ~355 deg vs ~5 deg is a small change: the chroma vector has no seam at 0/360.
  Rng rng(2);
  Scene scene;
  scene.bgr.setTo(cv::Scalar(60, 30, 200));  // hue ~351 deg (slightly magenta red)
  const ChangeDetector detector = backgroundOf(scene, rng);
  Scene after = scene.clone();
  after.bgr.setTo(cv::Scalar(30, 48, 200));  // hue ~6 deg (slightly orange red)
  const ChangeResult small = detector.detect(capture(after.bgr, after.depth, rng));
  // ~15 deg hue change at s ~ 0.8: chroma distance 0.21 = 5 floor sigmas, flagged everywhere.
  EXPECT_GT(small.changed_fraction, 0.95) << small.message;
  const ChangeResult same = detector.detect(capture(scene.bgr, scene.depth, rng));
  EXPECT_LT(same.changed_fraction, 0.001) << same.message;
}

TEST(ChangeDetector, GreyAndDarkPixelsUseBrightness) {
  Rng rng(3);
  const Scene scene;
  const ChangeDetector detector = backgroundOf(scene, rng);
  Scene after = scene.clone();
  const cv::Rect grey_patch(340, 80, 60, 60), dark_patch(80, 300, 60, 60);
  after.bgr(grey_patch).setTo(cv::Scalar(85, 85, 85));  // grey 128 -> 85: no hue to compare
  after.bgr(dark_patch).setTo(cv::Scalar(55, 60, 58));  // dark 24 -> 58: hue is noise there
  const ChangeResult r = detector.detect(capture(after.bgr, after.depth, rng));
  cv::Mat both(r.changed.size(), CV_8UC1, cv::Scalar(0));
  both(grey_patch).setTo(255);
  both(dark_patch).setTo(255);
  const double in_grey =
      cv::countNonZero(r.changed(grey_patch)) / static_cast<double>(grey_patch.area());
  const double in_dark =
      cv::countNonZero(r.changed(dark_patch)) / static_cast<double>(dark_patch.area());
  const double out = cv::countNonZero(cv::Mat(r.changed & ~both)) /
                     static_cast<double>(r.changed.total() - 2 * grey_patch.area());
  std::printf("grey patch %.1f %%, dark patch %.1f %%, elsewhere %.3f %%\n", 100 * in_grey,
              100 * in_dark, 100 * out);
  EXPECT_GE(in_grey, 0.95);
  EXPECT_GE(in_dark, 0.95);
  EXPECT_LE(out, 0.01);
  EXPECT_EQ(r.regions.size(), 2u);
}

TEST(ChangeDetector, DepthChangeOfSameColour) {
  // An object of the table's colour appears 3 cm above it: only depth sees it.
  Rng rng(4);
  const Scene scene;
  ChangeDetectorConfig no_depth;
  no_depth.use_depth = false;
  const ChangeDetector with = backgroundOf(scene, rng);
  const ChangeDetector without = backgroundOf(scene, rng, no_depth);
  Scene after = scene.clone();
  const cv::Rect patch(250, 220, 40, 30);  // on the brown table
  after.depth(patch).setTo(0.97f);
  const RgbdFrame frame = capture(after.bgr, after.depth, rng);
  const auto [in_with, out_with] = flaggedInsideOutside(with.detect(frame).changed, patch);
  const auto [in_without, out_without] = flaggedInsideOutside(without.detect(frame).changed, patch);
  EXPECT_GE(in_with, 0.95);
  EXPECT_LE(out_with, 0.01);
  EXPECT_LE(in_without, 0.05);
  EXPECT_LE(out_without, 0.01);
}

TEST(ChangeDetector, UnchangedSceneIsNotChanged) {
  Rng rng(5);
  const Scene scene;
  const ChangeDetector detector = backgroundOf(scene, rng);
  for (int trial = 0; trial < 3; ++trial) {
    const ChangeResult r = detector.detect(capture(scene.bgr, scene.depth, rng));
    EXPECT_FALSE(r.scene_changed) << r.message;
    EXPECT_LT(r.changed_fraction, 0.0005) << r.message;
    EXPECT_TRUE(r.regions.empty());
  }
}

TEST(ChangeDetector, UsageErrorsThrow) {
  ChangeDetectorConfig bad;
  bad.false_alarm_probability = 0.0;
  try {
    const ChangeDetector d(bad);
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("false_alarm_probability = 0"), std::string::npos)
        << e.what();
  }
  Rng rng(6);
  const Scene scene;
  ChangeDetector detector;
  const RgbdFrame frame = capture(scene.bgr, scene.depth, rng);
  detector.addBackground(frame);
  EXPECT_THROW(detector.detect(frame), Error);  // one background frame is not enough
  RgbdFrame small = frame;
  small.color = frame.color(cv::Rect(0, 0, 320, 240)).clone();
  small.depth_m = cv::Mat();
  EXPECT_THROW(detector.addBackground(small), Error);
}

// ---- Real Kinect frames of a static scene (../shared/real/pcl_kinect_static) ----------------

/// `frame` seen from `reference`'s camera: for every pixel of the reference with valid depth, the
/// point is moved into `frame`'s camera (X_WC of both, from frame_poses.json), projected, and
/// `frame`'s colour sampled there (bilinear) and its depth mapped back into the reference camera.
/// `valid` is 0 where the point leaves the image, `frame` has no depth there, or `frame` sees a
/// different surface (depth differs by > 3 cm: occlusion).
RgbdFrame warpToReference(const RgbdFrame& frame, const RgbdFrame& reference, cv::Mat& valid) {
  const Eigen::Isometry3d X_FR = frame.X_WC.inverse() * reference.X_WC;
  const Eigen::Isometry3d X_RF = X_FR.inverse();
  const int w = reference.camera.width, h = reference.camera.height;
  cv::Mat map_x(h, w, CV_32FC1, cv::Scalar(-1)), map_y(h, w, CV_32FC1, cv::Scalar(-1));
  RgbdFrame out = reference;
  out.depth_m = cv::Mat(h, w, CV_32FC1, cv::Scalar(0));
  valid = cv::Mat(h, w, CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const float z_ref = reference.depth_m.at<float>(v, u);
      if (!(z_ref > 0.0f)) continue;
      const Eigen::Vector3d p_F = X_FR * reference.camera.backProject(u, v, z_ref);
      const auto uv = frame.camera.project(p_F);
      if (!uv || !frame.camera.contains(*uv)) continue;
      const int uf = static_cast<int>(std::lround(uv->x())),
                vf = static_cast<int>(std::lround(uv->y()));
      if (uf < 0 || vf < 0 || uf >= w || vf >= h) continue;
      const float z_f = frame.depth_m.at<float>(vf, uf);
      if (!(z_f > 0.0f) || std::abs(z_f - p_F.z()) > 0.03) continue;
      map_x.at<float>(v, u) = static_cast<float>(uv->x());
      map_y.at<float>(v, u) = static_cast<float>(uv->y());
      out.depth_m.at<float>(v, u) =
          static_cast<float>((X_RF * frame.camera.backProject(uf, vf, z_f)).z());
      valid.at<unsigned char>(v, u) = 255;
    }
  }
  cv::remap(frame.color, out.color, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  return out;
}

TEST(ChangeDetector, RealStaticKinectSceneIsQuiet) {
  const auto dir = test::realDir() / "pcl_kinect_static";
  const RgbdFrame f0 = loadFrame(dir, "000000");
  const RgbdFrame f1 = loadFrame(dir, "000001");
  const RgbdFrame f2 = loadFrame(dir, "000002");
  // The camera moved by up to 1.2 deg and 13 mm, which shifts the image by ~10 px: compare in
  // frame 0's view, warping frames 1 and 2 into it with their depth and poses. Pixels the warp
  // cannot fill (no depth in frame 0, occluded or out of view in frame 1 or 2) are not compared.
  cv::Mat valid1, valid2;
  const RgbdFrame w1 = warpToReference(f1, f0, valid1);
  const RgbdFrame w2 = warpToReference(f2, f0, valid2);
  const cv::Mat compare = valid1 & valid2;
  // Background: frame 0 and frame 1 as recorded (two frames, with the noise the real sensor had
  // between them; the covariance floors stand in for the three more frames the thesis records).
  ChangeDetector detector;
  detector.addBackground(f0);
  detector.addBackground(w1);
  const ChangeResult r = detector.detect(w2, compare);
  std::printf("real static: %s; compared %.1f %% of the image\n", r.message.c_str(),
              100.0 * r.num_compared / static_cast<double>(compare.total()));
  RecordProperty("changed_percent", std::to_string(100 * r.changed_fraction));
  EXPECT_GT(r.num_compared, 0.7 * static_cast<double>(compare.total()));
  EXPECT_LE(r.changed_fraction, 0.01) << "issue target: <= 1 % of the pixels of a static scene";
  // Sensitivity on the same real noise: a piece of the box (white and blue print) "moved" onto the
  // carpet in frame 2 is found, by colour alone.
  RgbdFrame moved = w2;
  moved.color = w2.color.clone();
  const cv::Rect piece(400, 200, 60, 50), place(150, 380, 60, 50);
  w2.color(piece).copyTo(moved.color(place));
  cv::Mat compare_place = compare.clone();
  compare_place(place).setTo(255);
  ChangeDetectorConfig colour_only;
  colour_only.use_depth = false;
  ChangeDetector colour_detector(colour_only);
  colour_detector.addBackground(f0);
  colour_detector.addBackground(w1);
  const ChangeResult m = colour_detector.detect(moved, compare_place);
  const double found = cv::countNonZero(m.changed(place)) / static_cast<double>(place.area());
  std::printf("real static, pasted piece of the box: %.1f %% found; %s\n", 100 * found,
              m.message.c_str());
  EXPECT_GE(found, 0.9);
  EXPECT_TRUE(m.scene_changed);
  // Colour alone (no depth test) is as quiet.
  const ChangeResult c = colour_detector.detect(w2, compare);
  std::printf("real static, colour only: %s\n", c.message.c_str());
  EXPECT_LE(c.changed_fraction, 0.01);
  // Without the warp the ~10 px image motion of frame 2 shows up as change along every edge:
  // the reason for comparing in a common view.
  ChangeDetector unwarped;
  unwarped.addBackground(f0);
  unwarped.addBackground(f1);
  const ChangeResult raw = unwarped.detect(f2, compare);
  std::printf("real static without warp: %s\n", raw.message.c_str());
  EXPECT_GT(raw.changed_fraction, 3.0 * r.changed_fraction);
}

}  // namespace
}  // namespace nudge
