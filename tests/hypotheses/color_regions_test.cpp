// Tests of the single-coloured region cue (thesis §3.1.1): a uniform patch on a textured
// background is found with its exact pixels, nested duplicates are removed with the IoU rule,
// pixels are mapped back to full resolution, bad input is refused, and every real frame of
// ../shared/real runs.

#include "nudge/hypotheses/color_regions.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "nudge/core/check.hpp"
#include "nudge/core/frame_io.hpp"
#include "nudge/core/rng.hpp"

namespace nudge {
namespace {

/// Colour noise, each channel uniform in [lo, hi], blurred with sigma = 1.5 px into a fine texture
/// (grain of a few pixels, like wood or carpet) in which no region is stable for long.
cv::Mat texturedNoise(cv::Size size, std::uint64_t seed, int lo = 60, int hi = 200) {
  Rng rng(seed);
  cv::Mat image(size, CV_8UC3);
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      cv::Vec3b& c = image.at<cv::Vec3b>(y, x);
      for (int k = 0; k < 3; ++k)
        c[k] = static_cast<unsigned char>(lo + rng.index(static_cast<std::uint64_t>(hi - lo + 1)));
    }
  }
  cv::GaussianBlur(image, image, cv::Size(0, 0), 1.5);
  return image;
}

double iou(const ImageRegion& region, const cv::Rect& rect) {
  std::size_t inside = 0;
  for (const cv::Point& p : region.pixels) inside += rect.contains(p) ? 1 : 0;
  const double uni =
      static_cast<double>(region.area() + static_cast<std::size_t>(rect.area()) - inside);
  return uni > 0.0 ? static_cast<double>(inside) / uni : 0.0;
}

double bestIou(const std::vector<ImageRegion>& regions, const cv::Rect& rect) {
  double best = 0.0;
  for (const ImageRegion& r : regions) best = std::max(best, iou(r, rect));
  return best;
}

/// A uniform red rectangle (BGR (30, 30, 200) with +-4 levels of sensor noise) on textured noise.
/// The noise matters: MSCR measures stability while a region grows, and a mathematically constant
/// patch is complete at the first threshold step and never grows, so it is never reported; every
/// camera image has the noise.
cv::Mat redPatchScene(const cv::Rect& rect, cv::Size size = {640, 480}, std::uint64_t seed = 7) {
  cv::Mat image = texturedNoise(size, seed);
  Rng rng(seed + 1);
  for (int y = rect.y; y < rect.y + rect.height; ++y) {
    for (int x = rect.x; x < rect.x + rect.width; ++x) {
      const int n = static_cast<int>(rng.index(9)) - 4;
      image.at<cv::Vec3b>(y, x) =
          cv::Vec3b(static_cast<unsigned char>(30 + n), static_cast<unsigned char>(30 + n),
                    static_cast<unsigned char>(200 + n));
    }
  }
  return image;
}

std::vector<cv::Point> rectPixels(const cv::Rect& rect) {
  std::vector<cv::Point> pixels;
  for (int y = rect.y; y < rect.y + rect.height; ++y) {
    for (int x = rect.x; x < rect.x + rect.width; ++x) pixels.emplace_back(x, y);
  }
  return pixels;
}

TEST(ColorRegions, FindsUniformPatchOnTexturedNoise) {
  // Even and odd corners: with downscale 2 an odd corner falls inside a 2x2 block.
  for (const cv::Rect rect : {cv::Rect(200, 150, 60, 40), cv::Rect(401, 277, 60, 40)}) {
    const std::vector<ImageRegion> regions = findColorRegions(redPatchScene(rect));
    ASSERT_FALSE(regions.empty());
    EXPECT_GE(bestIou(regions, rect), 0.8) << "rect at " << rect.x << ", " << rect.y;
  }
}

TEST(ColorRegions, FindsPatchAtEveryDownscale) {
  const cv::Rect rect(200, 150, 60, 40);
  const cv::Mat image = redPatchScene(rect);
  for (int downscale : {1, 2, 4}) {
    ColorRegionConfig config;
    config.downscale = downscale;
    EXPECT_GE(bestIou(findColorRegions(image, config), rect), 0.8) << "downscale " << downscale;
  }
}

