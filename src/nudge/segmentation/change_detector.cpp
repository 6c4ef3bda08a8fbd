#include "nudge/segmentation/change_detector.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "nudge/core/check.hpp"

namespace nudge {
namespace {

/// Quantile of the chi-square distribution with 1 dof for upper-tail probability p:
/// x^2 with erfc(x / sqrt(2)) = p, by bisection (erfc is monotone; 200 halvings of [0, 40]
/// reach double precision).
double chiSquare1Bound(double p) {
  double lo = 0.0, hi = 40.0;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (std::erfc(mid / std::numbers::sqrt2) > p) {
      lo = mid;
    } else {
      hi = mid;
    }
  }
  const double x = 0.5 * (lo + hi);
  return x * x;
}

/// Quantile of the chi-square distribution with 2 dof for upper-tail probability p (closed form:
/// the 2-dof survival function is exp(-x/2)).
double chiSquare2Bound(double p) { return -2.0 * std::log(p); }

/// Per-pixel colour features of a BGR 8-bit image as CV_32F planes: the chroma vector (a, b),
/// its length s (the saturation) and the value V = max(R, G, B) / 255. (a, b) is the polar form of
/// hue and saturation, s (cos h, s sin h), computed without trigonometry: a = (R - (G + B) / 2) /
/// M, b = (sqrt(3) / 2) (G - B) / M with M = max(R, G, B), i.e. the opponent-colour chroma divided
/// by the value (Hanbury 2003's circular hue and a saturation that, like HSV's, does not change
/// with brightness). a = b = 0 for black.
void colorFeatures(const cv::Mat& bgr, cv::Mat& a, cv::Mat& b, cv::Mat& s, cv::Mat& v) {
  for (cv::Mat* m : {&a, &b, &s, &v}) m->create(bgr.size(), CV_32F);
  constexpr float kHalfSqrt3 = 0.8660254f;
  for (int r = 0; r < bgr.rows; ++r) {
    const unsigned char* in = bgr.ptr<unsigned char>(r);
    float* ap = a.ptr<float>(r);
    float* bp = b.ptr<float>(r);
    float* sp = s.ptr<float>(r);
    float* vp = v.ptr<float>(r);
    for (int c = 0; c < bgr.cols; ++c) {
      const float B = in[3 * c], G = in[3 * c + 1], R = in[3 * c + 2];
      const float M = std::max(R, std::max(G, B));
      const float inv = M > 0.0f ? 1.0f / M : 0.0f;
      ap[c] = (R - 0.5f * (G + B)) * inv;
      bp[c] = kHalfSqrt3 * (G - B) * inv;
      sp[c] = std::sqrt(ap[c] * ap[c] + bp[c] * bp[c]);
      vp[c] = M * (1.0f / 255.0f);
    }
  }
}

cv::Mat ellipse(int side) { return cv::getStructuringElement(cv::MORPH_ELLIPSE, {side, side}); }

}  // namespace

std::string ChangeDetectorConfig::validate() const {
  std::ostringstream os;
  auto bad = [&](const char* field, double value, const char* constraint) {
    if (os.tellp() == 0)
      os << "ChangeDetectorConfig." << field << " = " << value << " must be " << constraint;
  };
  if (min_background_frames < 2) bad("min_background_frames", min_background_frames, ">= 2");
  if (!(false_alarm_probability > 0.0 && false_alarm_probability < 0.5)) {
    bad("false_alarm_probability", false_alarm_probability, "in (0, 0.5)");
  }
  if (!(chroma_sigma_floor > 0.0 && chroma_sigma_floor < 1.0))
    bad("chroma_sigma_floor", chroma_sigma_floor, "in (0, 1)");
  if (!(value_sigma_floor > 0.0 && value_sigma_floor < 1.0))
    bad("value_sigma_floor", value_sigma_floor, "in (0, 1)");
  if (!(min_saturation >= 0.0 && min_saturation < 1.0))
    bad("min_saturation", min_saturation, "in [0, 1)");
  if (!(min_value >= 0.0 && min_value < 1.0)) bad("min_value", min_value, "in [0, 1)");
  if (!(depth_k_sigma > 0.0 && std::isfinite(depth_k_sigma)))
    bad("depth_k_sigma", depth_k_sigma, "finite and > 0");
  if (!(depth_sigma_m_at_1m > 0.0 && std::isfinite(depth_sigma_m_at_1m))) {
    bad("depth_sigma_m_at_1m", depth_sigma_m_at_1m, "finite and > 0");
  }
  if (open_kernel_px < 0) bad("open_kernel_px", open_kernel_px, ">= 0 (0 or 1 = no opening)");
  if (close_kernel_px < 0) bad("close_kernel_px", close_kernel_px, ">= 0 (0 or 1 = no closing)");
  if (!(min_changed_fraction >= 0.0 && min_changed_fraction <= 1.0)) {
    bad("min_changed_fraction", min_changed_fraction, "in [0, 1]");
  }
  if (min_region_area_px < 1) bad("min_region_area_px", min_region_area_px, ">= 1");
  return os.str();
}

