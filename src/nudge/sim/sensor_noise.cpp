#include "nudge/sim/sensor_noise.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "nudge/core/check.hpp"

namespace nudge::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

// ---------------------------------------------------------------------------------------------
// Fast normal draws from nudge::Rng.
//
// Box-Muller (Rng::normal) costs ~25 ns per draw, i.e. ~25 ms for the 921 600 draws of one colour
// frame: too slow for a per-frame sensor model. Instead every 64-bit word of the Rng is split into
// four 16-bit indices into a table of the 2^16 normal quantiles Phi^-1((i + 0.5) / 2^16). This is
// an exact inverse-CDF sampler of a normal quantised to 65 536 values and truncated at 4.17 sigma
// (the table is rescaled to unit variance), far finer than any 8-bit or 1 mm output resolution, at
// ~1.5 ns per draw. The table is a pure function of the index, so draws stay identical everywhere.

constexpr int kNormalTableBits = 16;
constexpr std::size_t kNormalTableSize = std::size_t{1} << kNormalTableBits;

/// Phi^-1(p) for p in (0, 1): Acklam's rational approximation (relative error 1.2e-9) refined
/// by one Halley step on erfc, giving full double precision.
double inverseNormalCdf(double p) {
  static constexpr double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,
                                 -2.759285104469687e+02, 1.383577518672690e+02,
                                 -3.066479806614716e+01, 2.506628277459239e+00};
  static constexpr double b[] = {-5.447609879822406e+01, 1.615858368580409e+02,
                                 -1.556989798598866e+02, 6.680131188771972e+01,
                                 -1.328068155288572e+01};
  static constexpr double c[] = {-7.784894002430293e-03, -3.223964580411365e-01,
                                 -2.400758277161838e+00, -2.549732539343734e+00,
                                 4.374664141464968e+00,  2.938163982698783e+00};
  static constexpr double d[] = {7.784695709041462e-03, 3.224671290700398e-01,
                                 2.445134137142996e+00, 3.754408661907416e+00};
  constexpr double p_low = 0.02425;
  double x = 0.0;
  if (p < p_low) {
    const double q = std::sqrt(-2.0 * std::log(p));
    x = (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
  } else if (p <= 1.0 - p_low) {
    const double q = p - 0.5;
    const double r = q * q;
    x = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
        (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0);
  } else {
    const double q = std::sqrt(-2.0 * std::log(1.0 - p));
    x = -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
  }
  const double e = 0.5 * std::erfc(-x / std::sqrt(2.0)) - p;
  const double u = e * std::sqrt(2.0 * kPi) * std::exp(0.5 * x * x);
  return x - u / (1.0 + 0.5 * x * u);
}

/// The quantile table, antisymmetric (mean exactly 0) and scaled to unit variance.
const std::vector<float>& normalTable() {
  static const std::vector<float> table = [] {
    std::vector<double> q(kNormalTableSize);
    const std::size_t half = kNormalTableSize / 2;
    double sum_sq = 0.0;
    for (std::size_t i = 0; i < half; ++i) {
      q[i] =
          inverseNormalCdf((static_cast<double>(i) + 0.5) / static_cast<double>(kNormalTableSize));
      q[kNormalTableSize - 1 - i] = -q[i];
      sum_sq += 2.0 * q[i] * q[i];
    }
    const double scale = 1.0 / std::sqrt(sum_sq / static_cast<double>(kNormalTableSize));
    std::vector<float> t(kNormalTableSize);
    for (std::size_t i = 0; i < kNormalTableSize; ++i) t[i] = static_cast<float>(q[i] * scale);
    return t;
  }();
  return table;
}

/// A stream of standard normal draws, four per Rng word (see above).
class NormalStream {
 public:
  explicit NormalStream(Rng& rng) : rng_(rng), table_(normalTable().data()) {}
  float next() {
    if (left_ == 0) {
      bits_ = rng_.bits();
      left_ = 4;
    }
    const float value = table_[bits_ & (kNormalTableSize - 1)];
    bits_ >>= kNormalTableBits;
    --left_;
    return value;
  }

