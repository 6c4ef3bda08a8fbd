// Tests of the dense optical flow of thesis §5.1.2: a procedurally textured image and a copy
// shifted by a known integer (dx, dy) give that flow with both methods (Farneback, DIS) and with
// downscaling; the texture mask against a closed-form structure tensor; bad input.

#include "nudge/collision/optical_flow.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>

#include "nudge/core/check.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/sim/textures.hpp"

namespace nudge::collision {
namespace {

constexpr int kW = 640, kH = 480;

/// A BGR texture of `rows` x `cols`: fractal value noise per channel with cells of 12 px down to
/// 1.5 px (structure at every scale the flow methods look at), contrast +-110 levels around 128:
/// well textured (97 % of the pixels pass FlowConfig::min_texture = 4).
cv::Mat texture(int rows, int cols, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<cv::Mat> channels;
  for (int c = 0; c < 3; ++c) {
    cv::Mat n = sim::makeValueNoise(rng, rows, cols, 12.0, 4);
    cv::Mat u8;
    n.convertTo(u8, CV_8U, 110.0, 128.0);
    channels.push_back(u8);
  }
  cv::Mat bgr;
  cv::merge(channels, bgr);
  return bgr;
}

/// Adds Gaussian pixel noise of `sigma` levels (a camera's, docs/sensors.md: ~2.5).
cv::Mat noisy(const cv::Mat& img, double sigma, std::uint64_t seed) {
  Rng rng(seed);
  cv::Mat out(img.size(), img.type());
  const int n = static_cast<int>(img.total() * img.channels());
  for (int i = 0; i < n; ++i)
    out.data[i] = cv::saturate_cast<unsigned char>(std::lround(img.data[i] + sigma * rng.normal()));
  return out;
}

/// prev and next = prev moved by (dx, dy): next(y, x) = prev(y - dy, x - dx), both cut from one
/// larger texture so that no border is invented.
std::pair<cv::Mat, cv::Mat> shiftedPair(int dx, int dy, std::uint64_t seed, double noise = 0.0) {
  constexpr int kMargin = 32;
  const cv::Mat big = texture(kH + 2 * kMargin, kW + 2 * kMargin, seed);
  cv::Mat prev = big(cv::Rect(kMargin, kMargin, kW, kH)).clone();
  cv::Mat next = big(cv::Rect(kMargin - dx, kMargin - dy, kW, kH)).clone();
  if (noise > 0.0) {
    prev = noisy(prev, noise, seed + 1);
    next = noisy(next, noise, seed + 2);
  }
  return {prev, next};
}

/// Mean flow over the interior (16 px from the border plus the shift, where both frames see the
/// same texture) and the fraction of interior pixels within 0.5 px of (dx, dy).
struct FlowStats {
  cv::Vec2d mean;
  double within_half_px;
};
FlowStats interiorStats(const cv::Mat& flow, int dx, int dy) {
  const int m = 16 + std::max(std::abs(dx), std::abs(dy));
  const cv::Mat inner = flow(cv::Rect(m, m, flow.cols - 2 * m, flow.rows - 2 * m));
  const cv::Scalar mean = cv::mean(inner);
  int good = 0;
  for (int y = 0; y < inner.rows; ++y) {
    for (int x = 0; x < inner.cols; ++x) {
      const cv::Vec2f f = inner.at<cv::Vec2f>(y, x);
      if (std::hypot(f[0] - dx, f[1] - dy) < 0.5) ++good;
    }
  }
  return {{mean[0], mean[1]}, good / static_cast<double>(inner.total())};
}

struct FlowCase {
  const char* name;
  FlowMethod method;
  DisPreset preset;
  int dis_finest_scale;
  int downscale;
};

class KnownShift : public ::testing::TestWithParam<FlowCase> {};

// A textured image shifted by integer (dx, dy), with and without camera noise: the mean flow is
// within 0.2 px of the shift and most pixels within 0.5 px.
TEST_P(KnownShift, MeanFlowMatchesShift) {
  const FlowCase fc = GetParam();
  FlowConfig config;
  config.method = fc.method;
  config.dis_preset = fc.preset;
  config.dis_finest_scale = fc.dis_finest_scale;
  config.downscale = fc.downscale;
  OpticalFlow estimator(config);
  const int shifts[][2] = {{3, -2}, {0, 5}, {-6, 1}, {2, 2}};
  std::uint64_t seed = 1;
  for (const auto& s : shifts) {
    for (double noise : {0.0, 2.5}) {
      const auto [prev, next] = shiftedPair(s[0], s[1], seed++, noise);
      const FlowResult r = estimator.compute(prev, next);
      ASSERT_EQ(r.flow.type(), CV_32FC2);
      ASSERT_EQ(r.flow.size(), prev.size());
      const FlowStats st = interiorStats(r.flow, s[0], s[1]);
      EXPECT_NEAR(st.mean[0], s[0], 0.2) << fc.name << " shift " << s[0] << "," << s[1];
      EXPECT_NEAR(st.mean[1], s[1], 0.2) << fc.name << " shift " << s[0] << "," << s[1];
      EXPECT_GT(st.within_half_px, 0.9) << fc.name << " noise " << noise;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    Methods, KnownShift,
    ::testing::Values(FlowCase{"Farneback", FlowMethod::kFarneback, DisPreset::kFast, -1, 1},
                      FlowCase{"Farneback_half", FlowMethod::kFarneback, DisPreset::kFast, -1, 2},
                      FlowCase{"DisDefault", FlowMethod::kDis, DisPreset::kUltrafast, 1, 1},
                      FlowCase{"DisUltrafastPreset", FlowMethod::kDis, DisPreset::kUltrafast, -1,
                               1},
                      FlowCase{"DisFastPreset", FlowMethod::kDis, DisPreset::kFast, -1, 1},
                      FlowCase{"DisMediumPreset", FlowMethod::kDis, DisPreset::kMedium, -1, 1},
                      FlowCase{"DisFast_half", FlowMethod::kDis, DisPreset::kFast, -1, 2}),
    [](const auto& param_info) { return std::string(param_info.param.name); });

// Identical frames: zero flow (no drift from a method's initialisation), also on the second
// call of an estimator that has just seen a large motion. Farneback leaves < 0.1 px on the
// pixels near the border (its border extrapolation); 16 px in, the flow is still.
TEST(OpticalFlow, StaticSceneGivesZeroFlow) {
  for (FlowMethod method : {FlowMethod::kFarneback, FlowMethod::kDis}) {
    FlowConfig config;
    config.method = method;
    OpticalFlow estimator(config);
    const auto [a, b] = shiftedPair(6, -4, 3);
    estimator.compute(a, b);
    const FlowResult r = estimator.compute(a, a);
    double max_abs = 0.0, max_inner = 0.0;
    cv::minMaxLoc(cv::abs(r.flow.reshape(1)), nullptr, &max_abs);
    const cv::Mat inner = r.flow(cv::Rect(16, 16, kW - 32, kH - 32));
    cv::minMaxLoc(cv::abs(inner.clone().reshape(1)), nullptr, &max_inner);
    EXPECT_LT(max_abs, 0.1) << static_cast<int>(method);
    EXPECT_LT(max_inner, 0.01) << static_cast<int>(method);
  }
}

// Grey input gives the same flow as the BGR image it was converted from.
TEST(OpticalFlow, GreyInputEqualsBgr) {
  const auto [prev, next] = shiftedPair(2, 1, 5);
  cv::Mat gp, gn;
  cv::cvtColor(prev, gp, cv::COLOR_BGR2GRAY);
  cv::cvtColor(next, gn, cv::COLOR_BGR2GRAY);
  const FlowResult a = computeOpticalFlow(prev, next);
  const FlowResult b = computeOpticalFlow(gp, gn);
  EXPECT_EQ(cv::norm(a.flow, b.flow, cv::NORM_INF), 0.0);
}

// Downscaled flow is returned at the input resolution with vectors in input pixels.
TEST(OpticalFlow, DownscaleReturnsInputResolution) {
  const auto [prev, next] = shiftedPair(4, -3, 7);
  FlowConfig config;
  config.downscale = 4;
  const FlowResult r = computeOpticalFlow(prev, next, config);
  EXPECT_EQ(r.flow.size(), prev.size());
  EXPECT_EQ(r.computed_size, cv::Size(160, 120));
  EXPECT_EQ(r.valid.size(), prev.size());
  const FlowStats st = interiorStats(r.flow, 4, -3);
  EXPECT_NEAR(st.mean[0], 4.0, 0.3);
  EXPECT_NEAR(st.mean[1], -3.0, 0.3);
}

// The texture mask against the closed form: I = 128 + A sin(2 pi x / 7) + A sin(2 pi y / 7).
// Sobel / 8 is the central difference, so I_x = A sin(2 pi / 7) cos(2 pi x / 7); over a 7x7
// window (one period) <I_x^2> = <I_y^2> = A^2 sin^2(2 pi / 7) / 2 and <I_x I_y> = 0, so both
// eigenvalues are lambda = A^2 sin^2(2 pi / 7) / 2 = 489 for A = 40. A threshold 8 % below
// marks the interior valid, 8 % above invalid (8-bit rounding moves lambda by < 2 %).
TEST(OpticalFlow, TextureMaskMatchesStructureTensor) {
  const double a = 40.0, k = 2.0 * std::numbers::pi / 7.0;
  const double lambda = a * a * std::pow(std::sin(k), 2) / 2.0;
  cv::Mat img(140, 140, CV_8UC1);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x)
      img.at<unsigned char>(y, x) = cv::saturate_cast<unsigned char>(
          std::lround(128.0 + a * std::sin(k * x) + a * std::sin(k * y)));
  const cv::Rect interior(10, 10, 120, 120);
  FlowConfig below, above;
  below.min_texture = 0.92 * lambda;
  above.min_texture = 1.08 * lambda;
  const FlowResult rb = computeOpticalFlow(img, img, below);
  const FlowResult ra = computeOpticalFlow(img, img, above);
  EXPECT_EQ(cv::countNonZero(rb.valid(interior)), interior.area());
  EXPECT_EQ(cv::countNonZero(ra.valid(interior)), 0);
}

// Textured frames are valid almost everywhere; a plain surface with camera noise, a black frame
// and the plain half of a half-textured frame are not.
TEST(OpticalFlow, TextureMaskOnTypicalFrames) {
  const auto [prev, next] = shiftedPair(1, 1, 9, 2.5);
  EXPECT_GT(computeOpticalFlow(prev, next).valid_fraction, 0.95);

  const cv::Mat plain = noisy(cv::Mat(kH, kW, CV_8UC3, cv::Scalar(120, 130, 140)), 2.5, 10);
  EXPECT_LT(computeOpticalFlow(plain, plain).valid_fraction, 0.02);

  const cv::Mat black = cv::Mat::zeros(kH, kW, CV_8UC3);
  const FlowResult rb = computeOpticalFlow(black, black);
  EXPECT_EQ(rb.valid_fraction, 0.0);
  EXPECT_EQ(cv::norm(rb.flow, cv::NORM_INF), 0.0);

  cv::Mat half = plain.clone();
  prev(cv::Rect(0, 0, kW / 2, kH)).copyTo(half(cv::Rect(0, 0, kW / 2, kH)));
  const FlowResult rh = computeOpticalFlow(half, half);
  EXPECT_GT(cv::countNonZero(rh.valid(cv::Rect(0, 0, kW / 2 - 8, kH))) /
                static_cast<double>((kW / 2 - 8) * kH),
            0.95);
  EXPECT_LT(cv::countNonZero(rh.valid(cv::Rect(kW / 2 + 8, 0, kW / 2 - 8, kH))) /
                static_cast<double>((kW / 2 - 8) * kH),
            0.02);

  FlowConfig off;
  off.min_texture = 0.0;
  const FlowResult ro = computeOpticalFlow(plain, plain, off);
  EXPECT_TRUE(ro.valid.empty());
  EXPECT_EQ(ro.valid_fraction, 1.0);
}

// OpticalFlow::compute's initial flow. A texture repeating every 16 px moved by (19, 2) looks
// moved by (3, 2) as well: from scratch both methods find the short one; given the true motion
// as the guess (what the head's kinematics predict for a still scene), DIS keeps it, and
// Farneback, which does not use the guess, still finds (3, 2). A guess of another size or type
// is an error.
TEST(OpticalFlow, InitialFlowIsUsed) {
  const cv::Mat tile = texture(16, 16, 7);
  cv::Mat big;
  cv::repeat(tile, (kH + 64) / 16, (kW + 64) / 16, big);
  const cv::Mat prev = big(cv::Rect(32, 32, kW, kH)).clone();
  const cv::Mat next = big(cv::Rect(32 - 19, 32 - 2, kW, kH)).clone();
  const cv::Mat guess(kH, kW, CV_32FC2, cv::Scalar(19.0, 2.0));
  for (FlowMethod method : {FlowMethod::kDis, FlowMethod::kFarneback}) {
    FlowConfig config;
    config.method = method;
    OpticalFlow estimator(config);
    const FlowStats scratch = interiorStats(estimator.compute(prev, next).flow, 3, 2);
    EXPECT_GT(scratch.within_half_px, 0.9) << static_cast<int>(method);
    if (method == FlowMethod::kFarneback) {
      const FlowStats same = interiorStats(estimator.compute(prev, next, guess).flow, 3, 2);
      EXPECT_GT(same.within_half_px, 0.9);
      continue;
    }
    const FlowStats guided = interiorStats(estimator.compute(prev, next, guess).flow, 19, 2);
    EXPECT_NEAR(guided.mean[0], 19.0, 0.2) << static_cast<int>(method);
    EXPECT_NEAR(guided.mean[1], 2.0, 0.2) << static_cast<int>(method);
    EXPECT_GT(guided.within_half_px, 0.9) << static_cast<int>(method);
  }
  OpticalFlow estimator;
  EXPECT_THROW(estimator.compute(prev, next, cv::Mat(kH, kW, CV_32FC1, cv::Scalar(0))), Error);
  EXPECT_THROW(estimator.compute(prev, next, cv::Mat(kH / 2, kW, CV_32FC2, cv::Scalar(0, 0))),
               Error);
}

TEST(OpticalFlow, BadInputThrows) {
  const cv::Mat a = texture(120, 160, 1);
  auto expectError = [](auto&& fn, const char* needle) {
    try {
      fn();
      ADD_FAILURE() << "expected nudge::Error containing '" << needle << "'";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expectError([&] { computeOpticalFlow(cv::Mat(), a); }, "empty");
  expectError([&] { computeOpticalFlow(a, cv::Mat()); }, "empty");
  expectError([&] { computeOpticalFlow(a, texture(100, 160, 2)); }, "size");
  cv::Mat grey;
  cv::cvtColor(a, grey, cv::COLOR_BGR2GRAY);
  expectError([&] { computeOpticalFlow(a, grey); }, "type");
  cv::Mat f32;
  grey.convertTo(f32, CV_32F);
  expectError([&] { computeOpticalFlow(f32, f32); }, "CV_32FC1");
  cv::Mat u16(120, 160, CV_16UC1, cv::Scalar(1000));
  expectError([&] { computeOpticalFlow(u16, u16); }, "CV_16UC1");
  const cv::Mat tiny = texture(12, 12, 3);
  expectError([&] { computeOpticalFlow(tiny, tiny); }, "minimum");
  FlowConfig big_downscale;
  big_downscale.downscale = 8;
  expectError([&] { computeOpticalFlow(a, a, big_downscale); }, "minimum");  // 20x15 px

  FlowConfig bad;
  bad.farneback_poly_n = 6;
  expectError([&] { OpticalFlow estimator(bad); }, "farneback_poly_n");
  bad = {};
  bad.downscale = 0;
  expectError([&] { OpticalFlow estimator(bad); }, "downscale");
  bad = {};
  bad.texture_window_px = 4;
  expectError([&] { OpticalFlow estimator(bad); }, "texture_window_px");
  bad = {};
  bad.min_texture = -1.0;
  expectError([&] { OpticalFlow estimator(bad); }, "min_texture");
  bad = {};
  bad.dis_finest_scale = 5;
  expectError([&] { OpticalFlow estimator(bad); }, "dis_finest_scale");
}

// The smallest frames allowed still give a flow of the right shape.
TEST(OpticalFlow, SmallestFrames) {
  for (FlowMethod method : {FlowMethod::kFarneback, FlowMethod::kDis}) {
    FlowConfig config;
    config.method = method;
    const cv::Mat a = texture(16, 16, 4);
    const FlowResult r = computeOpticalFlow(a, a, config);
    EXPECT_EQ(r.flow.size(), cv::Size(16, 16));
    EXPECT_TRUE(cv::checkRange(r.flow));
  }
}

}  // namespace
}  // namespace nudge::collision
