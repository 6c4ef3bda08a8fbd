// Tests of the sensor models against closed-form truth: analytic planes and depth steps for the
// RGB-D model (Nguyen et al. 2012 axial noise, projector shadow width f b (1/z1 - 1/z2), grazing
// angles), statistics of the colour noise, and analytic rectified stereo pairs of textured planes.

#include "nudge/sim/sensor_noise.hpp"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "nudge/core/check.hpp"

namespace nudge::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

/// The head camera of the simulator: 640x480, fx = fy = 525 (Kinect v1 / PCL convention).
CameraModel headCamera() { return CameraModel{}; }

/// A plane n . X = offset in the camera frame (n unit).
struct Plane {
  Eigen::Vector3d n;
  double offset;
};

/// The plane through (0, 0, z0) whose normal is the optical axis rotated by angle_deg about
/// `axis` (0 = x, 1 = y), pointing back towards the camera side as -z does.
Plane tiltedPlane(double z0, double angle_deg, int axis) {
  const double a = angle_deg * kPi / 180.0;
  Eigen::Vector3d n = axis == 1 ? Eigen::Vector3d(std::sin(a), 0.0, std::cos(a))
                                : Eigen::Vector3d(0.0, -std::sin(a), std::cos(a));
  return {n, n.z() * z0};
}

Eigen::Vector3d ray(const CameraModel& camera, double u, double v) {
  return {(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0};
}

/// Ideal depth z(u, v) of a plane seen from a camera at `centre_x` on the x axis; 0 where the ray
/// misses the plane.
double planeDepthAt(const Plane& plane, const CameraModel& camera, double u, double v,
                    double centre_x = 0.0) {
  const double denom = plane.n.dot(ray(camera, u, v));
  const double t = (plane.offset - plane.n.x() * centre_x) / denom;
  return (denom > 0.0 && t > 0.0) ? t : 0.0;
}

cv::Mat planeDepth(const Plane& plane, const CameraModel& camera) {
  cv::Mat depth(camera.height, camera.width, CV_32FC1);
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u)
      depth.at<float>(v, u) = static_cast<float>(planeDepthAt(plane, camera, u, v));
  return depth;
}

/// Incidence angle (normal vs viewing ray) of the plane at pixel (u, v) [rad].
double incidence(const Plane& plane, const CameraModel& camera, int u, int v) {
  const Eigen::Vector3d r = ray(camera, u, v);
  return std::acos(std::min(1.0, std::abs(plane.n.dot(r)) / r.norm()));
}

struct Stats {
  double mean = 0.0;
  double std = 0.0;
  std::size_t count = 0;
};

Stats stats(const std::vector<double>& x) {
  Stats s;
  s.count = x.size();
  if (x.empty()) return s;
  for (double v : x) s.mean += v;
  s.mean /= static_cast<double>(x.size());
  for (double v : x) s.std += (v - s.mean) * (v - s.mean);
  s.std = std::sqrt(s.std / static_cast<double>(x.size() > 1 ? x.size() - 1 : 1));
  return s;
}

double quantile(std::vector<double> x, double q) {
  if (x.empty()) return 0.0;
  const auto k = static_cast<std::size_t>(q * static_cast<double>(x.size() - 1));
  std::nth_element(x.begin(), x.begin() + static_cast<std::ptrdiff_t>(k), x.end());
  return x[k];
}

bool identical(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int v = 0; v < a.rows; ++v)
    if (std::memcmp(a.ptr(v), b.ptr(v), a.cols * a.elemSize()) != 0) return false;
  return true;
}

/// Expects fn to throw nudge::Error whose message contains `needle`.
void expectError(const std::function<void()>& fn, const std::string& needle) {
  try {
    fn();
    ADD_FAILURE() << "expected nudge::Error containing '" << needle << "'";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos)
        << "message '" << e.what() << "' does not contain '" << needle << "'";
  }
}

/// Only the noise: no quantization, dropout or edge effects (they are tested separately).
RgbdDepthConfig noiseOnly() {
  RgbdDepthConfig config;
  config.disparity_step_px = 0.0;
  config.depth_step_m = 0.0;
  config.dropout_probability = 0.0;
  return config;
}

// ------------------------------------------------------------------------------------ RGB-D ---

TEST(AxialSigma, MatchesNguyen2012) {
  const RgbdDepthConfig config;
  EXPECT_NEAR(axialSigma(config, 0.6, 0.0), 0.0012 + 0.0019 * 0.04, 1e-12);
  EXPECT_NEAR(axialSigma(config, 1.5, 0.5), 0.0012 + 0.0019 * 1.21, 1e-12);  // 28.6 deg
  const double theta = 70.0 * kPi / 180.0;
  EXPECT_NEAR(axialSigma(config, 0.8, theta),
              0.0012 + 0.0019 * 0.16 +
                  0.0001 / std::sqrt(0.8) * theta * theta / std::pow(kPi / 2 - theta, 2),
              1e-12);
}

class FrontoParallelPlane : public ::testing::TestWithParam<double> {};