 private:
  Rng& rng_;
  const float* table_;
  std::uint64_t bits_ = 0;
  int left_ = 0;
};

/// acos(x) for x in [0, 1], Abramowitz & Stegun 4.4.45: |error| < 7e-5 rad, 5x faster than
/// std::acos, and far below what matters for a noise standard deviation.
inline float acosUnit(float x) {
  x = std::clamp(x, 0.f, 1.f);
  return std::sqrt(1.f - x) * (1.5707288f + x * (-0.2121144f + x * (0.0742610f - 0.0187293f * x)));
}

/// Number of Bernoulli(p) failures before the next success: skipping ahead by geometric gaps
/// costs one draw per dropout instead of one per pixel.
std::int64_t geometricGap(Rng& rng, double p, std::int64_t cap) {
  const double u = 1.0 - rng.uniform();  // (0, 1]
  const double gap = std::floor(std::log(u) / std::log1p(-p));
  return gap >= static_cast<double>(cap) ? cap : static_cast<std::int64_t>(gap);
}

// ---------------------------------------------------------------------------------------------
// Validation (STYLE.md §3: once, at the entry point, naming field, value and constraint).

void checkCamera(const CameraModel& camera, const char* function) {
  const std::string problem = camera.validate();
  NUDGE_CHECK(problem.empty(), function, ": camera: ", problem);
}

void checkNonNegative(double value, const char* field) {
  NUDGE_CHECK(std::isfinite(value) && value >= 0.0, field, " = ", value,
              " must be finite and >= 0");
}

void checkRange(double value, double lo, double hi, const char* field, const char* constraint) {
  NUDGE_CHECK(std::isfinite(value) && value >= lo && value <= hi, field, " = ", value, " must be ",
              constraint);
}

void checkIntRange(int value, int lo, int hi, const char* field) {
  NUDGE_CHECK(value >= lo && value <= hi, field, " = ", value, " must be in [", lo, ", ", hi, "]");
}

void validate(const ColorNoiseConfig& c) {
  checkNonNegative(c.pixel_sigma, "ColorNoiseConfig.pixel_sigma");
  checkNonNegative(c.shot_noise_var_per_level, "ColorNoiseConfig.shot_noise_var_per_level");
  // A gain noise of 10 % is already far beyond any working camera; above it g could turn negative.
  checkRange(c.flicker_sigma, 0.0, 0.1, "ColorNoiseConfig.flicker_sigma", "in [0, 0.1]");
  checkRange(c.white_balance_sigma, 0.0, 0.1, "ColorNoiseConfig.white_balance_sigma",
             "in [0, 0.1]");
}