ChangeDetector::ChangeDetector(const ChangeDetectorConfig& config) : config_(config) {
  const std::string error = config_.validate();
  NUDGE_CHECK(error.empty(), "ChangeDetector: ", error);
}

void ChangeDetector::reset() {
  num_frames_ = 0;
  size_ = {};
}

void ChangeDetector::addBackground(const RgbdFrame& frame) {
  NUDGE_CHECK(!frame.color.empty() && frame.color.type() == CV_8UC3,
              "ChangeDetector::addBackground: colour must be a non-empty CV_8UC3 image");
  NUDGE_CHECK(
      frame.depth_m.empty() ||
          (frame.depth_m.type() == CV_32FC1 && frame.depth_m.size() == frame.color.size()),
      "ChangeDetector::addBackground: depth must be empty or CV_32FC1 of the colour's size");
  const cv::Size size = frame.color.size();
  if (num_frames_ == 0) {
    size_ = size;
    for (cv::Mat* m : {&sum_a_, &sum_b_, &sum_aa_, &sum_ab_, &sum_bb_, &sum_s_, &sum_v_, &sum_vv_,
                       &sum_z_, &sum_zz_, &count_z_}) {
      m->create(size, CV_64F);  // reuses the buffer of an earlier background of the same size
      m->setTo(0.0);
    }
  }
  NUDGE_CHECK(size == size_, "ChangeDetector::addBackground: frame ", num_frames_, " is ",
              size.width, "x", size.height, " but the background is ", size_.width, "x",
              size_.height);
  cv::Mat a, b, s, v;
  colorFeatures(frame.color, a, b, s, v);
  for (int r = 0; r < size.height; ++r) {
    const float* ap = a.ptr<float>(r);
    const float* bp = b.ptr<float>(r);
    const float* sp = s.ptr<float>(r);
    const float* vp = v.ptr<float>(r);
    const float* zp = frame.depth_m.empty() ? nullptr : frame.depth_m.ptr<float>(r);
    double* sa = sum_a_.ptr<double>(r);
    double* sb = sum_b_.ptr<double>(r);
    double* saa = sum_aa_.ptr<double>(r);
    double* sab = sum_ab_.ptr<double>(r);
    double* sbb = sum_bb_.ptr<double>(r);
    double* ss = sum_s_.ptr<double>(r);
    double* sv = sum_v_.ptr<double>(r);
    double* svv = sum_vv_.ptr<double>(r);
    double* sz = sum_z_.ptr<double>(r);
    double* szz = sum_zz_.ptr<double>(r);
    double* cz = count_z_.ptr<double>(r);
    for (int c = 0; c < size.width; ++c) {
      sa[c] += ap[c];
      sb[c] += bp[c];
      saa[c] += static_cast<double>(ap[c]) * ap[c];
      sab[c] += static_cast<double>(ap[c]) * bp[c];
      sbb[c] += static_cast<double>(bp[c]) * bp[c];
      ss[c] += sp[c];
      sv[c] += vp[c];
      svv[c] += static_cast<double>(vp[c]) * vp[c];
      if (zp != nullptr && zp[c] > 0.0f && std::isfinite(zp[c])) {
        sz[c] += zp[c];
        szz[c] += static_cast<double>(zp[c]) * zp[c];
        cz[c] += 1.0;
      }
    }
  }
  ++num_frames_;
}