TEST_P(FrontoParallelPlane, NoiseMatchesNguyenModel) {
  const double z0 = GetParam();
  const CameraModel camera = headCamera();
  const cv::Mat ideal = planeDepth(tiltedPlane(z0, 0.0, 1), camera);
  const double sigma = axialSigma(RgbdDepthConfig{}, z0, 0.0);

  // Noise only: every pixel valid, unbiased, std = sigma_z(z) (tolerance 3 %; the standard error
  // of a std over 307 200 samples is 0.13 %).
  Rng rng(7);
  const cv::Mat noisy = simulateRgbdDepth(ideal, camera, noiseOnly(), rng);
  std::vector<double> error;
  for (int v = 0; v < noisy.rows; ++v)
    for (int u = 0; u < noisy.cols; ++u)
      if (noisy.at<float>(v, u) > 0.f) error.push_back(noisy.at<float>(v, u) - z0);
  EXPECT_EQ(error.size(), static_cast<std::size_t>(camera.width * camera.height));
  const Stats s = stats(error);
  EXPECT_LT(std::abs(s.mean), 1e-4) << "bias [m]";
  EXPECT_NEAR(s.std / sigma, 1.0, 0.03) << "std " << s.std << " vs sigma_z " << sigma;

  // Defaults: rounding to 1 mm adds (1 mm)^2 / 12 (Sheppard; the noise dithers it, so no bias);
  // dropout 0.1 %. The brief's bound is 20 % of sigma_z; the model gives 3 %.
  Rng rng2(8);
  const cv::Mat real = simulateRgbdDepth(ideal, camera, RgbdDepthConfig{}, rng2);
  error.clear();
  for (int v = 0; v < real.rows; ++v)
    for (int u = 0; u < real.cols; ++u)
      if (real.at<float>(v, u) > 0.f) error.push_back(real.at<float>(v, u) - z0);
  const double expected = std::sqrt(sigma * sigma + 1e-6 / 12.0);
  const Stats q = stats(error);
  EXPECT_LT(std::abs(q.mean), 1e-4) << "bias [m]";
  EXPECT_NEAR(q.std / expected, 1.0, 0.03) << "std " << q.std << " vs " << expected;
  EXPECT_NEAR(q.std / sigma, 1.0, 0.20) << "std " << q.std << " vs sigma_z " << sigma;
  const double missing = 1.0 - static_cast<double>(error.size()) / (camera.width * camera.height);
  EXPECT_LT(missing, 0.01);
  EXPECT_GT(missing, 0.0005);  // the 0.1 % random dropout is there
}

INSTANTIATE_TEST_SUITE_P(Depths, FrontoParallelPlane, ::testing::Values(0.5, 0.6, 0.8, 1.2));

TEST(RgbdDepth, DisparityQuantizationSnapsToTheStructuredLightLattice) {
  const CameraModel camera = headCamera();
  RgbdDepthConfig config = noiseOnly();
  config.disparity_step_px = 0.125;  // Kinect v1
  const double fb = camera.fx * config.baseline_m;

  // Without noise every depth is f b / (k / 8) for the integer k nearest to 8 f b / z.
  config.axial_noise_scale = 0.0;
  const Plane plane = tiltedPlane(0.6, 30.0, 1);
  const cv::Mat ideal = planeDepth(plane, camera);
  Rng rng(13);
  const cv::Mat snapped = simulateRgbdDepth(ideal, camera, config, rng);
  double worst_lattice = 0.0;
  double worst_disparity = 0.0;
  for (int v = 0; v < snapped.rows; ++v) {
    for (int u = 0; u < snapped.cols; ++u) {
      const double z = snapped.at<float>(v, u);
      ASSERT_GT(z, 0.0);
      const double k = fb / (z * config.disparity_step_px);
      worst_lattice = std::max(worst_lattice, std::abs(k - std::round(k)));
      worst_disparity = std::max(worst_disparity, std::abs(fb / z - fb / ideal.at<float>(v, u)));
    }
  }
  EXPECT_LT(worst_lattice, 1e-3);
  EXPECT_LE(worst_disparity, 0.5 * config.disparity_step_px + 1e-4);

  // With noise: mean and std equal those of the quantized normal, integrated numerically.
  config.axial_noise_scale = 1.0;
  for (double z0 : {0.6, 0.8, 1.2}) {
    const double sigma = axialSigma(config, z0, 0.0);
    double mean = 0.0, second = 0.0, weight = 0.0;
    for (double x = -7.0; x <= 7.0; x += 1e-4) {
      const double w = std::exp(-0.5 * x * x);
      const double k = std::nearbyint(fb / (z0 + sigma * x) / config.disparity_step_px);
      const double e = fb / (k * config.disparity_step_px) - z0;
      mean += w * e;
      second += w * e * e;
      weight += w;
    }
    mean /= weight;
    const double expected_std = std::sqrt(second / weight - mean * mean);
    const cv::Mat flat(camera.height, camera.width, CV_32FC1, cv::Scalar(z0));
    std::vector<double> error;
    const cv::Mat noisy = simulateRgbdDepth(flat, camera, config, rng);
    for (int v = 0; v < noisy.rows; ++v)
      for (int u = 0; u < noisy.cols; ++u) error.push_back(noisy.at<float>(v, u) - z0);
    const Stats s = stats(error);
    EXPECT_NEAR(s.mean, mean, 2e-5) << "z0 " << z0;
    EXPECT_NEAR(s.std / expected_std, 1.0, 0.02) << "z0 " << z0;
    EXPECT_LT(std::abs(s.mean), 1e-3) << "z0 " << z0;
  }
}