void validate(const RgbdDepthConfig& c) {
  checkNonNegative(c.axial_sigma_base_m, "RgbdDepthConfig.axial_sigma_base_m");
  checkNonNegative(c.axial_sigma_quadratic_m, "RgbdDepthConfig.axial_sigma_quadratic_m");
  NUDGE_CHECK(std::isfinite(c.axial_sigma_offset_m),
              "RgbdDepthConfig.axial_sigma_offset_m = ", c.axial_sigma_offset_m, " must be finite");
  checkNonNegative(c.axial_sigma_angle_m, "RgbdDepthConfig.axial_sigma_angle_m");
  checkRange(c.axial_angle_term_min_deg, 0.0, 90.0, "RgbdDepthConfig.axial_angle_term_min_deg",
             "in [0, 90]");
  checkNonNegative(c.axial_noise_scale, "RgbdDepthConfig.axial_noise_scale");
  checkNonNegative(c.lateral_sigma_px, "RgbdDepthConfig.lateral_sigma_px");
  checkIntRange(c.edge_jitter_radius_px, 0, 16, "RgbdDepthConfig.edge_jitter_radius_px");
  NUDGE_CHECK(std::isfinite(c.edge_jump_ratio) && c.edge_jump_ratio > 0.0,
              "RgbdDepthConfig.edge_jump_ratio = ", c.edge_jump_ratio, " must be finite and > 0");
  checkIntRange(c.edge_invalid_radius_px, 0, 16, "RgbdDepthConfig.edge_invalid_radius_px");
  checkNonNegative(c.baseline_m, "RgbdDepthConfig.baseline_m");
  NUDGE_CHECK(c.baseline_m > 0.0 || (!c.projector_shadow && c.disparity_step_px == 0.0),
              "RgbdDepthConfig.baseline_m = ", c.baseline_m,
              " must be > 0 when projector_shadow is on or disparity_step_px > 0");
  NUDGE_CHECK(std::isfinite(c.max_incidence_deg) && c.max_incidence_deg > 0.0 &&
                  c.max_incidence_deg <= 90.0,
              "RgbdDepthConfig.max_incidence_deg = ", c.max_incidence_deg, " must be in (0, 90]");
  checkNonNegative(c.disparity_step_px, "RgbdDepthConfig.disparity_step_px");
  checkNonNegative(c.depth_step_m, "RgbdDepthConfig.depth_step_m");
  NUDGE_CHECK(std::isfinite(c.dropout_probability) && c.dropout_probability >= 0.0 &&
                  c.dropout_probability < 1.0,
              "RgbdDepthConfig.dropout_probability = ", c.dropout_probability,
              " must be in [0, 1)");
  checkNonNegative(c.min_depth_m, "RgbdDepthConfig.min_depth_m");
  NUDGE_CHECK(std::isfinite(c.max_depth_m) && c.max_depth_m > c.min_depth_m,
              "RgbdDepthConfig.max_depth_m = ", c.max_depth_m,
              " must be finite and > min_depth_m = ", c.min_depth_m);
}

int effectiveP1(const StereoConfig& c) { return c.p1 > 0 ? c.p1 : 8 * c.block_size * c.block_size; }
int effectiveP2(const StereoConfig& c) {
  return c.p2 > 0 ? c.p2 : 32 * c.block_size * c.block_size;
}

void validate(const StereoConfig& c) {
  NUDGE_CHECK(std::isfinite(c.baseline_m) && c.baseline_m > 0.0,
              "StereoConfig.baseline_m = ", c.baseline_m, " must be finite and > 0");
  // Depth is f*b/d: only positive disparities are meaningful.
  NUDGE_CHECK(c.min_disparity >= 1, "StereoConfig.min_disparity = ", c.min_disparity,
              " must be >= 1");
  NUDGE_CHECK(c.num_disparities >= 16 && c.num_disparities % 16 == 0 && c.num_disparities <= 1024,
              "StereoConfig.num_disparities = ", c.num_disparities,
              " must be a positive multiple of 16 up to 1024");
  NUDGE_CHECK(c.block_size >= 1 && c.block_size <= 31 && c.block_size % 2 == 1,
              "StereoConfig.block_size = ", c.block_size, " must be odd and in [1, 31]");
  NUDGE_CHECK(c.p1 >= 0, "StereoConfig.p1 = ", c.p1, " must be >= 0 (0 = 8 * block_size^2)");
  NUDGE_CHECK(c.p2 >= 0, "StereoConfig.p2 = ", c.p2, " must be >= 0 (0 = 32 * block_size^2)");
  NUDGE_CHECK(effectiveP2(c) > effectiveP1(c), "StereoConfig.p2 = ", effectiveP2(c),
              " must be > p1 = ", effectiveP1(c), " (Hirschmüller 2008: P2 >= P1)");
  checkIntRange(c.disp12_max_diff, 0, 1024, "StereoConfig.disp12_max_diff");
  checkIntRange(c.uniqueness_ratio, 0, 100, "StereoConfig.uniqueness_ratio");
  checkIntRange(c.speckle_window_size, 0, 1 << 20, "StereoConfig.speckle_window_size");
  checkIntRange(c.speckle_range, 0, 1024, "StereoConfig.speckle_range");
  NUDGE_CHECK(c.speckle_window_size == 0 || c.speckle_range > 0,
              "StereoConfig.speckle_range = ", c.speckle_range,
              " must be > 0 when speckle_window_size = ", c.speckle_window_size, " > 0");
  checkIntRange(c.pre_filter_cap, 1, 63, "StereoConfig.pre_filter_cap");
  const int mode = static_cast<int>(c.mode);
  NUDGE_CHECK(mode >= 0 && mode <= 3, "StereoConfig.mode = ", mode, " is not an SgbmMode");
}

}  // namespace

