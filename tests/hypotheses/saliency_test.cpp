// Tests of the saliency cue (thesis §3.1.3): the fast DoG map against a full-resolution reference
// implementation of S = sum_RGB |G(sigma_1) * I - G(sigma_N) * I|, its peak on a distinct blob,
// the thresholded regions, the covered-mask rule, bad input, and every real frame.

#include "nudge/hypotheses/saliency.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "nudge/core/check.hpp"
#include "nudge/core/frame_io.hpp"
#include "nudge/core/rng.hpp"

namespace nudge {
namespace {

/// A grey-brown table-like background with fine noise texture (+-20 per channel, sigma 1.5 px).
cv::Mat background(cv::Size size, std::uint64_t seed) {
  Rng rng(seed);
  cv::Mat image(size, CV_8UC3);
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      cv::Vec3b& c = image.at<cv::Vec3b>(y, x);
      c = cv::Vec3b(static_cast<unsigned char>(90 + rng.index(41)),
                    static_cast<unsigned char>(110 + rng.index(41)),
                    static_cast<unsigned char>(130 + rng.index(41)));
    }
  }
  cv::GaussianBlur(image, image, cv::Size(0, 0), 1.5);
  return image;
}

/// The §3.1.3 map computed directly: full-resolution Gaussian blurs, no shrinking.
cv::Mat referenceSaliency(const cv::Mat& bgr, double sigma_wide, double sigma_narrow) {
  cv::Mat image, wide, narrow, diff, s;
  bgr.convertTo(image, CV_32FC3);
  cv::GaussianBlur(image, wide, cv::Size(0, 0), sigma_wide, sigma_wide, cv::BORDER_REFLECT_101);
  cv::GaussianBlur(image, narrow, cv::Size(0, 0), sigma_narrow, sigma_narrow,
                   cv::BORDER_REFLECT_101);
  cv::absdiff(wide, narrow, diff);
  cv::transform(diff, s, cv::Matx13f(1.0f, 1.0f, 1.0f));
  double max_value = 0.0;
  cv::minMaxLoc(s, nullptr, &max_value);
  return s / max_value;
}

cv::Mat discMask(cv::Size size, cv::Point centre, int radius) {
  cv::Mat mask(size, CV_8UC1, cv::Scalar(0));
  cv::circle(mask, centre, radius, cv::Scalar(255), cv::FILLED);
  return mask;
}

std::size_t countInMask(const ImageRegion& region, const cv::Mat& mask) {
  std::size_t n = 0;
  for (const cv::Point& p : region.pixels) n += mask.at<unsigned char>(p) != 0 ? 1 : 0;
  return n;
}

TEST(Saliency, FastMapMatchesFullResolutionReference) {
  // 320x240: the sigmas scale with the width to 40 and 5 px; the wide blur runs on a 40x30 image.
  cv::Mat image = background({320, 240}, 3);
  cv::circle(image, {220, 100}, 18, cv::Scalar(40, 160, 40), cv::FILLED);
  cv::rectangle(image, cv::Rect(40, 150, 50, 30), cv::Scalar(200, 60, 30), cv::FILLED);
  const cv::Mat fast = saliencyMap(image);
  const cv::Mat reference = referenceSaliency(image, 40.0, 5.0);
  cv::Mat err;
  cv::absdiff(fast, reference, err);
  double max_err = 0.0;
  cv::minMaxLoc(err, nullptr, &max_err);
  EXPECT_LT(max_err, 0.03);
  EXPECT_LT(cv::mean(err)[0], 0.005);

  // At 640x480 (sigma 80 and 10, both shrunk) as well.
  cv::Mat big;
  cv::resize(image, big, {640, 480}, 0, 0, cv::INTER_LINEAR);
  cv::absdiff(saliencyMap(big), referenceSaliency(big, 80.0, 10.0), err);
  cv::minMaxLoc(err, nullptr, &max_err);
  EXPECT_LT(max_err, 0.03);
  EXPECT_LT(cv::mean(err)[0], 0.005);
}

TEST(Saliency, FastMapMatchesReferenceOnARealFrame) {
  const RgbdFrame frame =
      loadFrame(std::filesystem::path(NUDGE_SHARED_DIR) / "real" / "ucn_demo", "000005");
  cv::Mat err;
  cv::absdiff(saliencyMap(frame.color), referenceSaliency(frame.color, 80.0, 10.0), err);
  double max_err = 0.0;
  cv::minMaxLoc(err, nullptr, &max_err);
  EXPECT_LT(max_err, 0.04);            // measured 0.030
  EXPECT_LT(cv::mean(err)[0], 0.005);  // measured 0.004
}

TEST(Saliency, MapIsNormalizedAndPeaksOnTheBlob) {
  cv::Mat image = background({640, 480}, 5);
  const cv::Point centre(430, 190);
  const int radius = 30;
  cv::circle(image, centre, radius, cv::Scalar(30, 200, 230), cv::FILLED);  // a yellow can top
  const cv::Mat s = saliencyMap(image);
  ASSERT_EQ(s.type(), CV_32FC1);
  ASSERT_EQ(s.size(), image.size());
  double lo = 0.0, hi = 0.0;
  cv::Point argmax;
  cv::minMaxLoc(s, &lo, &hi, nullptr, &argmax);
  EXPECT_GE(lo, 0.0);
  EXPECT_FLOAT_EQ(static_cast<float>(hi), 1.0f);
  EXPECT_LE(cv::norm(argmax - centre), radius) << "argmax at " << argmax.x << ", " << argmax.y;
}