TEST(RgbdDepth, TiltedPlane30DegMatchesNguyenModel) {
  const CameraModel camera = headCamera();
  const Plane plane = tiltedPlane(0.6, 30.0, 1);  // depth 0.45-0.93 m, incidence 0-63 deg
  const cv::Mat ideal = planeDepth(plane, camera);
  const RgbdDepthConfig config = noiseOnly();
  Rng rng(11);
  const cv::Mat noisy = simulateRgbdDepth(ideal, camera, config, rng);

  // Residuals normalised by the per-pixel model sigma_z(z, theta) must be N(0, 1).
  std::vector<double> normalised;
  std::vector<double> error;
  std::size_t missing = 0;
  for (int v = 0; v < noisy.rows; ++v) {
    for (int u = 0; u < noisy.cols; ++u) {
      const double z = ideal.at<float>(v, u);
      const double measured = noisy.at<float>(v, u);
      if (measured <= 0.0) {
        ++missing;
        continue;
      }
      error.push_back(measured - z);
      normalised.push_back((measured - z) / axialSigma(config, z, incidence(plane, camera, u, v)));
    }
  }
  EXPECT_EQ(missing, 0u);
  const Stats e = stats(error);
  const Stats s = stats(normalised);
  EXPECT_LT(std::abs(e.mean), 1e-4) << "bias [m]";
  EXPECT_NEAR(s.std, 1.0, 0.03);

  // With the defaults: bias below 1 mm, noise within 20 % of the model, < 1 % missing.
  Rng rng2(12);
  const cv::Mat real = simulateRgbdDepth(ideal, camera, RgbdDepthConfig{}, rng2);
  normalised.clear();
  error.clear();
  missing = 0;
  for (int v = 0; v < real.rows; ++v) {
    for (int u = 0; u < real.cols; ++u) {
      const double z = ideal.at<float>(v, u);
      const double measured = real.at<float>(v, u);
      if (measured <= 0.0) {
        ++missing;
        continue;
      }
      error.push_back(measured - z);
      normalised.push_back((measured - z) / axialSigma(config, z, incidence(plane, camera, u, v)));
    }
  }
  EXPECT_LT(std::abs(stats(error).mean), 1e-3);
  EXPECT_NEAR(stats(normalised).std, 1.0, 0.20);
  EXPECT_LT(static_cast<double>(missing) / (camera.width * camera.height), 0.01);
}

TEST(RgbdDepth, DepthStepHasEdgeGapsAndProjectorShadow) {
  // A strip u in [240, 400) at 0.6 m in front of a wall at 0.8 m.
  const CameraModel camera = headCamera();
  constexpr int kStripBegin = 240;
  constexpr int kStripEnd = 400;
  cv::Mat ideal(camera.height, camera.width, CV_32FC1, cv::Scalar(0.8));
  ideal.colRange(kStripBegin, kStripEnd).setTo(0.6);
  Rng rng(21);
  const RgbdDepthConfig config;
  const cv::Mat depth = simulateRgbdDepth(ideal, camera, config, rng);

  std::vector<double> missing(camera.width, 0.0);  // fraction missing per column
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u)
      if (depth.at<float>(v, u) == 0.f) missing[u] += 1.0 / camera.height;

  // Projector shadow on the wall left of the strip: a wall pixel u is lit only if
  // u - f b / 0.8 <= 240 - f b / 0.6, i.e. u <= 223.6 (closed form), so columns 224..239 are dark.
  const double fb = camera.fx * config.baseline_m;
  const int first_shadow = static_cast<int>(std::floor(kStripBegin - fb / 0.6 + fb / 0.8)) + 1;
  EXPECT_EQ(first_shadow, 224);
  for (int u = first_shadow; u <= kStripBegin - 2; ++u) EXPECT_GE(missing[u], 0.99) << "u=" << u;
  EXPECT_LT(missing[first_shadow - 1], 0.01);
  EXPECT_LT(missing[first_shadow - 2], 0.01);

  // The pixels across each jump are missing in most rows (edge jitter makes the gap ragged).
  for (int u : {kStripBegin - 1, kStripBegin, kStripEnd - 1, kStripEnd})
    EXPECT_GE(missing[u], 0.5) << "u=" << u;
  // Ragged: next to the gap some rows are missing and others not, differently in each frame.
  EXPECT_GT(missing[kStripBegin + 1], 0.05);
  EXPECT_LT(missing[kStripBegin + 1], 0.6);
  // No projector shadow on the right of the strip (the projector is at +x).
  EXPECT_LT(missing[kStripEnd + 3], 0.01);

  // Elsewhere (3 px away from the jumps and the shadow) < 1 % missing.
  double elsewhere = 0.0;
  int columns = 0;
  for (int u = 0; u < camera.width; ++u) {
    const bool near_step = (u >= first_shadow - 3 && u <= kStripBegin + 3) ||
                           (u >= kStripEnd - 4 && u <= kStripEnd + 3);
    if (near_step) continue;
    elsewhere += missing[u];
    ++columns;
    EXPECT_LT(missing[u], 0.02) << "u=" << u;
  }
  EXPECT_LT(elsewhere / columns, 0.01);

  // Without the projector shadow only the edge gap remains.
  RgbdDepthConfig no_shadow;
  no_shadow.projector_shadow = false;
  Rng rng2(22);
  const cv::Mat lit = simulateRgbdDepth(ideal, camera, no_shadow, rng2);
  int missing_at_230 = 0;
  for (int v = 0; v < lit.rows; ++v) missing_at_230 += lit.at<float>(v, 230) == 0.f;
  EXPECT_LT(missing_at_230, camera.height / 50);
}