// ---------------------------------------------------------------------------------------------

cv::Mat applyColorNoise(const cv::Mat& bgr, const ColorNoiseConfig& config, Rng& rng) {
  NUDGE_CHECK(!bgr.empty(), "applyColorNoise: the colour image is empty");
  NUDGE_CHECK(bgr.type() == CV_8UC3, "applyColorNoise: the colour image has OpenCV type ",
              bgr.type(), ", expected CV_8UC3 (", CV_8UC3, ")");
  validate(config);

  // Per-frame gains: one global (flicker), one per channel (white balance).
  const double flicker = 1.0 + config.flicker_sigma * rng.normal();
  std::array<double, 3> gain{};
  for (double& g : gain) g = flicker * (1.0 + config.white_balance_sigma * rng.normal());

  // Look-up tables over the ideal value: the mean g_c * I and the std sqrt(read^2 + shot * I).
  std::array<std::array<float, 256>, 3> mean_lut{};
  std::array<float, 256> sigma_lut{};
  for (int i = 0; i < 256; ++i) {
    for (int c = 0; c < 3; ++c) mean_lut[c][i] = static_cast<float>(gain[c] * i);
    sigma_lut[i] = static_cast<float>(
        std::sqrt(config.pixel_sigma * config.pixel_sigma + config.shot_noise_var_per_level * i));
  }
  const bool pixel_noise = config.pixel_sigma > 0.0 || config.shot_noise_var_per_level > 0.0;

  cv::Mat out(bgr.size(), CV_8UC3);
  NormalStream normal(rng);
  for (int v = 0; v < bgr.rows; ++v) {
    const std::uint8_t* src = bgr.ptr<std::uint8_t>(v);
    std::uint8_t* dst = out.ptr<std::uint8_t>(v);
    for (int u = 0; u < bgr.cols; ++u, src += 3, dst += 3) {
      for (int c = 0; c < 3; ++c) {
        const std::uint8_t ideal = src[c];
        float value = mean_lut[c][ideal];
        if (pixel_noise) value += sigma_lut[ideal] * normal.next();
        dst[c] = cv::saturate_cast<std::uint8_t>(value);
      }
    }
  }
  return out;
}

double axialSigma(const RgbdDepthConfig& config, double z_m, double theta_rad) {
  // Nguyen et al. 2012, axial noise vs distance and angle (see RgbdDepthConfig).
  const double dz = z_m - config.axial_sigma_offset_m;
  double sigma = config.axial_sigma_base_m + config.axial_sigma_quadratic_m * dz * dz;
  if (theta_rad > config.axial_angle_term_min_deg * kPi / 180.0) {
    const double rest = std::max(0.5 * kPi - theta_rad, 1e-6);  // finite at 90 deg
    sigma += config.axial_sigma_angle_m / std::sqrt(z_m) * theta_rad * theta_rad / (rest * rest);
  }
  return config.axial_noise_scale * sigma;
}