TEST(ColorRegions, AreaLimitsScaleWithImageSize) {
  // The same scene at 2x: the patch is 120x80 and must still be found (max_area_px scales to 4x).
  const cv::Rect rect(400, 300, 120, 80);
  const std::vector<ImageRegion> regions = findColorRegions(redPatchScene(rect, {1280, 960}));
  EXPECT_GE(bestIou(regions, rect), 0.8);
  // A patch below min_area_px (16x16 = 256 < 400 px) is not reported at 640x480.
  const cv::Rect tiny(300, 200, 16, 16);
  EXPECT_LT(bestIou(findColorRegions(redPatchScene(tiny)), tiny), 0.5);
}

TEST(ColorRegions, RegionsAreFullResolutionDistinctAndBoxed) {
  const cv::Mat image = redPatchScene(cv::Rect(201, 151, 60, 40));
  const std::vector<ImageRegion> regions = findColorRegions(image);
  ASSERT_FALSE(regions.empty());
  const cv::Rect bounds(0, 0, image.cols, image.rows);
  const ColorRegionConfig config;
  for (std::size_t i = 0; i < regions.size(); ++i) {
    const ImageRegion& r = regions[i];
    ASSERT_FALSE(r.pixels.empty());
    EXPECT_GE(static_cast<int>(r.area()), config.min_area_px);
    EXPECT_LE(static_cast<int>(r.area()), config.max_area_px);
    std::set<std::pair<int, int>> unique;
    int x0 = image.cols, y0 = image.rows, x1 = -1, y1 = -1;
    for (const cv::Point& p : r.pixels) {
      ASSERT_TRUE(bounds.contains(p));
      unique.insert({p.x, p.y});
      x0 = std::min(x0, p.x);
      y0 = std::min(y0, p.y);
      x1 = std::max(x1, p.x);
      y1 = std::max(y1, p.y);
    }
    EXPECT_EQ(unique.size(), r.area()) << "region " << i << " repeats pixels";
    EXPECT_EQ(r.box, cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1));
    if (i > 0) {
      EXPECT_GE(regions[i - 1].area(), r.area()) << "not sorted by area";
    }
  }
}

TEST(ColorRegions, NoTwoResultsAreNearDuplicates) {
  const cv::Mat image = redPatchScene(cv::Rect(200, 150, 60, 40));
  const std::vector<ImageRegion> regions = findColorRegions(image);
  const auto index = [](const ImageRegion& r) {
    std::set<std::pair<int, int>> s;
    for (const cv::Point& p : r.pixels) s.insert({p.x, p.y});
    return s;
  };
  for (std::size_t i = 0; i < regions.size(); ++i) {
    const auto a = index(regions[i]);
    for (std::size_t j = i + 1; j < regions.size(); ++j) {
      std::size_t inter = 0;
      for (const cv::Point& p : regions[j].pixels) inter += a.count({p.x, p.y});
      const double u = static_cast<double>(regions[i].area() + regions[j].area() - inter);
      EXPECT_LE(static_cast<double>(inter) / u, 0.9) << "regions " << i << " and " << j;
    }
  }
}

TEST(ColorRegions, RemoveDuplicatesKeepsTheLargerOfNearIdenticalRegions) {
  const ImageRegion a = makeImageRegion(rectPixels({10, 10, 10, 10}));  // 100 px
  ImageRegion b = makeImageRegion(rectPixels({10, 10, 10, 10}));        // a minus 5 px: IoU 0.95
  b.pixels.resize(95);
  b = makeImageRegion(b.pixels);
  const ImageRegion c = makeImageRegion(rectPixels({10, 10, 10, 5}));   // half of a: IoU 0.5
  const ImageRegion d = makeImageRegion(rectPixels({50, 50, 10, 10}));  // disjoint, same size
  const std::vector<ImageRegion> kept = removeDuplicateRegions({b, c, a, d}, 0.9);
  ASSERT_EQ(kept.size(), 3u);
  EXPECT_EQ(kept[0].area(), 100u);
  EXPECT_EQ(kept[1].area(), 100u);
  EXPECT_EQ(kept[2].area(), 50u);
  EXPECT_TRUE(kept[0].box == a.box || kept[0].box == d.box);
  EXPECT_TRUE(kept[1].box == a.box || kept[1].box == d.box);
  // With a threshold of 0.96 the 0.95 pair is no longer a duplicate.
  EXPECT_EQ(removeDuplicateRegions({b, c, a, d}, 0.96).size(), 4u);
  EXPECT_THROW(removeDuplicateRegions({a}, 0.0), Error);
}

