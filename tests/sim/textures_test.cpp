// Environment textures: sizes and types, determinism per generator state, enough fine texture
// for stereo matching with modest contrast on tables, and a wall that is not a plain void.

#include "nudge/sim/textures.hpp"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "nudge/core/check.hpp"

namespace nudge::sim {
namespace {

constexpr TableTexture kKinds[] = {TableTexture::kWood, TableTexture::kGingham,
                                   TableTexture::kLinen, TableTexture::kSpeckledLaminate,
                                   TableTexture::kStripedCloth};

bool identical(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

/// Standard deviation of the grey image after removing its 31-px local mean: the fine texture
/// a block matcher with 5–15 px windows sees.
double fineTextureStd(const cv::Mat& bgr) {
  cv::Mat grey, blurred;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  grey.convertTo(grey, CV_32F);
  cv::blur(grey, blurred, cv::Size(31, 31));
  cv::Scalar mean, stddev;
  cv::meanStdDev(grey - blurred, mean, stddev);
  return stddev[0];
}

/// Fraction of 16×16 blocks whose grey standard deviation is at least 1.5 levels: where stereo
/// finds something to match.
double texturedBlockFraction(const cv::Mat& bgr) {
  cv::Mat grey;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  int textured = 0, total = 0;
  for (int y = 0; y + 16 <= grey.rows; y += 16) {
    for (int x = 0; x + 16 <= grey.cols; x += 16) {
      cv::Scalar m, s;
      cv::meanStdDev(grey(cv::Rect(x, y, 16, 16)), m, s);
      textured += s[0] >= 1.5;
      ++total;
    }
  }
  return static_cast<double>(textured) / total;
}

TEST(Textures, TableTexturesHaveTheRequestedSizeAndType) {
  for (const auto kind : kKinds) {
    for (const int size : {16, 100, 1024}) {
      Rng rng(3);
      const cv::Mat t = makeTableTexture(kind, rng, size);
      EXPECT_EQ(t.type(), CV_8UC3);
      EXPECT_EQ(t.rows, size);
      EXPECT_EQ(t.cols, size);
    }
  }
  Rng rng(3);
  const cv::Mat wall = makeBackgroundTexture(rng);
  EXPECT_EQ(wall.type(), CV_8UC3);
  EXPECT_EQ(wall.size(), cv::Size(1024, 1024));
}

TEST(Textures, SameGeneratorStateGivesIdenticalImages) {
  for (const auto kind : kKinds) {
    Rng a(17), b(17), c(18);
    const cv::Mat ta = makeTableTexture(kind, a, 256), tb = makeTableTexture(kind, b, 256);
    const cv::Mat tc = makeTableTexture(kind, c, 256);
    EXPECT_TRUE(identical(ta, tb)) << static_cast<int>(kind);
    EXPECT_FALSE(identical(ta, tc)) << static_cast<int>(kind);
    // Both generators advanced by the same draws.
    EXPECT_EQ(a.bits(), b.bits());
  }
  Rng a(5), b(5), c(6);
  EXPECT_TRUE(identical(makeBackgroundTexture(a, 256), makeBackgroundTexture(b, 256)));
  EXPECT_FALSE(identical(makeBackgroundTexture(a, 256), makeBackgroundTexture(c, 256)));
}

TEST(Textures, TablesAreFinelyTexturedWithModestContrast) {
  for (const auto kind : kKinds) {
    for (std::uint64_t seed = 0; seed < 4; ++seed) {
      SCOPED_TRACE(testing::Message() << "kind " << static_cast<int>(kind) << " seed " << seed);
      Rng rng(seed);
      const cv::Mat t = makeTableTexture(kind, rng, 1024);
      const double fine = fineTextureStd(t);
      EXPECT_GT(fine, 1.5);   // structure at stereo-window scale
      EXPECT_LT(fine, 25.0);  // but no harsh high-contrast pattern
      EXPECT_GT(texturedBlockFraction(t), 0.9);
      cv::Mat grey;
      cv::cvtColor(t, grey, cv::COLOR_BGR2GRAY);
      cv::Scalar mean, stddev;
      cv::meanStdDev(grey, mean, stddev);
      EXPECT_GT(stddev[0], 2.0);
      EXPECT_LT(stddev[0], 40.0);
      EXPECT_GT(mean[0], 50.0);  // neither black nor blown out
      EXPECT_LT(mean[0], 240.0);
    }
  }
}

TEST(Textures, KindsLookDifferent) {
  // Mean colours and fine-texture levels differ between kinds for the same generator state, so a
  // scene's table is recognisably the kind asked for rather than one texture recoloured.
  std::vector<double> fine;
  for (const auto kind : kKinds) {
    Rng rng(9);
    fine.push_back(fineTextureStd(makeTableTexture(kind, rng, 512)));
  }
  std::sort(fine.begin(), fine.end());
  EXPECT_GT(fine.back() / fine.front(), 1.3);
}

TEST(Textures, BackgroundIsARoomNotAVoid) {
  for (std::uint64_t seed = 0; seed < 6; ++seed) {
    SCOPED_TRACE(seed);
    Rng rng(seed);
    const cv::Mat wall = makeBackgroundTexture(rng, 512);
    cv::Mat grey, hsv;
    cv::cvtColor(wall, grey, cv::COLOR_BGR2GRAY);
    cv::Scalar mean, stddev;
    cv::meanStdDev(grey, mean, stddev);
    EXPECT_GT(stddev[0], 12.0);
    // Saturated poster and book colours somewhere.
    cv::cvtColor(wall, hsv, cv::COLOR_BGR2HSV);
    std::vector<cv::Mat> ch;
    cv::split(hsv, ch);
    EXPECT_GT(cv::countNonZero(ch[1] > 120), 512 * 512 / 200);
    EXPECT_GT(texturedBlockFraction(wall), 0.8);
  }
}

TEST(Textures, ValueNoiseIsBoundedAndSmooth) {
  Rng rng(1);
  const cv::Mat n = makeValueNoise(rng, 200, 300, 20.0, 3);
  EXPECT_EQ(n.type(), CV_32F);
  EXPECT_EQ(n.size(), cv::Size(300, 200));
  double lo, hi;
  cv::minMaxLoc(n, &lo, &hi);
  EXPECT_GT(lo, -1.3);
  EXPECT_LT(hi, 1.3);
  EXPECT_GT(hi - lo, 0.5);
  cv::Scalar mean, stddev;
  cv::meanStdDev(n, mean, stddev);
  EXPECT_LT(std::abs(mean[0]), 0.15);
}

TEST(Textures, RejectsBadSizes) {
  Rng rng(1);
  EXPECT_THROW(makeTableTexture(TableTexture::kWood, rng, 8), Error);
  EXPECT_THROW(makeTableTexture(TableTexture::kLinen, rng, 10000), Error);
  EXPECT_THROW(makeBackgroundTexture(rng, 0), Error);
  EXPECT_THROW(makeTableTexture(static_cast<TableTexture>(99), rng, 64), Error);
  EXPECT_THROW(makeValueNoise(rng, 10, 10, 0.5), Error);
}

}  // namespace
}  // namespace nudge::sim