ChangeResult ChangeDetector::detect(const RgbdFrame& after, const cv::Mat& compare_mask) const {
  NUDGE_CHECK(num_frames_ >= config_.min_background_frames, "ChangeDetector::detect: ", num_frames_,
              " background frame(s), need min_background_frames = ", config_.min_background_frames);
  NUDGE_CHECK(!after.color.empty() && after.color.type() == CV_8UC3 && after.color.size() == size_,
              "ChangeDetector::detect: colour must be CV_8UC3 of the background's size ",
              size_.width, "x", size_.height);
  NUDGE_CHECK(
      after.depth_m.empty() || (after.depth_m.type() == CV_32FC1 && after.depth_m.size() == size_),
      "ChangeDetector::detect: depth must be empty or CV_32FC1 of the background's size");
  NUDGE_CHECK(
      compare_mask.empty() || (compare_mask.type() == CV_8UC1 && compare_mask.size() == size_),
      "ChangeDetector::detect: compare_mask must be empty or CV_8UC1 of the background's size");

  const double bound2 = chiSquare2Bound(config_.false_alarm_probability);
  const double bound1 = chiSquare1Bound(config_.false_alarm_probability);
  const double n = num_frames_;
  // Sample covariance with the unbiased 1 / (n - 1), plus the sensor-noise floor.
  const double chroma_floor = config_.chroma_sigma_floor * config_.chroma_sigma_floor;
  const double value_floor = config_.value_sigma_floor * config_.value_sigma_floor;
  const bool use_depth = config_.use_depth && !after.depth_m.empty();

  cv::Mat a, b, s, v;
  colorFeatures(after.color, a, b, s, v);

  cv::Mat raw(size_, CV_8UC1, cv::Scalar(0));
  int num_compared = 0;
  for (int r = 0; r < size_.height; ++r) {
    const float* ap = a.ptr<float>(r);
    const float* bp = b.ptr<float>(r);
    const float* sp = s.ptr<float>(r);
    const float* vp = v.ptr<float>(r);
    const float* zp = use_depth ? after.depth_m.ptr<float>(r) : nullptr;
    const unsigned char* mp = compare_mask.empty() ? nullptr : compare_mask.ptr<unsigned char>(r);
    const double* sa = sum_a_.ptr<double>(r);
    const double* sb = sum_b_.ptr<double>(r);
    const double* saa = sum_aa_.ptr<double>(r);
    const double* sab = sum_ab_.ptr<double>(r);
    const double* sbb = sum_bb_.ptr<double>(r);
    const double* ss = sum_s_.ptr<double>(r);
    const double* sv = sum_v_.ptr<double>(r);
    const double* svv = sum_vv_.ptr<double>(r);
    const double* sz = sum_z_.ptr<double>(r);
    const double* szz = sum_zz_.ptr<double>(r);
    const double* cz = count_z_.ptr<double>(r);
    unsigned char* out = raw.ptr<unsigned char>(r);
    for (int c = 0; c < size_.width; ++c) {
      if (mp != nullptr && mp[c] == 0) continue;
      ++num_compared;
      const double mean_s = ss[c] / n, mean_v = sv[c] / n;
      const bool bg_dark = mean_v < config_.min_value;
      const bool bg_hue = !bg_dark && mean_s >= config_.min_saturation;
      const bool new_dark = vp[c] < config_.min_value;
      const bool new_hue = !new_dark && sp[c] >= config_.min_saturation;
      bool changed = false;
      // Chroma test (§3.3.1, hue and saturation): wherever neither image is dark. It also covers a
      // grey background pixel that became coloured and vice versa.
      if (!bg_dark && !new_dark) {
        const double ma = sa[c] / n, mb = sb[c] / n;
        const double caa = std::max(0.0, (saa[c] - n * ma * ma) / (n - 1)) + chroma_floor;
        const double cbb = std::max(0.0, (sbb[c] - n * mb * mb) / (n - 1)) + chroma_floor;
        const double cab = (sab[c] - n * ma * mb) / (n - 1);
        const double det = caa * cbb - cab * cab;  // > 0: the floor makes the matrix definite
        const double da = ap[c] - ma, db = bp[c] - mb;
        const double d2 = (cbb * da * da - 2.0 * cab * da * db + caa * db * db) / det;
        changed = d2 > bound2;
      }
      // Brightness test where hue is undefined in either image (dark or grey pixels).
      if (!changed && (!bg_hue || !new_hue)) {
        const double var = std::max(0.0, (svv[c] - n * mean_v * mean_v) / (n - 1)) + value_floor;
        const double dv = vp[c] - mean_v;
        changed = dv * dv > bound1 * var;
      }
      // Depth test where the background had valid depth in every frame and the new frame has it.
      if (!changed && use_depth && cz[c] == n && zp[c] > 0.0f && std::isfinite(zp[c])) {
        const double mz = sz[c] / n;
        const double floor_m = config_.depth_sigma_m_at_1m * mz * mz;
        const double var = std::max(0.0, (szz[c] - n * mz * mz) / (n - 1)) + floor_m * floor_m;
        const double dz = zp[c] - mz;
        changed = dz * dz > config_.depth_k_sigma * config_.depth_k_sigma * var;
      }
      if (changed) out[c] = 255;
    }
  }

  // Morphological clean-up (§3.3.1): opening removes specks, closing fills holes in regions.
  ChangeResult result;
  cv::Mat mask = raw;
  if (config_.open_kernel_px > 1)
    cv::morphologyEx(mask, mask, cv::MORPH_OPEN, ellipse(config_.open_kernel_px));
  if (config_.close_kernel_px > 1)
    cv::morphologyEx(mask, mask, cv::MORPH_CLOSE, ellipse(config_.close_kernel_px));
  if (!compare_mask.empty()) mask.setTo(0, compare_mask == 0);  // closing must not leak outside
  result.changed = mask;
  result.num_compared = num_compared;
  const int num_changed = cv::countNonZero(mask);
  result.changed_fraction =
      num_compared > 0 ? static_cast<double>(num_changed) / num_compared : 0.0;
  result.scene_changed =
      num_compared > 0 && result.changed_fraction >= config_.min_changed_fraction;
  result.regions = connectedRegions(mask, config_.min_region_area_px);
  std::ostringstream os;
  os << num_changed << " of " << num_compared << " pixels changed ("
     << 100.0 * result.changed_fraction << " %), " << result.regions.size() << " region(s); scene "
     << (result.scene_changed ? "changed" : "unchanged");
  result.message = os.str();
  return result;
}