TEST(RgbdDepth, GrazingAnglesAreMissing) {
  // A floor-like plane tilted 75 deg about x: incidence from 51 deg (top rows) to 90 deg.
  const CameraModel camera = headCamera();
  const Plane plane = tiltedPlane(0.8, 75.0, 0);
  const cv::Mat ideal = planeDepth(plane, camera);
  Rng rng(31);
  const RgbdDepthConfig config;  // max_incidence_deg = 78
  const cv::Mat depth = simulateRgbdDepth(ideal, camera, config, rng);

  std::size_t steep = 0, steep_missing = 0, moderate = 0, moderate_missing = 0;
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const double z = ideal.at<float>(v, u);
      if (z < 0.35 || z > 3.5) continue;  // inside the working range
      const double theta_deg = incidence(plane, camera, u, v) * 180.0 / kPi;
      const bool is_missing = depth.at<float>(v, u) == 0.f;
      if (theta_deg > 78.5) {
        ++steep;
        steep_missing += is_missing;
      } else if (theta_deg < 77.5) {
        ++moderate;
        moderate_missing += is_missing;
      }
    }
  }
  ASSERT_GT(steep, 10000u);
  ASSERT_GT(moderate, 10000u);
  EXPECT_EQ(steep_missing, steep);
  EXPECT_LT(static_cast<double>(moderate_missing) / moderate, 0.01);
}

TEST(RgbdDepth, OutOfRangeAndNonFiniteAreMissing) {
  const CameraModel camera = headCamera();
  cv::Mat ideal(camera.height, camera.width, CV_32FC1, cv::Scalar(0.6));
  ideal(cv::Rect(100, 100, 10, 10)).setTo(std::numeric_limits<float>::quiet_NaN());
  ideal(cv::Rect(200, 200, 10, 10)).setTo(-1.0);
  ideal.rowRange(0, 50).setTo(0.2);     // nearer than min_depth_m = 0.3
  ideal.rowRange(430, 480).setTo(5.0);  // farther than max_depth_m = 4
  Rng rng(41);
  const cv::Mat depth = simulateRgbdDepth(ideal, camera, noiseOnly(), rng);
  // Holes: the 4x4 interior (3 px from the valid surface, beyond the 2 px edge jitter) is empty.
  EXPECT_EQ(cv::countNonZero(depth(cv::Rect(103, 103, 4, 4))), 0);
  EXPECT_EQ(cv::countNonZero(depth(cv::Rect(203, 203, 4, 4))), 0);
  // The edge jitter (2 px) may pull depth from the valid rows into the two rows next to the
  // discontinuity; further away nothing is reported.
  EXPECT_EQ(cv::countNonZero(depth.rowRange(0, 49)), 0);
  EXPECT_EQ(cv::countNonZero(depth.rowRange(431, 480)), 0);
  // Elsewhere all valid (noiseOnly has no dropout) but for the holes with their 3 px rims.
  EXPECT_GE(cv::countNonZero(depth.rowRange(60, 420)), 360 * 640 - 2 * 16 * 16);
}

TEST(RgbdDepth, CapturesDifferSeedReproducesAndAveragingHelps) {
  const CameraModel camera = headCamera();
  const cv::Mat ideal = planeDepth(tiltedPlane(0.6, 0.0, 1), camera);
  const RgbdDepthConfig config;

  Rng a(5);
  Rng b(5);
  const cv::Mat first = simulateRgbdDepth(ideal, camera, config, a);
  EXPECT_TRUE(identical(first, simulateRgbdDepth(ideal, camera, config, b)));

  // Five more captures from the same stream: each differs from the first.
  std::vector<cv::Mat> frames{first};
  for (int k = 0; k < 4; ++k) frames.push_back(simulateRgbdDepth(ideal, camera, config, a));
  const int pixels = camera.width * camera.height;
  const int differing = cv::countNonZero(frames[0] != frames[1]);
  EXPECT_GT(differing, pixels / 2);

  // Noise is independent per frame: the mean of 5 frames has sqrt(5) less noise, and per pixel:
  // the correlation of horizontal neighbours is ~0.
  std::vector<double> single;
  std::vector<double> averaged;
  double neighbour_product = 0.0;
  std::size_t neighbour_count = 0;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      double sum = 0.0;
      bool all_valid = true;
      for (const cv::Mat& f : frames) {
        all_valid = all_valid && f.at<float>(v, u) > 0.f;
        sum += f.at<float>(v, u);
      }
      if (!all_valid) continue;
      single.push_back(frames[0].at<float>(v, u) - 0.6);
      averaged.push_back(sum / 5.0 - 0.6);
      if (u + 1 < camera.width && frames[0].at<float>(v, u + 1) > 0.f) {
        neighbour_product +=
            (frames[0].at<float>(v, u) - 0.6) * (frames[0].at<float>(v, u + 1) - 0.6);
        ++neighbour_count;
      }
    }
  }
  const Stats s1 = stats(single);
  const Stats s5 = stats(averaged);
  EXPECT_NEAR(s5.std / s1.std, 1.0 / std::sqrt(5.0), 0.05);
  const double correlation = neighbour_product / neighbour_count / (s1.std * s1.std);
  EXPECT_LT(std::abs(correlation), 0.02);
}