TEST(ColorRegions, BadInputIsRefusedOrEmpty) {
  EXPECT_THROW(findColorRegions(cv::Mat()), Error);
  EXPECT_THROW(findColorRegions(cv::Mat(480, 640, CV_8UC1, cv::Scalar(0))), Error);
  EXPECT_THROW(findColorRegions(cv::Mat(480, 640, CV_32FC3, cv::Scalar(0))), Error);
  EXPECT_TRUE(findColorRegions(cv::Mat(1, 1, CV_8UC3, cv::Scalar(0, 0, 255))).empty());
  EXPECT_TRUE(findColorRegions(cv::Mat(2, 2, CV_8UC3, cv::Scalar(0, 0, 255))).empty());
  EXPECT_TRUE(findColorRegions(cv::Mat(480, 640, CV_8UC3, cv::Scalar(90, 90, 90))).size() <= 1u);
}

TEST(ColorRegions, InvalidConfigNamesTheField) {
  const cv::Mat image = redPatchScene(cv::Rect(200, 150, 60, 40));
  const auto message = [&](ColorRegionConfig config) -> std::string {
    try {
      findColorRegions(image, config);
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  ColorRegionConfig c;
  c.min_area_px = 0;
  EXPECT_NE(message(c).find("min_area_px"), std::string::npos);
  c = {};
  c.max_area_px = 10;
  EXPECT_NE(message(c).find("max_area_px"), std::string::npos);
  c = {};
  c.downscale = 3;
  EXPECT_NE(message(c).find("downscale = 3"), std::string::npos);
  c = {};
  c.edge_blur_size = 4;
  EXPECT_NE(message(c).find("edge_blur_size"), std::string::npos);
  c = {};
  c.duplicate_iou = 1.5;
  EXPECT_NE(message(c).find("duplicate_iou"), std::string::npos);
  c = {};
  c.min_diversity = 1.0;
  EXPECT_NE(message(c).find("min_diversity"), std::string::npos);
}

TEST(ColorRegions, OpenCvEngineRunsToo) {
  const std::filesystem::path dir = std::filesystem::path(NUDGE_SHARED_DIR) / "real" / "ucn_demo";
  const RgbdFrame frame = loadFrame(dir, "000000");
  ColorRegionConfig config;
  config.engine = ColorRegionEngine::kOpenCv;
  const std::vector<ImageRegion> regions = findColorRegions(frame.color, config);
  EXPECT_GE(regions.size(), 10u);
  for (const ImageRegion& r : regions) {
    EXPECT_GE(static_cast<int>(r.area()), config.min_area_px);
    EXPECT_LE(static_cast<int>(r.area()), config.max_area_px);
  }
  EXPECT_TRUE(findColorRegions(cv::Mat(2, 2, CV_8UC3, cv::Scalar(0, 0, 255)), config).empty());
}

TEST(ColorRegions, IsDeterministic) {
  const cv::Mat image = redPatchScene(cv::Rect(200, 150, 60, 40));
  const std::vector<ImageRegion> a = findColorRegions(image);
  const std::vector<ImageRegion> b = findColorRegions(image);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i].pixels, b[i].pixels);
}

TEST(ColorRegions, RunsOnEveryRealFrame) {
  const std::filesystem::path real = std::filesystem::path(NUDGE_SHARED_DIR) / "real";
  int frames = 0;
  for (const char* sample : {"ucn_demo", "pcl_milk_cartoon", "pcl_kinect_static"}) {
    for (const std::string& name : listFrames(real / sample)) {
      const RgbdFrame frame = loadFrame(real / sample, name);
      const std::vector<ImageRegion> regions = findColorRegions(frame.color);
      // Cluttered real scenes give tens of stable regions, never none and never thousands.
      EXPECT_GE(regions.size(), 10u) << sample << "/" << name;
      EXPECT_LE(regions.size(), 500u) << sample << "/" << name;
      const cv::Rect bounds(0, 0, frame.color.cols, frame.color.rows);
      for (const ImageRegion& r : regions) {
        ASSERT_EQ(r.box & bounds, r.box) << sample << "/" << name;
      }
      ++frames;
    }
  }
  EXPECT_EQ(frames, 13);
}

}  // namespace
}  // namespace nudge