double changedFractionOf(const cv::Mat& changed, const ImageRegion& region) {
  NUDGE_CHECK(changed.type() == CV_8UC1, "changedFractionOf: the mask must be CV_8UC1");
  if (region.pixels.empty()) return 0.0;
  const cv::Rect bounds(0, 0, changed.cols, changed.rows);
  std::size_t hits = 0;
  for (const cv::Point& p : region.pixels) {
    if (bounds.contains(p) && changed.at<unsigned char>(p) != 0) ++hits;
  }
  return static_cast<double>(hits) / static_cast<double>(region.pixels.size());
}

std::vector<ImageRegion> connectedRegions(const cv::Mat& mask, int min_area_px) {
  NUDGE_CHECK(mask.empty() || mask.type() == CV_8UC1, "connectedRegions: mask must be CV_8UC1");
  NUDGE_CHECK(min_area_px >= 1, "connectedRegions: min_area_px = ", min_area_px, " must be >= 1");
  std::vector<ImageRegion> regions;
  if (mask.empty()) return regions;
  cv::Mat labels, stats, centroids;
  const int num = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  std::vector<std::vector<cv::Point>> pixels(static_cast<std::size_t>(num));
  for (int r = 0; r < labels.rows; ++r) {
    const int* lp = labels.ptr<int>(r);
    for (int c = 0; c < labels.cols; ++c) {
      if (lp[c] > 0 && stats.at<int>(lp[c], cv::CC_STAT_AREA) >= min_area_px) {
        pixels[static_cast<std::size_t>(lp[c])].emplace_back(c, r);
      }
    }
  }
  for (int k = 1; k < num; ++k) {
    if (!pixels[static_cast<std::size_t>(k)].empty()) {
      regions.push_back(makeImageRegion(std::move(pixels[static_cast<std::size_t>(k)])));
    }
  }
  // Labels are numbered in raster order of their first pixel, so a stable sort by area gives
  // ties by position.
  std::stable_sort(regions.begin(), regions.end(),
                   [](const ImageRegion& x, const ImageRegion& y) { return x.area() > y.area(); });
  return regions;
}

}  // namespace nudge
