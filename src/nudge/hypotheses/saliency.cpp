#include "nudge/hypotheses/saliency.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "nudge/core/check.hpp"

namespace nudge {

namespace {

constexpr double kReferenceWidth = 640.0;
constexpr double kReferenceArea = 640.0 * 480.0;

void checkImage(const cv::Mat& bgr, const char* fn) {
  NUDGE_CHECK(!bgr.empty(), fn, ": the image is empty");
  NUDGE_CHECK(bgr.type() == CV_8UC3, fn, ": the image must be CV_8UC3 (BGR), got type ", bgr.type(),
              " with ", bgr.channels(), " channels");
}

/// The shrink factor for a blur of `sigma` [px]: clamp(floor(sigma / min_downscaled_sigma), 1,
/// max_blur_downscale).
int shrinkFactor(double sigma, const SaliencyConfig& config) {
  return std::clamp(static_cast<int>(std::floor(sigma / config.min_downscaled_sigma_px)), 1,
                    config.max_blur_downscale);
}

cv::Size shrunk(cv::Size size, double factor) {
  return {std::max(1, static_cast<int>(std::lround(size.width / factor))),
          std::max(1, static_cast<int>(std::lround(size.height / factor)))};
}

/// Standard deviation [px of the shrunk image] that gives a total blur of `sigma` [full-res px]
/// after an INTER_AREA shrink by `f` (a box of width f, variance f^2/12) and bilinear enlargements
/// adding the variance `extra_var` [full-res px^2].
double shrunkSigma(double sigma, double f, double extra_var) {
  return std::sqrt(std::max(sigma * sigma - f * f / 12.0 - extra_var, 0.25 * sigma * sigma)) / f;
}

/// The unnormalized §3.1.3 map S = sum_RGB |G(sigma_wide) * I - G(sigma_narrow) * I|, CV_32FC1.
/// Both blurs are smooth, so they are taken on shrunk images: the narrow one at the "working"
/// resolution (shrunk by f_n), where the difference is also formed, the wide one on an image
/// shrunk further (by f_w overall) and enlarged bilinearly to the working resolution; S is then
/// enlarged bilinearly to full resolution. Each Gaussian is narrowed by the blur the resampling
/// adds (box f^2/12 per shrink, triangle f^2/6 per bilinear enlargement by f), so the totals
/// are sigma. At 640x480 this blurs 320x240 and 80x60 images instead of two 640x480 ones with
/// 81- and 641-tap kernels.
cv::Mat differenceOfGaussians(const cv::Mat& bgr, double sigma_wide, double sigma_narrow,
                              const SaliencyConfig& config) {
  const int f_n = shrinkFactor(sigma_narrow, config);
  const int f_w = std::max(f_n, shrinkFactor(sigma_wide, config));
  cv::Mat work;  // CV_32FC3 at the working resolution
  if (f_n > 1) {
    cv::Mat image;
    bgr.convertTo(image, CV_32FC3);
    cv::resize(image, work, shrunk(bgr.size(), f_n), 0, 0, cv::INTER_AREA);
  } else {
    bgr.convertTo(work, CV_32FC3);
  }
  const double fnx = static_cast<double>(bgr.cols) / work.cols,
               fny = static_cast<double>(bgr.rows) / work.rows;
  const double final_var_x = f_n > 1 ? fnx * fnx / 6.0 : 0.0,
               final_var_y = f_n > 1 ? fny * fny / 6.0 : 0.0;

  // Narrow blur at the working resolution.
  cv::Mat narrow;
  cv::GaussianBlur(work, narrow, cv::Size(0, 0), shrunkSigma(sigma_narrow, fnx, final_var_x),
                   shrunkSigma(sigma_narrow, fny, final_var_y), cv::BORDER_REFLECT_101);
  // Wide blur on the image shrunk by f_w overall, enlarged to the working resolution.
  cv::Mat wide;
  if (f_w > f_n) {
    cv::Mat small;
    cv::resize(work, small, shrunk(bgr.size(), f_w), 0, 0, cv::INTER_AREA);
    const double fwx = static_cast<double>(bgr.cols) / small.cols,
                 fwy = static_cast<double>(bgr.rows) / small.rows;
    cv::GaussianBlur(
        small, small, cv::Size(0, 0), shrunkSigma(sigma_wide, fwx, fwx * fwx / 6.0 + final_var_x),
        shrunkSigma(sigma_wide, fwy, fwy * fwy / 6.0 + final_var_y), cv::BORDER_REFLECT_101);
    cv::resize(small, wide, work.size(), 0, 0, cv::INTER_LINEAR);
  } else {
    cv::GaussianBlur(work, wide, cv::Size(0, 0), shrunkSigma(sigma_wide, fnx, final_var_x),
                     shrunkSigma(sigma_wide, fny, final_var_y), cv::BORDER_REFLECT_101);
  }
  cv::Mat diff;
  cv::absdiff(wide, narrow, diff);
  cv::Mat s_work;
  cv::transform(diff, s_work, cv::Matx13f(1.0f, 1.0f, 1.0f));  // sum of the three channels
  if (f_n == 1) return s_work;
  cv::Mat s;
  cv::resize(s_work, s, bgr.size(), 0, 0, cv::INTER_LINEAR);
  return s;
}

}  // namespace

std::string SaliencyConfig::validate() const {
  std::ostringstream os;
  if (!(sigma_narrow_px > 0.0)) {
    os << "sigma_narrow_px = " << sigma_narrow_px << " must be > 0";
  } else if (!(sigma_wide_px > sigma_narrow_px)) {
    os << "sigma_wide_px = " << sigma_wide_px << " must be > sigma_narrow_px = " << sigma_narrow_px;
  } else if (!(min_downscaled_sigma_px >= 1.0)) {
    os << "min_downscaled_sigma_px = " << min_downscaled_sigma_px << " must be >= 1";
  } else if (max_blur_downscale < 1) {
    os << "max_blur_downscale = " << max_blur_downscale << " must be >= 1";
  } else if (!(min_peak_contrast >= 0.0)) {
    os << "min_peak_contrast = " << min_peak_contrast << " must be >= 0";
  } else if (!(relative_threshold > 0.0 && relative_threshold < 1.0)) {
    os << "relative_threshold = " << relative_threshold << " must be in (0, 1)";
  } else if (min_area_px < 1) {
    os << "min_area_px = " << min_area_px << " must be >= 1";
  } else if (!(max_area_fraction > 0.0 && max_area_fraction <= 1.0)) {
    os << "max_area_fraction = " << max_area_fraction << " must be in (0, 1]";
  } else if (!(max_covered_fraction >= 0.0 && max_covered_fraction <= 1.0)) {
    os << "max_covered_fraction = " << max_covered_fraction << " must be in [0, 1]";
  }
  return os.str();
}

cv::Mat saliencyMap(const cv::Mat& bgr, const SaliencyConfig& config) {
  if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL("SaliencyConfig: ", e);
  checkImage(bgr, "saliencyMap");

  // §3.1.3: S = sum_RGB |G(sigma_1) * I - G(sigma_N) * I|, sigmas scaled with the image width.
  const double width_scale = bgr.cols / kReferenceWidth;
  cv::Mat saliency = differenceOfGaussians(bgr, config.sigma_wide_px * width_scale,
                                           config.sigma_narrow_px * width_scale, config);

  // Normalize to [0, 1] (a uniform image has no saliency at all).
  double max_value = 0.0;
  cv::minMaxLoc(saliency, nullptr, &max_value);
  if (max_value > 0.0 && max_value >= config.min_peak_contrast) {
    saliency *= 1.0 / max_value;
  } else {
    saliency.setTo(0.0f);
  }
  return saliency;
}

std::vector<ImageRegion> findSalientRegions(const cv::Mat& bgr, const SaliencyConfig& config,
                                            const cv::Mat& covered_mask) {
  if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL("SaliencyConfig: ", e);
  checkImage(bgr, "findSalientRegions");
  if (!covered_mask.empty()) {
    NUDGE_CHECK(covered_mask.type() == CV_8UC1,
                "findSalientRegions: covered_mask must be CV_8UC1, got type ", covered_mask.type());
    NUDGE_CHECK(covered_mask.size() == bgr.size(), "findSalientRegions: covered_mask is ",
                covered_mask.cols, "x", covered_mask.rows, " but the image is ", bgr.cols, "x",
                bgr.rows);
  }

  const cv::Mat saliency = saliencyMap(bgr, config);
  double max_value = 0.0;
  cv::minMaxLoc(saliency, nullptr, &max_value);
  if (!(max_value > 0.0)) return {};  // uniform image: nothing sticks out

  // Threshold relative to the maximum (see SaliencyConfig::relative_threshold for why not Otsu).
  const cv::Mat salient = saliency >= static_cast<float>(config.relative_threshold);
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(salient, labels, stats, centroids, 8, CV_32S);

  // One pass over the image: pixels, covered counts and peak saliency per component.
  std::vector<std::vector<cv::Point>> pixels(static_cast<std::size_t>(n));
  std::vector<int> covered(static_cast<std::size_t>(n), 0);
  std::vector<float> peak(static_cast<std::size_t>(n), 0.0f);
  for (int k = 1; k < n; ++k)
    pixels[static_cast<std::size_t>(k)].reserve(
        static_cast<std::size_t>(stats.at<int>(k, cv::CC_STAT_AREA)));
  for (int y = 0; y < labels.rows; ++y) {
    const int* lab = labels.ptr<int>(y);
    const float* s = saliency.ptr<float>(y);
    const unsigned char* cov = covered_mask.empty() ? nullptr : covered_mask.ptr<unsigned char>(y);
    for (int x = 0; x < labels.cols; ++x) {
      const int k = lab[x];
      if (k == 0) continue;
      const auto ks = static_cast<std::size_t>(k);
      pixels[ks].emplace_back(x, y);
      if (cov != nullptr && cov[x] != 0) ++covered[ks];
      peak[ks] = std::max(peak[ks], s[x]);
    }
  }

  // Drop the tiny, the huge and the already covered components.
  const double area_scale = static_cast<double>(bgr.total()) / kReferenceArea;
  const double min_area = std::max(1.0, config.min_area_px * area_scale);
  const double max_area = config.max_area_fraction * static_cast<double>(bgr.total());
  std::vector<std::size_t> keep;
  for (std::size_t k = 1; k < static_cast<std::size_t>(n); ++k) {
    const double area = static_cast<double>(pixels[k].size());
    if (area < min_area || area > max_area) continue;
    if (covered[k] > config.max_covered_fraction * area) continue;
    keep.push_back(k);
  }
  std::stable_sort(keep.begin(), keep.end(),
                   [&](std::size_t a, std::size_t b) { return peak[a] > peak[b]; });
  std::vector<ImageRegion> regions;
  regions.reserve(keep.size());
  for (std::size_t k : keep) regions.push_back(makeImageRegion(std::move(pixels[k])));
  return regions;
}

}  // namespace nudge