cv::Mat simulateRgbdDepth(const cv::Mat& ideal_depth_m, const CameraModel& camera,
                          const RgbdDepthConfig& config, Rng& rng) {
  checkCamera(camera, "simulateRgbdDepth");
  NUDGE_CHECK(!ideal_depth_m.empty(), "simulateRgbdDepth: the ideal depth image is empty");
  NUDGE_CHECK(ideal_depth_m.type() == CV_32FC1,
              "simulateRgbdDepth: the ideal depth has OpenCV type ", ideal_depth_m.type(),
              ", expected CV_32FC1 (", CV_32FC1, ")");
  NUDGE_CHECK(ideal_depth_m.cols == camera.width && ideal_depth_m.rows == camera.height,
              "simulateRgbdDepth: the ideal depth is ", ideal_depth_m.cols, "x", ideal_depth_m.rows,
              " but the camera is ", camera.width, "x", camera.height);
  validate(config);

  const int width = camera.width;
  const int height = camera.height;
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);

  // Scratch buffers, allocated once per call (STYLE.md §9).
  // Uninitialised where every element is written before it is read (no memset per frame).
  cv::Mat surface_mat(height, width, CV_32FC1);             // ideal depth, 0 = no surface
  cv::Mat edge_mat(height, width, CV_8UC1, cv::Scalar(0));  // 1 = across a discontinuity
  cv::Mat clean_mat(height, width, CV_32FC1);  // ideal depth of the measured pixels, 0 = missing
  cv::Mat sigma_mat(height, width, CV_32FC1);  // axial noise std of each measured pixel [m]
  float* surface = surface_mat.ptr<float>();
  std::uint8_t* edge = edge_mat.ptr<std::uint8_t>();
  float* clean = clean_mat.ptr<float>();
  float* sigma = sigma_mat.ptr<float>();

  // Stage 0: sanitise (non-finite or <= 0 is no surface).
  for (int v = 0; v < height; ++v) {
    const float* src = ideal_depth_m.ptr<float>(v);
    float* dst = surface + static_cast<std::size_t>(v) * width;
    for (int u = 0; u < width; ++u) dst[u] = (std::isfinite(src[u]) && src[u] > 0.f) ? src[u] : 0.f;
  }

  // Stage 1a: depth discontinuities between 4-neighbours; both pixels of a jump are marked, and a
  // surface next to "no surface" is a silhouette edge.
  const float jump_ratio = static_cast<float>(config.edge_jump_ratio);
  auto markPair = [&](std::size_t i, std::size_t j) {
    const float zi = surface[i];
    const float zj = surface[j];
    if (zi == 0.f && zj == 0.f) return;
    if (zi == 0.f || zj == 0.f || std::abs(zi - zj) > jump_ratio * std::min(zi, zj)) {
      edge[i] = 1;
      edge[j] = 1;
    }
  };
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * width + u;
      if (u + 1 < width) markPair(i, i + 1);
      if (v + 1 < height) markPair(i, i + width);
    }
  }
  cv::Mat invalid_band = edge_mat;  // the pixels missing because of a discontinuity
  if (config.edge_invalid_radius_px > 0) {
    const int k = 2 * config.edge_invalid_radius_px + 1;
    cv::dilate(edge_mat, invalid_band, cv::getStructuringElement(cv::MORPH_RECT, {k, k}));
  }
  const bool jitter = config.lateral_sigma_px > 0.0 && config.edge_jitter_radius_px > 0;
  cv::Mat jitter_zone;  // the pixels whose depth is drawn from a laterally displaced neighbour
  if (jitter) {
    const int k = 2 * config.edge_jitter_radius_px + 1;
    cv::dilate(edge_mat, jitter_zone, cv::getStructuringElement(cv::MORPH_RECT, {k, k}));
  }

  // Stage 1b: range, grazing angle (normal from central differences of the back-projected ideal
  // depth, exact on planes) and the axial sigma of every measurable pixel.
  std::vector<float> xn(width);
  std::vector<float> yn(height);
  for (int u = 0; u < width; ++u) xn[u] = static_cast<float>((u - camera.cx) / camera.fx);
  for (int v = 0; v < height; ++v) yn[v] = static_cast<float>((v - camera.cy) / camera.fy);
  const double cos_max = std::cos(config.max_incidence_deg * kPi / 180.0);
  const double cos_angle_term = std::cos(config.axial_angle_term_min_deg * kPi / 180.0);
  const float cos2_max = static_cast<float>(cos_max * cos_max);
  const float cos2_angle_term = static_cast<float>(cos_angle_term * cos_angle_term);
  const bool angle_term = config.axial_sigma_angle_m > 0.0;
  const auto sigma_a = static_cast<float>(config.axial_sigma_base_m);
  const auto sigma_b = static_cast<float>(config.axial_sigma_quadratic_m);
  const auto sigma_z0 = static_cast<float>(config.axial_sigma_offset_m);
  const auto sigma_c = static_cast<float>(config.axial_sigma_angle_m);
  const auto sigma_scale = static_cast<float>(config.axial_noise_scale);
  const auto half_pi = static_cast<float>(0.5 * kPi);
  const float min_z = static_cast<float>(config.min_depth_m);
  const float max_z = static_cast<float>(config.max_depth_m);
  for (int v = 0; v < height; ++v) {
    const int v0 = std::max(v - 1, 0);
    const int v1 = std::min(v + 1, height - 1);
    const std::size_t row = static_cast<std::size_t>(v) * width;
    const std::uint8_t* band = invalid_band.ptr<std::uint8_t>(v);
    for (int u = 0; u < width; ++u) {
      const std::size_t i = row + u;
      const float z = surface[i];
      clean[i] = 0.f;
      sigma[i] = 0.f;
      if (z == 0.f || band[u] || edge[i] || z < min_z || z > max_z) continue;
      // Not an edge pixel, so its 4-neighbours are surfaces of the same smooth patch.
      const int u0 = std::max(u - 1, 0);
      const int u1 = std::min(u + 1, width - 1);
      const float zl = surface[row + u0];
      const float zr = surface[row + u1];
      const float zu = surface[static_cast<std::size_t>(v0) * width + u];
      const float zd = surface[static_cast<std::size_t>(v1) * width + u];
      // Tangents P(u+1) - P(u-1) and P(v+1) - P(v-1) with P = z * (xn, yn, 1).
      const float tux = zr * xn[u1] - zl * xn[u0];
      const float tuy = (zr - zl) * yn[v];
      const float tuz = zr - zl;
      const float tvx = (zd - zu) * xn[u];
      const float tvy = zd * yn[v1] - zu * yn[v0];
      const float tvz = zd - zu;
      const float nx = tuy * tvz - tuz * tvy;
      const float ny = tuz * tvx - tux * tvz;
      const float nz = tux * tvy - tuy * tvx;
      const float rx = xn[u];
      const float ry = yn[v];
      const float dot = nx * rx + ny * ry + nz;
      const float nn_rr = (nx * nx + ny * ny + nz * nz) * (rx * rx + ry * ry + 1.f);
      const float dot2 = dot * dot;
      if (!(dot2 >= cos2_max * nn_rr) || nn_rr <= 0.f) continue;  // grazing (or degenerate)
      clean[i] = z;
      // axialSigma inlined in float (this loop runs over every pixel of every frame).
      const float dz = z - sigma_z0;
      float s = sigma_a + sigma_b * dz * dz;
      if (angle_term && dot2 < cos2_angle_term * nn_rr) {
        // Beyond theta_1 (e.g. a table seen from the head at 60-78 deg).
        const float theta = acosUnit(std::sqrt(dot2 / nn_rr));
        const float rest = std::max(half_pi - theta, 1e-6f);
        s += sigma_c / std::sqrt(z) * theta * theta / (rest * rest);
      }
      sigma[i] = sigma_scale * s;
    }
  }

  // Stage 1c: projector shadow. The projector at +x (baseline b) sees the point of camera pixel u
  // at projector column u_p = u - f b / z; a nearer surface to the right with a smaller u_p hides
  // it from the projector. One right-to-left scan per row with the running minimum of u_p.
  if (config.projector_shadow) {
    const auto fb = static_cast<float>(camera.fx * config.baseline_m);
    for (int v = 0; v < height; ++v) {
      const std::size_t row = static_cast<std::size_t>(v) * width;
      float min_up = std::numeric_limits<float>::infinity();
      for (int u = width - 1; u >= 0; --u) {
        const float z = surface[row + u];
        if (z == 0.f) continue;
        const float up = static_cast<float>(u) - fb / z;
        if (up > min_up) clean[row + u] = 0.f;
        min_up = std::min(min_up, up);
      }
    }
  }

  // Stage 2-5, per pixel in raster order (fixes the order of the random draws).
  cv::Mat out(height, width, CV_32FC1);
  NormalStream normal(rng);
  const int jitter_r = config.edge_jitter_radius_px;
  const float lateral = static_cast<float>(config.lateral_sigma_px);
  const bool disparity_q = config.disparity_step_px > 0.0;
  const float fb_q = static_cast<float>(camera.fx * config.baseline_m);
  const float disparity_step = static_cast<float>(config.disparity_step_px);
  const float inv_disparity_step = disparity_q ? 1.f / disparity_step : 0.f;
  const bool depth_q = config.depth_step_m > 0.0;
  const float depth_step = static_cast<float>(config.depth_step_m);
  const float inv_depth_step = depth_q ? 1.f / depth_step : 0.f;
  const bool dropout = config.dropout_probability > 0.0;
  const auto total = static_cast<std::int64_t>(n);
  std::int64_t next_drop = dropout ? geometricGap(rng, config.dropout_probability, total) : total;
  for (int v = 0; v < height; ++v) {
    float* dst = out.ptr<float>(v);
    const std::uint8_t* zone = jitter ? jitter_zone.ptr<std::uint8_t>(v) : nullptr;
    for (int u = 0; u < width; ++u) {
      std::size_t i = static_cast<std::size_t>(v) * width + u;
      // Stage 2: lateral noise as edge jitter.
      if (jitter && zone[u]) {
        const int du = std::clamp(cvRound(lateral * normal.next()), -jitter_r, jitter_r);
        const int dv = std::clamp(cvRound(lateral * normal.next()), -jitter_r, jitter_r);
        const int su = std::clamp(u + du, 0, width - 1);
        const int sv = std::clamp(v + dv, 0, height - 1);
        i = static_cast<std::size_t>(sv) * width + su;
      }
      float z = clean[i];
      if (z > 0.f) {
        // Stage 3: axial noise, independent per pixel and frame.
        z += sigma[i] * normal.next();
        // Stage 4: quantization in disparity (structured light), then to the output unit.
        if (disparity_q && z > 0.f) {
          const float k = static_cast<float>(cvRound(fb_q / z * inv_disparity_step));
          z = k >= 1.f ? fb_q / (k * disparity_step) : 0.f;
        }
        if (depth_q) z = static_cast<float>(cvRound(z * inv_depth_step)) * depth_step;
        if (!(z > 0.f)) z = 0.f;
      }
      // Stage 5: random dropout.
      const std::int64_t index = static_cast<std::int64_t>(v) * width + u;
      if (index == next_drop) {
        z = 0.f;
        next_drop += 1 + geometricGap(rng, config.dropout_probability, total);
      }
      dst[u] = z;
    }
  }
  return out;
}

