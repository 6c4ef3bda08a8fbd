#pragma once
// An image region as the hypothesis cues of thesis §3.1 produce it: the set of pixels it occupies.
// §3.1.5 turns such a region into an object hypothesis by taking the RGB-D points at its pixels.

#include <algorithm>
#include <cstddef>
#include <opencv2/core.hpp>
#include <utility>
#include <vector>

namespace nudge {

/// A set of distinct full-resolution pixels (u = x = column, v = y = row) and its bounding box.
struct ImageRegion {
  std::vector<cv::Point> pixels;  ///< distinct pixels, any order
  cv::Rect box;                   ///< tight bounding box of `pixels` (empty if there are none)

  std::size_t area() const { return pixels.size(); }
};

/// The region of `pixels` with its bounding box computed (the pixels are kept as given).
inline ImageRegion makeImageRegion(std::vector<cv::Point> pixels) {
  ImageRegion region;
  region.pixels = std::move(pixels);
  if (region.pixels.empty()) return region;
  int x0 = region.pixels.front().x, x1 = x0, y0 = region.pixels.front().y, y1 = y0;
  for (const cv::Point& p : region.pixels) {
    x0 = std::min(x0, p.x);
    x1 = std::max(x1, p.x);
    y0 = std::min(y0, p.y);
    y1 = std::max(y1, p.y);
  }
  region.box = cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
  return region;
}

/// The region as a CV_8UC1 mask of `size` (255 inside); pixels outside `size` are skipped.
inline cv::Mat regionMask(const ImageRegion& region, cv::Size size) {
  cv::Mat mask(size, CV_8UC1, cv::Scalar(0));
  const cv::Rect bounds(0, 0, size.width, size.height);
  for (const cv::Point& p : region.pixels) {
    if (bounds.contains(p)) mask.at<unsigned char>(p) = 255;
  }
  return mask;
}

/// The non-zero pixels of a CV_8UC1 mask as a region.
inline ImageRegion regionFromMask(const cv::Mat& mask) {
  std::vector<cv::Point> pixels;
  if (!mask.empty()) cv::findNonZero(mask, pixels);
  return makeImageRegion(std::move(pixels));
}

}  // namespace nudge