// ----------------------------------------------------------------------------------- colour ---

TEST(ColorNoise, PerPixelStdMatchesReadPlusShotNoise) {
  ColorNoiseConfig config;
  config.flicker_sigma = 0.0;
  config.white_balance_sigma = 0.0;
  for (int level : {50, 128, 200}) {
    const cv::Mat ideal(240, 320, CV_8UC3, cv::Scalar::all(level));
    Rng rng(static_cast<std::uint64_t>(level));
    const cv::Mat noisy = applyColorNoise(ideal, config, rng);
    std::vector<double> error;
    error.reserve(240 * 320 * 3);
    for (int v = 0; v < noisy.rows; ++v) {
      const std::uint8_t* p = noisy.ptr<std::uint8_t>(v);
      for (int k = 0; k < noisy.cols * 3; ++k) error.push_back(p[k] - level);
    }
    // Expected: read + shot variance, plus 1/12 from rounding to integers.
    const double expected = std::sqrt(config.pixel_sigma * config.pixel_sigma +
                                      config.shot_noise_var_per_level * level + 1.0 / 12.0);
    const Stats s = stats(error);
    EXPECT_NEAR(s.mean, 0.0, 0.02) << "level " << level;
    EXPECT_NEAR(s.std / expected, 1.0, 0.02) << "level " << level << " std " << s.std;
  }
}

TEST(ColorNoise, FlickerAndWhiteBalanceMatchConfig) {
  ColorNoiseConfig config;
  config.flicker_sigma = 0.01;
  config.white_balance_sigma = 0.0;
  const cv::Mat ideal(30, 40, CV_8UC3, cv::Scalar::all(128));
  Rng rng(3);
  std::vector<double> gain;
  for (int k = 0; k < 400; ++k)
    gain.push_back(cv::mean(applyColorNoise(ideal, config, rng))[1] / 128.0);
  // 400 frames: the std of the estimate is 3.5 %; pixel noise adds 0.03 % to the frame mean.
  const Stats s = stats(gain);
  EXPECT_NEAR(s.mean, 1.0, 0.002);
  EXPECT_NEAR(s.std / config.flicker_sigma, 1.0, 0.15);

  // White balance: channels drift independently; flicker moves them together.
  config.flicker_sigma = 0.0;
  config.white_balance_sigma = 0.01;
  std::vector<double> blue_minus_green;
  for (int k = 0; k < 400; ++k) {
    const cv::Scalar m = cv::mean(applyColorNoise(ideal, config, rng));
    blue_minus_green.push_back((m[0] - m[1]) / 128.0);
  }
  EXPECT_NEAR(stats(blue_minus_green).std / (std::sqrt(2.0) * 0.01), 1.0, 0.15);
}

TEST(ColorNoise, CapturesDifferAndSeedReproduces) {
  cv::Mat ideal(480, 640, CV_8UC3);
  cv::randu(ideal, cv::Scalar::all(0), cv::Scalar::all(256));
  Rng a(9);
  Rng b(9);
  const cv::Mat first = applyColorNoise(ideal, ColorNoiseConfig{}, a);
  EXPECT_TRUE(identical(first, applyColorNoise(ideal, ColorNoiseConfig{}, b)));
  const cv::Mat second = applyColorNoise(ideal, ColorNoiseConfig{}, a);
  cv::Mat diff;
  cv::absdiff(first, second, diff);
  // With ~2 levels of noise a pixel keeps its value with probability ~0.2 per channel.
  EXPECT_GT(cv::countNonZero(diff.reshape(1)), 480 * 640 * 3 / 2);
  // Saturation keeps white and black in range without wrapping.
  const cv::Mat white(8, 8, CV_8UC3, cv::Scalar::all(255));
  EXPECT_GT(cv::mean(applyColorNoise(white, ColorNoiseConfig{}, a))[0], 250.0);
}

// ----------------------------------------------------------------------------------- stereo ---

/// A smooth random texture (white noise blurred with sigma 1 px), float 0..255.
cv::Mat randomTexture(int width, int height, Rng& rng) {
  cv::Mat texture(height, width, CV_32FC3);
  for (int v = 0; v < height; ++v) {
    float* p = texture.ptr<float>(v);
    for (int k = 0; k < width * 3; ++k) p[k] = static_cast<float>(rng.uniform(0.0, 255.0));
  }
  cv::GaussianBlur(texture, texture, cv::Size(0, 0), 1.0);
  cv::normalize(texture, texture, 0.0, 255.0, cv::NORM_MINMAX);
  return texture;
}

struct StereoPair {
  cv::Mat left;
  cv::Mat right;
  cv::Mat depth_left;  ///< ground truth z of every left pixel [m]
};

/// An analytic rectified pair of a textured plane: the right camera is the left one moved by
/// +baseline along x, so the point seen at right pixel u_R is at left pixel u_R + f b / Z_R with
/// Z_R its depth (equal in both frames); right(u_R) = left(u_R + f b / Z_R), bicubic.
StereoPair renderStereoPair(const Plane& plane, const CameraModel& camera, double baseline_m,
                            Rng& rng) {
  const cv::Mat texture = randomTexture(camera.width, camera.height, rng);
  cv::Mat map_x(camera.height, camera.width, CV_32FC1);
  cv::Mat map_y(camera.height, camera.width, CV_32FC1);
  StereoPair pair;
  pair.depth_left.create(camera.height, camera.width, CV_32FC1);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const double z_right = planeDepthAt(plane, camera, u, v, baseline_m);
      map_x.at<float>(v, u) = static_cast<float>(u + camera.fx * baseline_m / z_right);
      map_y.at<float>(v, u) = static_cast<float>(v);
      pair.depth_left.at<float>(v, u) = static_cast<float>(planeDepthAt(plane, camera, u, v));
    }
  }
  cv::Mat right;
  cv::remap(texture, right, map_x, map_y, cv::INTER_CUBIC, cv::BORDER_REFLECT_101);
  texture.convertTo(pair.left, CV_8UC3);
  right.convertTo(pair.right, CV_8UC3);
  return pair;
}