cv::Mat stereoDepth(const cv::Mat& left_bgr, const cv::Mat& right_bgr,
                    const CameraModel& left_camera, const StereoConfig& config) {
  checkCamera(left_camera, "stereoDepth");
  NUDGE_CHECK(!left_bgr.empty() && !right_bgr.empty(),
              "stereoDepth: an input image is empty (left ", left_bgr.cols, "x", left_bgr.rows,
              ", right ", right_bgr.cols, "x", right_bgr.rows, ")");
  NUDGE_CHECK(left_bgr.type() == CV_8UC3 || left_bgr.type() == CV_8UC1,
              "stereoDepth: the left image has OpenCV type ", left_bgr.type(),
              ", expected CV_8UC3 (", CV_8UC3, ") or CV_8UC1 (", CV_8UC1, ")");
  NUDGE_CHECK(right_bgr.type() == left_bgr.type(), "stereoDepth: the right image has OpenCV type ",
              right_bgr.type(), " but the left one ", left_bgr.type());
  NUDGE_CHECK(left_bgr.size() == right_bgr.size(), "stereoDepth: the left image is ", left_bgr.cols,
              "x", left_bgr.rows, " but the right one ", right_bgr.cols, "x", right_bgr.rows);
  NUDGE_CHECK(left_bgr.cols == left_camera.width && left_bgr.rows == left_camera.height,
              "stereoDepth: the images are ", left_bgr.cols, "x", left_bgr.rows,
              " but the camera is ", left_camera.width, "x", left_camera.height);
  validate(config);

  // Grey images: Hirschmüller's matching cost is on intensity; one channel is 3x cheaper.
  cv::Mat left_grey;
  cv::Mat right_grey;
  if (left_bgr.channels() == 3) {
    cv::cvtColor(left_bgr, left_grey, cv::COLOR_BGR2GRAY);
    cv::cvtColor(right_bgr, right_grey, cv::COLOR_BGR2GRAY);
  } else {
    left_grey = left_bgr;
    right_grey = right_bgr;
  }

  // OpenCV matches only columns x >= min_disparity + num_disparities; pad so that every pixel with
  // a match inside the right image is searched. The padding is black, which no textured patch
  // matches; a match that lands in it is rejected below.
  const int pad = config.pad_left_border ? config.min_disparity + config.num_disparities : 0;
  if (pad > 0) {
    cv::copyMakeBorder(left_grey, left_grey, 0, 0, pad, 0, cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::copyMakeBorder(right_grey, right_grey, 0, 0, pad, 0, cv::BORDER_CONSTANT, cv::Scalar(0));
  }

  int mode = cv::StereoSGBM::MODE_SGBM;
  switch (config.mode) {
    case SgbmMode::kFivePath:
      mode = cv::StereoSGBM::MODE_SGBM;
      break;
    case SgbmMode::kEightPath:
      mode = cv::StereoSGBM::MODE_HH;
      break;
    case SgbmMode::kThreeWay:
      mode = cv::StereoSGBM::MODE_SGBM_3WAY;
      break;
    case SgbmMode::kFourPath:
      mode = cv::StereoSGBM::MODE_HH4;
      break;
  }
  const cv::Ptr<cv::StereoSGBM> sgbm = cv::StereoSGBM::create(
      config.min_disparity, config.num_disparities, config.block_size, effectiveP1(config),
      effectiveP2(config), config.disp12_max_diff, config.pre_filter_cap, config.uniqueness_ratio,
      config.speckle_window_size, config.speckle_range, mode);
  cv::Mat disparity16;  // CV_16S, disparity * 16; invalid = (min_disparity - 1) * 16
  sgbm->compute(left_grey, right_grey, disparity16);

  // z = f b / d on the unpadded columns; reject invalid disparities and matches outside the image.
  const int width = left_camera.width;
  cv::Mat depth(left_camera.height, width, CV_32FC1);
  const float fb = static_cast<float>(left_camera.fx * config.baseline_m);
  const int invalid16 = (config.min_disparity - 1) * 16;
  for (int v = 0; v < depth.rows; ++v) {
    const std::int16_t* d16 = disparity16.ptr<std::int16_t>(v) + pad;
    float* z = depth.ptr<float>(v);
    for (int u = 0; u < width; ++u) {
      const int raw = d16[u];
      const float d = static_cast<float>(raw) * (1.f / 16.f);
      z[u] = (raw > invalid16 && raw > 0 && static_cast<float>(u) - d >= -0.5f) ? fb / d : 0.f;
    }
  }
  return depth;
}

}  // namespace nudge::sim
