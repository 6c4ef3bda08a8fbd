#pragma once
// Salient regions as initial object hypotheses (thesis §3.1.3): the difference-of-Gaussians
// saliency of Achanta et al. 2009 as the thesis states it,
//   S = sum over R, G, B of |G(sigma_1) * I - G(sigma_N) * I|,
// thresholded into connected regions that the other cues do not already cover.

#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "nudge/hypotheses/image_region.hpp"

namespace nudge {

/// Options of saliencyMap() and findSalientRegions(). Lengths in pixels are given for a 640-px
/// wide image and scaled with the image width; areas for 640x480 and scaled with the image area.
struct SaliencyConfig {
  /// Standard deviation of the wide Gaussian [px at 640 wide]. §3.1.3: 80 px "limits the size of
  /// detected regions to ... the maximal extent an object is expected to have in the image".
  double sigma_wide_px = 80.0;
  /// Standard deviation of the narrow Gaussian [px at 640 wide]. §3.1.3: 10 px "smoothes out the
  /// fine textures".
  double sigma_narrow_px = 10.0;
  /// Fast blurs: each Gaussian is applied to the image shrunk (INTER_AREA) by
  /// f = clamp(floor(sigma / this), 1, max_blur_downscale) and enlarged again bilinearly, the
  /// Gaussian narrowed by the blur the resampling adds. At 640x480 the narrow blur runs on a
  /// 320x240 image (sigma ~5 px) and the wide one on an 80x60 image (sigma ~10 px), instead of
  /// 81- and 641-tap kernels at full resolution: ~2 ms instead of ~230 ms on one core. A blur of
  /// >= 4 px on the shrunk image is smooth enough for bilinear enlargement: against
  /// full-resolution blurs the normalized map differs by at most 0.031 and on average 0.002-0.004
  /// on ucn_demo frames (tests/hypotheses/saliency_test.cpp).
  double min_downscaled_sigma_px = 4.0;
  /// Upper bound of the shrink factor, so that the wide blur still has an 80x60 grid at 640x480.
  int max_blur_downscale = 8;
  /// If the unnormalized map's maximum is below this [8-bit grey levels, summed over R, G, B],
  /// the image counts as uniform and the map is all zeros: differences below one quantization
  /// level are float rounding of the blurs, and normalizing them to 1 would invent saliency.
  double min_peak_contrast = 1.0;
  /// A pixel is salient if S >= this fraction of the map's maximum (S is normalized so that the
  /// maximum is 1). Relative to the maximum rather than Otsu's threshold: it depends only on how
  /// much the most salient thing stands out, while Otsu's two-class split depends on how much of
  /// the image is table (on ucn_demo 000000/000005 and pcl_milk_cartoon it came out at 0.29-0.40).
  /// 0.3 was chosen on those three frames' 16 annotated objects: a salient region that passes the
  /// height filter lies on 14 of them with 0.3 (and with Otsu), on 11 with 0.4, 8 with 0.5 (only
  /// the strongest peaks survive), and 10 with 0.2 (regions spread over several objects and the
  /// table between them).
  double relative_threshold = 0.3;
  /// Regions smaller than this are dropped [px at 640x480]. After a sigma = 10 px blur anything
  /// below ~20x20 px is the tip of a weak peak, not an object.
  int min_area_px = 400;
  /// Regions larger than this fraction of the image are dropped: with sigma_wide = 80 px an
  /// object region cannot be much larger than 160x160 px (8 % of 640x480); a larger connected
  /// salient area is a contrasting background (a wall, a differently coloured floor).
  double max_area_fraction = 0.25;
  /// A region is dropped if more than this fraction of its pixels is in `covered_mask` (§3.1.3:
  /// "salient image regions that are not yet covered by one of the other heuristics").
  double max_covered_fraction = 0.5;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// The saliency map of §3.1.3, CV_32FC1 of the image's size, normalized to [0, 1] (divided by its
/// maximum; all zeros if the maximum is below min_peak_contrast, i.e. for a uniform image). Throws
/// nudge::Error if `bgr` is empty or not CV_8UC3, or if the config is invalid.
cv::Mat saliencyMap(const cv::Mat& bgr, const SaliencyConfig& config = {});

/// The connected regions (8-connectivity) of saliencyMap(bgr) >= relative_threshold, without the
/// tiny and the huge ones and without those more than max_covered_fraction covered by
/// `covered_mask` (CV_8UC1 of the image's size, non-zero = already covered by another cue; empty =
/// nothing covered). Sorted by peak saliency, highest first. Throws nudge::Error for an invalid
/// image or config, or a covered_mask of the wrong size or type.
std::vector<ImageRegion> findSalientRegions(const cv::Mat& bgr, const SaliencyConfig& config = {},
                                            const cv::Mat& covered_mask = {});

}  // namespace nudge