struct StereoAccuracy {
  double valid_fraction = 0.0;    ///< of the overlapping pixels
  double median_rel_error = 0.0;  ///< |z - z_true| / z_true over valid overlapping pixels
  double p90_rel_error = 0.0;
  double outlier_fraction = 0.0;       ///< valid pixels with > 5 % error
  double valid_outside_overlap = 0.0;  ///< fraction of non-overlapping pixels with a depth
};

StereoAccuracy evaluate(const cv::Mat& depth, const StereoPair& pair, const CameraModel& camera,
                        double baseline_m) {
  std::vector<double> error;
  std::size_t overlap = 0, outliers = 0, outside = 0, outside_valid = 0;
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const double truth = pair.depth_left.at<float>(v, u);
      const double z = depth.at<float>(v, u);
      if (u - camera.fx * baseline_m / truth < 0.0) {  // the match is left of the right image
        ++outside;
        outside_valid += z > 0.0;
        continue;
      }
      ++overlap;
      if (z <= 0.0) continue;
      error.push_back(std::abs(z - truth) / truth);
      outliers += error.back() > 0.05;
    }
  }
  StereoAccuracy a;
  a.valid_fraction = static_cast<double>(error.size()) / static_cast<double>(overlap);
  a.median_rel_error = quantile(error, 0.5);
  a.p90_rel_error = quantile(error, 0.9);
  a.outlier_fraction = static_cast<double>(outliers) / static_cast<double>(error.size());
  a.valid_outside_overlap = outside ? static_cast<double>(outside_valid) / outside : 0.0;
  return a;
}

void expectAccurate(const StereoAccuracy& a, const char* what) {
  // Bounds: median < 0.5 % and p90 < 1 % of depth (1 px of disparity is 1.3 % at 0.6 m), wrong
  // matches (> 5 %) below 0.5 %, and >= 90 % of the overlapping pixels valid.
  EXPECT_GE(a.valid_fraction, 0.90) << what;
  EXPECT_LT(a.median_rel_error, 0.005) << what;
  EXPECT_LT(a.p90_rel_error, 0.01) << what;
  EXPECT_LT(a.outlier_fraction, 0.005) << what;
  EXPECT_LT(a.valid_outside_overlap, 0.05) << what;
  std::printf(
      "%s: valid %.1f %%, median |e| %.3f %%, p90 %.3f %%, outliers %.3f %%, valid outside "
      "overlap %.1f %%\n",
      what, 100 * a.valid_fraction, 100 * a.median_rel_error, 100 * a.p90_rel_error,
      100 * a.outlier_fraction, 100 * a.valid_outside_overlap);
}

TEST(StereoDepth, FrontoParallelTexturedPlane) {
  const CameraModel camera = headCamera();
  const StereoConfig config;
  Rng rng(51);
  const StereoPair pair =
      renderStereoPair(tiltedPlane(0.6, 0.0, 1), camera, config.baseline_m, rng);
  const cv::Mat depth = stereoDepth(pair.left, pair.right, camera, config);
  ASSERT_EQ(depth.type(), CV_32FC1);
  ASSERT_EQ(depth.size(), pair.left.size());
  expectAccurate(evaluate(depth, pair, camera, config.baseline_m), "fronto-parallel 0.6 m");

  // The same pair with realistic colour noise in both images.
  const cv::Mat left = applyColorNoise(pair.left, ColorNoiseConfig{}, rng);
  const cv::Mat right = applyColorNoise(pair.right, ColorNoiseConfig{}, rng);
  expectAccurate(
      evaluate(stereoDepth(left, right, camera, config), pair, camera, config.baseline_m),
      "fronto-parallel 0.6 m, colour noise");
}

TEST(StereoDepth, TiltedTexturedPlane) {
  const CameraModel camera = headCamera();
  const StereoConfig config;
  Rng rng(52);
  // 30 deg about y through 0.7 m: depth 0.52-1.09 m, disparity 43-91 px across the image.
  const StereoPair pair =
      renderStereoPair(tiltedPlane(0.7, 30.0, 1), camera, config.baseline_m, rng);
  const cv::Mat left = applyColorNoise(pair.left, ColorNoiseConfig{}, rng);
  const cv::Mat right = applyColorNoise(pair.right, ColorNoiseConfig{}, rng);
  expectAccurate(
      evaluate(stereoDepth(left, right, camera, config), pair, camera, config.baseline_m),
      "tilted 30 deg, colour noise");
}

/// A fronto-parallel textured rectangle x in [x0, x1], y in [y0, y1] at depth z, its texture
/// fixed to the surface (2 mm texels), so that each camera sees what it would really see,
/// including the parts of the wall that the box hides from one camera only.
struct TexturedRect {
  double x0, x1, y0, y1, z;
  cv::Mat texture;  ///< CV_32FC1, texel (i, j) at x = x0 + 0.002 j, y = y0 + 0.002 i
};