TEST(Saliency, RegionCoversTheBlob) {
  cv::Mat image = background({640, 480}, 5);
  const cv::Point centre(430, 190);
  const int radius = 30;
  cv::circle(image, centre, radius, cv::Scalar(30, 200, 230), cv::FILLED);
  const cv::Mat blob = discMask(image.size(), centre, radius);
  const std::vector<ImageRegion> regions = findSalientRegions(image);
  ASSERT_EQ(regions.size(), 1u);  // the noise texture is smoothed away by sigma_N = 10 px
  const ImageRegion& r = regions.front();
  const double blob_area = static_cast<double>(cv::countNonZero(blob));
  const double inside = static_cast<double>(countInMask(r, blob));
  EXPECT_GE(inside / blob_area, 0.8) << "the region misses the blob";
  EXPECT_GE(inside / static_cast<double>(r.area()), 0.8) << "the region spills onto the table";
  EXPECT_TRUE(r.box.contains(centre));
}

TEST(Saliency, CoveredRegionsAreDroppedAndTinyOnesToo) {
  cv::Mat image = background({640, 480}, 9);
  cv::circle(image, {200, 240}, 30, cv::Scalar(200, 60, 30), cv::FILLED);
  cv::circle(image, {470, 240}, 30, cv::Scalar(30, 60, 200), cv::FILLED);
  const std::vector<ImageRegion> all = findSalientRegions(image);
  ASSERT_EQ(all.size(), 2u);

  // Cover the left blob by 80 %: only the right one remains. Cover 30 %: both remain.
  cv::Mat covered(image.size(), CV_8UC1, cv::Scalar(0));
  const ImageRegion& left = all[0].box.x < all[1].box.x ? all[0] : all[1];
  std::size_t n = 0;
  for (const cv::Point& p : left.pixels) {
    if (n++ < left.area() * 8 / 10) covered.at<unsigned char>(p) = 255;
  }
  const std::vector<ImageRegion> uncovered = findSalientRegions(image, {}, covered);
  ASSERT_EQ(uncovered.size(), 1u);
  EXPECT_GT(uncovered[0].box.x, 320);
  covered.setTo(0);
  n = 0;
  for (const cv::Point& p : left.pixels) {
    if (n++ < left.area() * 3 / 10) covered.at<unsigned char>(p) = 255;
  }
  EXPECT_EQ(findSalientRegions(image, {}, covered).size(), 2u);

  // With min_area_px above the blobs' area nothing is left.
  SaliencyConfig config;
  config.min_area_px = 20000;
  EXPECT_TRUE(findSalientRegions(image, config).empty());
}

TEST(Saliency, UniformImageHasNoSaliency) {
  const cv::Mat image(480, 640, CV_8UC3, cv::Scalar(120, 130, 140));
  const cv::Mat s = saliencyMap(image);
  EXPECT_EQ(cv::countNonZero(s), 0);
  EXPECT_TRUE(findSalientRegions(image).empty());
}

TEST(Saliency, BadInputIsRefusedOrEmpty) {
  EXPECT_THROW(saliencyMap(cv::Mat()), Error);
  EXPECT_THROW(findSalientRegions(cv::Mat()), Error);
  EXPECT_THROW(saliencyMap(cv::Mat(480, 640, CV_8UC1, cv::Scalar(0))), Error);
  const cv::Mat one(1, 1, CV_8UC3, cv::Scalar(0, 0, 255));
  EXPECT_EQ(saliencyMap(one).size(), one.size());
  EXPECT_TRUE(findSalientRegions(one).empty());
  const cv::Mat image = background({640, 480}, 1);
  EXPECT_THROW(findSalientRegions(image, {}, cv::Mat(240, 320, CV_8UC1, cv::Scalar(0))), Error);
  EXPECT_THROW(findSalientRegions(image, {}, cv::Mat(480, 640, CV_32FC1, cv::Scalar(0))), Error);

  const auto message = [&](SaliencyConfig config) -> std::string {
    try {
      saliencyMap(image, config);
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  SaliencyConfig c;
  c.sigma_wide_px = 5.0;  // below sigma_narrow_px
  EXPECT_NE(message(c).find("sigma_wide_px"), std::string::npos);
  c = {};
  c.relative_threshold = 1.0;
  EXPECT_NE(message(c).find("relative_threshold"), std::string::npos);
  c = {};
  c.max_covered_fraction = -0.1;
  EXPECT_NE(message(c).find("max_covered_fraction"), std::string::npos);
}

TEST(Saliency, RunsOnEveryRealFrame) {
  const std::filesystem::path real = std::filesystem::path(NUDGE_SHARED_DIR) / "real";
  int frames = 0;
  for (const char* sample : {"ucn_demo", "pcl_milk_cartoon", "pcl_kinect_static"}) {
    for (const std::string& name : listFrames(real / sample)) {
      const RgbdFrame frame = loadFrame(real / sample, name);
      const cv::Mat s = saliencyMap(frame.color);
      double lo = 0.0, hi = 0.0;
      cv::minMaxLoc(s, &lo, &hi);
      EXPECT_GE(lo, 0.0);
      EXPECT_FLOAT_EQ(static_cast<float>(hi), 1.0f);
      const std::vector<ImageRegion> regions = findSalientRegions(frame.color);
      EXPECT_GE(regions.size(), 1u) << sample << "/" << name;  // the peak itself is a region
      const double max_area =
          SaliencyConfig{}.max_area_fraction * static_cast<double>(frame.color.total());
      for (const ImageRegion& r : regions) {
        EXPECT_GE(r.area(), 400u);
        EXPECT_LE(static_cast<double>(r.area()), max_area);
      }
      ++frames;
    }
  }
  EXPECT_EQ(frames, 13);
}

}  // namespace
}  // namespace nudge
