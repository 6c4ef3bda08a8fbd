#include "nudge/collision/depth_motion.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <vector>

#include "nudge/core/check.hpp"

namespace nudge::collision {

std::string DepthMotionConfig::validate() const {
  std::ostringstream e;
  if (stride_px < 1 || stride_px > 16) e << "stride_px = " << stride_px << " must be in [1, 16]";
  else if (cell_px < stride_px || cell_px > 64)
    e << "cell_px = " << cell_px << " must be in [stride_px, 64]";
  else if (min_cell_samples < 1) e << "min_cell_samples = " << min_cell_samples << " must be >= 1";
  else if (edge_radius_px < 1 || edge_radius_px > 16)
    e << "edge_radius_px = " << edge_radius_px << " must be in [1, 16]";
  else if (!(edge_jump_m > 0.0 && std::isfinite(edge_jump_m)))
    e << "edge_jump_m = " << edge_jump_m << " must be > 0 and finite";
  else if (mask_dilation_px < 0 || mask_dilation_px > 64)
    e << "mask_dilation_px = " << mask_dilation_px << " must be in [0, 64]";
  else if (!(max_change_m > 0.0 && std::isfinite(max_change_m)))
    e << "max_change_m = " << max_change_m << " must be > 0 and finite";
  else if (!(min_change_m >= 0.0 && min_change_m < max_change_m))
    e << "min_change_m = " << min_change_m << " must be in [0, max_change_m)";
  else if (!(min_change_sigma >= 0.0 && std::isfinite(min_change_sigma)))
    e << "min_change_sigma = " << min_change_sigma << " must be >= 0 and finite";
  else if (!(min_area_px > 0.0 && std::isfinite(min_area_px)))
    e << "min_area_px = " << min_area_px << " must be > 0 and finite";
  else if (noise_samples < 100) e << "noise_samples = " << noise_samples << " must be >= 100";
  return e.str();
}

namespace {

bool valid(float d) { return std::isfinite(d) && d > 0.0f; }

/// The depth at (u, v) if it is valid and no pixel `r` away along the axes is invalid or more
/// than `jump` from it (a smooth surface); NaN otherwise.
float smoothDepth(const cv::Mat& depth, int u, int v, int r, float jump) {
  if (u < r || v < r || u >= depth.cols - r || v >= depth.rows - r) return NAN;
  const float d = depth.at<float>(v, u);
  if (!valid(d)) return NAN;
  for (const float n : {depth.at<float>(v, u - r), depth.at<float>(v, u + r),
                        depth.at<float>(v - r, u), depth.at<float>(v + r, u)})
    if (!valid(n) || std::abs(n - d) > jump) return NAN;
  return d;
}

double median(std::vector<double> v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

DepthMotion detectDepthMotion(const cv::Mat& depth0_m, const cv::Mat& depth1_m,
                              const CameraModel& camera, const Eigen::Isometry3d& X_C1C0,
                              const cv::Rect& window, const cv::Mat& ignore_mask,
                              const std::array<Eigen::Vector2d, 2>& jaw_tips_px,
                              const DepthMotionConfig& config) {
  if (const std::string e = config.validate(); !e.empty()) throw Error("DepthMotionConfig: " + e);
  DepthMotion r;
  const cv::Size size(camera.width, camera.height);
  if (depth0_m.empty() || depth1_m.empty() || depth0_m.type() != CV_32FC1 ||
      depth1_m.type() != CV_32FC1 || depth0_m.size() != size || depth1_m.size() != size) {
    r.message = "depth motion: no two CV_32FC1 depth images of the camera's size";
    return r;
  }
  if (!X_C1C0.matrix().allFinite()) {
    r.message = "depth motion: camera motion not finite";
    return r;
  }
  cv::Mat ignore;
  if (!ignore_mask.empty()) {
    if (ignore_mask.type() != CV_8UC1 || ignore_mask.size() != size) {
      r.message = "depth motion: ignore mask is not CV_8UC1 of the camera's size";
      return r;
    }
    if (config.mask_dilation_px > 0) {
      const int k = 2 * config.mask_dilation_px + 1;
      cv::dilate(ignore_mask, ignore, cv::getStructuringElement(cv::MORPH_ELLIPSE, {k, k}));
    } else {
      ignore = ignore_mask;
    }
  }
  const cv::Rect win = window & cv::Rect(0, 0, size.width, size.height);
  if (win.area() == 0) {
    r.message = "depth motion: the window lies outside the image";
    return r;
  }

  const int rad = config.edge_radius_px;
  const float jump = static_cast<float>(config.edge_jump_m);
  // The change at pixel (u, v) of the previous frame: current depth where the point went, minus
  // its predicted depth; NaN where it cannot be measured.
  auto change = [&](int u, int v) -> double {
    if (!ignore.empty() && ignore.at<std::uint8_t>(v, u) != 0) return NAN;
    const float d0 = smoothDepth(depth0_m, u, v, rad, jump);
    if (!std::isfinite(d0)) return NAN;
    const Eigen::Vector3d X1 = X_C1C0 * camera.backProject(u, v, d0);
    if (!(X1.z() > 0.0)) return NAN;
    const auto q = camera.project(X1);
    if (!q) return NAN;
    const int qu = static_cast<int>(std::lround(q->x())), qv = static_cast<int>(std::lround(q->y()));
    if (!ignore.empty() && qu >= 0 && qv >= 0 && qu < size.width && qv < size.height &&
        ignore.at<std::uint8_t>(qv, qu) != 0)
      return NAN;
    const float d1 = smoothDepth(depth1_m, qu, qv, rad, jump);
    if (!std::isfinite(d1)) return NAN;
    const double c = d1 - X1.z();
    return std::abs(c) <= config.max_change_m ? c : NAN;
  };

  // The noise and the common offset, over the whole image.
  const double area = static_cast<double>(size.area());
  const int noise_stride =
      std::max(1, static_cast<int>(std::sqrt(area / config.noise_samples)));
  std::vector<double> all;
  for (int v = noise_stride / 2; v < size.height; v += noise_stride)
    for (int u = noise_stride / 2; u < size.width; u += noise_stride)
      if (const double c = change(u, v); std::isfinite(c)) all.push_back(c);
  if (all.size() < 50) {
    r.message = "depth motion: fewer than 50 measurable pixels in the image";
    return r;
  }
  r.offset_m = median(all);
  for (double& c : all) c = std::abs(c - r.offset_m);
  r.sigma_m = std::max(1.4826 * median(all), 1e-4);
  r.measured = true;

  // Cell means in the window.
  const int cell = config.cell_px, stride = config.stride_px;
  const int cw = (win.width + cell - 1) / cell, ch = (win.height + cell - 1) / cell;
  std::vector<double> sum(static_cast<std::size_t>(cw * ch), 0.0);
  std::vector<int> count(sum.size(), 0);
  for (int v = win.y + stride / 2; v < win.y + win.height; v += stride)
    for (int u = win.x + stride / 2; u < win.x + win.width; u += stride) {
      const double c = change(u, v);
      if (!std::isfinite(c)) continue;
      const std::size_t i = static_cast<std::size_t>(((v - win.y) / cell) * cw + (u - win.x) / cell);
      sum[i] += c - r.offset_m;
      ++count[i];
    }
  std::vector<int> sign(sum.size(), 0);
  for (std::size_t i = 0; i < sum.size(); ++i) {
    if (count[i] < config.min_cell_samples) continue;
    ++r.cells;
    const double mean = sum[i] / count[i];
    const double se = r.sigma_m / std::sqrt(static_cast<double>(count[i]));
    if (std::abs(mean) >= config.min_change_m && std::abs(mean) >= config.min_change_sigma * se) {
      sign[i] = mean > 0.0 ? 1 : -1;
      ++r.moved_cells;
    }
  }

  // The largest 4-connected group of one sign.
  std::vector<int> label(sum.size(), -1), best;
  std::vector<int> stack;
  for (std::size_t s = 0; s < sum.size(); ++s) {
    if (sign[s] == 0 || label[s] >= 0) continue;
    std::vector<int> group;
    stack.assign(1, static_cast<int>(s));
    label[s] = static_cast<int>(s);
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      group.push_back(i);
      const int x = i % cw, y = i / cw;
      const int nb[4][2] = {{x - 1, y}, {x + 1, y}, {x, y - 1}, {x, y + 1}};
      for (const auto& n : nb) {
        if (n[0] < 0 || n[1] < 0 || n[0] >= cw || n[1] >= ch) continue;
        const int j = n[1] * cw + n[0];
        if (label[static_cast<std::size_t>(j)] >= 0 || sign[static_cast<std::size_t>(j)] != sign[s]) continue;
        label[static_cast<std::size_t>(j)] = static_cast<int>(s);
        stack.push_back(j);
      }
    }
    if (group.size() > best.size()) best = std::move(group);
  }
  std::ostringstream os;
  os.precision(3);
  os << "depth motion: sigma " << 1e3 * r.sigma_m << " mm, offset " << 1e3 * r.offset_m << " mm, "
     << r.moved_cells << "/" << r.cells << " cells moved";
  if (!best.empty()) {
    double change_sum = 0.0;
    int samples = 0;
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    std::array<double, 2> nearest{INFINITY, INFINITY};
    for (const int i : best) {
      change_sum += sum[static_cast<std::size_t>(i)];
      samples += count[static_cast<std::size_t>(i)];
      const Eigen::Vector2d centre(win.x + (i % cw + 0.5) * cell, win.y + (i / cw + 0.5) * cell);
      c += centre;
      for (std::size_t jaw = 0; jaw < 2; ++jaw)
        if (jaw_tips_px[jaw].allFinite())
          nearest[jaw] = std::min(nearest[jaw], (centre - jaw_tips_px[jaw]).norm());
    }
    r.area_px = static_cast<double>(best.size()) * cell * cell;
    r.mean_change_m = change_sum / std::max(1, samples);
    r.centroid_px = c / static_cast<double>(best.size());
    os << ", largest group " << r.area_px << " px at " << 1e3 * r.mean_change_m << " mm";
    if (r.area_px >= config.min_area_px) {
      r.moved = true;
      for (std::size_t jaw = 0; jaw < 2; ++jaw)
        if (std::isfinite(nearest[jaw])) r.jaw_distance_px[jaw] = nearest[jaw];
    }
  }
  os << (r.moved ? ": moved" : ": nothing moved");
  r.message = os.str();
  return r;
}

}  // namespace nudge::collision