TexturedRect texturedRect(double x0, double x1, double y0, double y1, double z, Rng& rng) {
  const int cols = static_cast<int>((x1 - x0) / 0.002) + 2;
  const int rows = static_cast<int>((y1 - y0) / 0.002) + 2;
  cv::Mat texture(rows, cols, CV_32FC1);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j)
      texture.at<float>(i, j) = static_cast<float>(rng.uniform(0, 255));
  cv::GaussianBlur(texture, texture, cv::Size(0, 0), 0.7);
  cv::normalize(texture, texture, 0.0, 255.0, cv::NORM_MINMAX);
  return {x0, x1, y0, y1, z, texture};
}

/// Ray-casts the rectangles from a camera at (centre_x, 0, 0): grey image and depth.
void renderRects(const std::vector<TexturedRect>& rects, const CameraModel& camera, double centre_x,
                 cv::Mat& grey, cv::Mat& depth) {
  grey.create(camera.height, camera.width, CV_8UC1);
  depth.create(camera.height, camera.width, CV_32FC1);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d r = ray(camera, u, v);
      double best_z = 0.0;
      float value = 0.f;
      for (const TexturedRect& rect : rects) {
        const double x = centre_x + r.x() * rect.z;
        const double y = r.y() * rect.z;
        if (x < rect.x0 || x > rect.x1 || y < rect.y0 || y > rect.y1) continue;
        if (best_z > 0.0 && rect.z >= best_z) continue;
        best_z = rect.z;
        // Bilinear texture lookup.
        const double tj = (x - rect.x0) / 0.002;
        const double ti = (y - rect.y0) / 0.002;
        const int j = std::min(static_cast<int>(tj), rect.texture.cols - 2);
        const int i = std::min(static_cast<int>(ti), rect.texture.rows - 2);
        const auto a = static_cast<float>(tj - j);
        const auto b = static_cast<float>(ti - i);
        value = (1 - b) * ((1 - a) * rect.texture.at<float>(i, j) +
                           a * rect.texture.at<float>(i, j + 1)) +
                b * ((1 - a) * rect.texture.at<float>(i + 1, j) +
                     a * rect.texture.at<float>(i + 1, j + 1));
      }
      grey.at<std::uint8_t>(v, u) = cv::saturate_cast<std::uint8_t>(value);
      depth.at<float>(v, u) = static_cast<float>(best_z);
    }
  }
}

TEST(StereoDepth, BoxInFrontOfWallHasFewWrongMatches) {
  // A 20 x 20 cm box face at 0.6 m in front of a wall at 0.9 m: occlusions on both sides of the
  // box.
  const CameraModel camera = headCamera();
  const StereoConfig config;
  Rng rng(54);
  const std::vector<TexturedRect> rects{texturedRect(-0.7, 0.8, -0.5, 0.5, 0.9, rng),
                                        texturedRect(-0.1, 0.1, -0.1, 0.1, 0.6, rng)};
  cv::Mat left, right, truth, truth_right;
  renderRects(rects, camera, 0.0, left, truth);
  renderRects(rects, camera, config.baseline_m, right, truth_right);
  cv::Mat left_bgr, right_bgr;
  cv::cvtColor(left, left_bgr, cv::COLOR_GRAY2BGR);
  cv::cvtColor(right, right_bgr, cv::COLOR_GRAY2BGR);
  left_bgr = applyColorNoise(left_bgr, ColorNoiseConfig{}, rng);
  right_bgr = applyColorNoise(right_bgr, ColorNoiseConfig{}, rng);
  const cv::Mat depth = stereoDepth(left_bgr, right_bgr, camera, config);

  // Pixels seen by both cameras (the right camera sees the same point at u - f b / z) must be
  // valid and accurate; pixels seen by the left camera only must not carry a wrong depth.
  const double fb = camera.fx * config.baseline_m;
  std::vector<double> error;
  std::size_t both = 0, left_only = 0, left_only_valid = 0, wrong = 0, valid = 0;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const double z_true = truth.at<float>(v, u);
      const double u_right = u - fb / z_true;
      const double z = depth.at<float>(v, u);
      if (z > 0.0) {
        ++valid;
        wrong += std::abs(z - z_true) > 0.05 * z_true;
      }
      if (u_right < 0.0) continue;  // outside the right image
      const int ur = static_cast<int>(std::lround(u_right));
      const bool seen_by_right =
          std::abs(truth_right.at<float>(v, std::min(ur, camera.width - 1)) - z_true) < 1e-6;
      if (!seen_by_right) {
        ++left_only;
        left_only_valid += z > 0.0;
        continue;
      }
      ++both;
      if (z > 0.0) error.push_back(std::abs(z - z_true) / z_true);
    }
  }
  // The wall strip beside the box that only the left camera sees: f b (1/0.6 - 1/0.9) = 26 px wide
  // over the 175 rows of the box.
  ASSERT_GT(left_only, 4000u);
  const double valid_fraction = static_cast<double>(error.size()) / both;
  const double wrong_fraction = static_cast<double>(wrong) / valid;
  std::printf(
      "box: valid %.1f %% of pixels seen by both, median |e| %.3f %%, p90 %.3f %%, wrong "
      "(> 5 %%) %.2f %% of valid, occluded pixels with a depth %.1f %%\n",
      100 * valid_fraction, 100 * quantile(error, 0.5), 100 * quantile(error, 0.9),
      100 * wrong_fraction, 100.0 * left_only_valid / left_only);
  EXPECT_GE(valid_fraction, 0.90);
  EXPECT_LT(quantile(error, 0.5), 0.005);
  EXPECT_LT(quantile(error, 0.9), 0.01);
  EXPECT_LT(wrong_fraction, 0.01);
  EXPECT_LT(static_cast<double>(left_only_valid) / left_only, 0.10);
}

TEST(StereoDepth, WithoutPaddingTheLeftBandIsLost) {
  const CameraModel camera = headCamera();
  StereoConfig config;
  config.pad_left_border = false;
  Rng rng(53);
  const StereoPair pair =
      renderStereoPair(tiltedPlane(0.6, 0.0, 1), camera, config.baseline_m, rng);
  const cv::Mat depth = stereoDepth(pair.left, pair.right, camera, config);
  // OpenCV matches only x >= min_disparity + num_disparities = 184.
  EXPECT_EQ(cv::countNonZero(depth.colRange(0, 180)), 0);
  EXPECT_GT(cv::countNonZero(depth.colRange(200, 640)), 440 * 480 * 9 / 10);
}

// ------------------------------------------------------------------------------- bad input ---

TEST(SensorNoise, BadInputThrows) {
  const CameraModel camera = headCamera();
  Rng rng(1);
  const cv::Mat colour(camera.height, camera.width, CV_8UC3, cv::Scalar::all(100));
  const cv::Mat grey(camera.height, camera.width, CV_8UC1, cv::Scalar(100));
  const cv::Mat depth(camera.height, camera.width, CV_32FC1, cv::Scalar(0.6));

  // Colour.
  expectError([&] { applyColorNoise(grey, ColorNoiseConfig{}, rng); }, "CV_8UC3");
  expectError([&] { applyColorNoise(cv::Mat(), ColorNoiseConfig{}, rng); }, "empty");
  ColorNoiseConfig bad_colour;
  bad_colour.pixel_sigma = -1.0;
  expectError([&] { applyColorNoise(colour, bad_colour, rng); }, "pixel_sigma = -1");
  bad_colour = ColorNoiseConfig{};
  bad_colour.flicker_sigma = std::nan("");
  expectError([&] { applyColorNoise(colour, bad_colour, rng); }, "flicker_sigma");

  // RGB-D depth.
  cv::Mat depth64;
  depth.convertTo(depth64, CV_64FC1);
  expectError([&] { simulateRgbdDepth(depth64, camera, RgbdDepthConfig{}, rng); }, "CV_32FC1");
  expectError(
      [&] {
        simulateRgbdDepth(depth(cv::Rect(0, 0, 320, 240)).clone(), camera, RgbdDepthConfig{}, rng);
      },
      "320x240");
  CameraModel bad_camera = camera;
  bad_camera.fx = 0.0;
  expectError([&] { simulateRgbdDepth(depth, bad_camera, RgbdDepthConfig{}, rng); }, "fx=0");
  RgbdDepthConfig bad_depth;
  bad_depth.dropout_probability = 1.0;
  expectError([&] { simulateRgbdDepth(depth, camera, bad_depth, rng); }, "dropout_probability");
  bad_depth = RgbdDepthConfig{};
  bad_depth.max_depth_m = 0.2;
  expectError([&] { simulateRgbdDepth(depth, camera, bad_depth, rng); }, "max_depth_m = 0.2");
  bad_depth = RgbdDepthConfig{};
  bad_depth.max_incidence_deg = 95.0;
  expectError([&] { simulateRgbdDepth(depth, camera, bad_depth, rng); }, "max_incidence_deg");
  bad_depth = RgbdDepthConfig{};
  bad_depth.baseline_m = 0.0;
  expectError([&] { simulateRgbdDepth(depth, camera, bad_depth, rng); }, "baseline_m");

  // Stereo.
  const StereoConfig good;
  expectError([&] { stereoDepth(colour, grey, camera, good); }, "type");
  expectError([&] { stereoDepth(colour, colour(cv::Rect(0, 0, 320, 480)), camera, good); },
              "320x480");
  expectError([&] { stereoDepth(depth, depth, camera, good); }, "CV_8UC3");
  CameraModel small = camera;
  small.width = 320;
  expectError([&] { stereoDepth(colour, colour, small, good); }, "camera is 320x480");
  StereoConfig bad_stereo;
  bad_stereo.num_disparities = 100;
  expectError([&] { stereoDepth(colour, colour, camera, bad_stereo); }, "num_disparities = 100");
  bad_stereo = StereoConfig{};
  bad_stereo.block_size = 4;
  expectError([&] { stereoDepth(colour, colour, camera, bad_stereo); }, "block_size = 4");
  bad_stereo = StereoConfig{};
  bad_stereo.p1 = 1000;
  bad_stereo.p2 = 500;
  expectError([&] { stereoDepth(colour, colour, camera, bad_stereo); }, "p2 = 500");
  bad_stereo = StereoConfig{};
  bad_stereo.baseline_m = -0.09;
  expectError([&] { stereoDepth(colour, colour, camera, bad_stereo); }, "baseline_m");
}

}  // namespace
}  // namespace nudge::sim
