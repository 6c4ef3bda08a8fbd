#include "nudge/collision/optical_flow.hpp"

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <sstream>

#include "nudge/core/check.hpp"

namespace nudge::collision {
namespace {

/// Smallest side [px] of the image the flow is computed on. DIS builds its pyramid down to
/// patches of 8 px and fails below 12 px; Farneback needs its window and polynomial
/// neighbourhood on the finest level. 16 keeps both well defined.
constexpr int kMinSidePx = 16;

int disPresetId(DisPreset preset) {
  switch (preset) {
    case DisPreset::kUltrafast:
      return cv::DISOpticalFlow::PRESET_ULTRAFAST;
    case DisPreset::kFast:
      return cv::DISOpticalFlow::PRESET_FAST;
    case DisPreset::kMedium:
      return cv::DISOpticalFlow::PRESET_MEDIUM;
  }
  return cv::DISOpticalFlow::PRESET_FAST;
}

const char* typeName(int type) {
  switch (type) {
    case CV_8UC1:
      return "CV_8UC1";
    case CV_8UC3:
      return "CV_8UC3";
    case CV_8UC4:
      return "CV_8UC4";
    case CV_16UC1:
      return "CV_16UC1";
    case CV_32FC1:
      return "CV_32FC1";
    case CV_32FC3:
      return "CV_32FC3";
    default:
      return "another type";
  }
}

}  // namespace

std::string FlowConfig::validate() const {
  std::ostringstream os;
  auto bad = [&](const char* field, double value, const char* constraint) {
    if (os.tellp() == 0)
      os << "FlowConfig." << field << " = " << value << " must be " << constraint;
  };
  if (method != FlowMethod::kFarneback && method != FlowMethod::kDis)
    bad("method", static_cast<int>(method), "kFarneback or kDis");
  if (!(farneback_pyr_scale > 0.0 && farneback_pyr_scale < 1.0))
    bad("farneback_pyr_scale", farneback_pyr_scale, "in (0, 1)");
  if (farneback_levels < 0 || farneback_levels > 10)
    bad("farneback_levels", farneback_levels, "in [0, 10]");
  if (farneback_window_px < 3 || farneback_window_px > 101)
    bad("farneback_window_px", farneback_window_px, "in [3, 101]");
  if (farneback_iterations < 1 || farneback_iterations > 100)
    bad("farneback_iterations", farneback_iterations, "in [1, 100]");
  if (farneback_poly_n != 5 && farneback_poly_n != 7)
    bad("farneback_poly_n", farneback_poly_n, "5 or 7");
  if (!(farneback_poly_sigma > 0.0 && farneback_poly_sigma <= 10.0))
    bad("farneback_poly_sigma", farneback_poly_sigma, "in (0, 10]");
  if (dis_preset != DisPreset::kUltrafast && dis_preset != DisPreset::kFast &&
      dis_preset != DisPreset::kMedium)
    bad("dis_preset", static_cast<int>(dis_preset), "kUltrafast, kFast or kMedium");
  if (dis_finest_scale < -1 || dis_finest_scale > 4)
    bad("dis_finest_scale", dis_finest_scale, "in [-1, 4] (-1 = the preset's)");
  if (downscale < 1 || downscale > 8) bad("downscale", downscale, "in [1, 8]");
  if (!(min_texture >= 0.0 && std::isfinite(min_texture)))
    bad("min_texture", min_texture, "finite and >= 0");
  if (texture_window_px < 3 || texture_window_px > 31 || texture_window_px % 2 == 0)
    bad("texture_window_px", texture_window_px, "odd and in [3, 31]");
  return os.str();
}

struct OpticalFlow::Impl {
  cv::Ptr<cv::DISOpticalFlow> dis;
  cv::Mat grey_prev, grey_next, small_prev, small_next, min_eig;
};

OpticalFlow::OpticalFlow(const FlowConfig& config) : config_(config), impl_(new Impl) {
  if (const std::string error = config_.validate(); !error.empty()) throw Error(error);
  if (config_.method == FlowMethod::kDis) {
    impl_->dis = cv::DISOpticalFlow::create(disPresetId(config_.dis_preset));
    if (config_.dis_finest_scale >= 0) impl_->dis->setFinestScale(config_.dis_finest_scale);
  }
}

OpticalFlow::~OpticalFlow() = default;
OpticalFlow::OpticalFlow(OpticalFlow&&) noexcept = default;
OpticalFlow& OpticalFlow::operator=(OpticalFlow&&) noexcept = default;

FlowResult OpticalFlow::compute(const cv::Mat& prev, const cv::Mat& next,
                                const cv::Mat& initial_flow) {
  NUDGE_CHECK(!prev.empty(), "optical flow: the previous frame is empty");
  NUDGE_CHECK(!next.empty(), "optical flow: the next frame is empty");
  NUDGE_CHECK(prev.type() == CV_8UC1 || prev.type() == CV_8UC3,
              "optical flow: the previous frame is ", typeName(prev.type()),
              ", expected CV_8UC3 (BGR) or CV_8UC1 (grey)");
  NUDGE_CHECK(next.type() == prev.type(), "optical flow: the frames differ in type (",
              typeName(prev.type()), " and ", typeName(next.type()), ")");
  NUDGE_CHECK(prev.size() == next.size(), "optical flow: the frames differ in size (", prev.cols,
              "x", prev.rows, " and ", next.cols, "x", next.rows, ")");
  NUDGE_CHECK(initial_flow.empty() ||
                  (initial_flow.type() == CV_32FC2 && initial_flow.size() == prev.size()),
              "optical flow: the initial flow is ", typeName(initial_flow.type()), " of ",
              initial_flow.cols, "x", initial_flow.rows, ", expected CV_32FC2 of the frames' ",
              prev.cols, "x", prev.rows);
  const cv::Size input = prev.size();
  const int f = config_.downscale;
  const cv::Size small(static_cast<int>(std::lround(static_cast<double>(input.width) / f)),
                       static_cast<int>(std::lround(static_cast<double>(input.height) / f)));
  NUDGE_CHECK(small.width >= kMinSidePx && small.height >= kMinSidePx, "optical flow: a ",
              input.width, "x", input.height, " frame at downscale ", f, " gives ", small.width,
              "x", small.height, " px, below the minimum of ", kMinSidePx, "x", kMinSidePx);

  // Grey images at the flow's resolution (area averaging also lowers the pixel noise).
  Impl& m = *impl_;
  if (prev.channels() == 3) {
    cv::cvtColor(prev, m.grey_prev, cv::COLOR_BGR2GRAY);
    cv::cvtColor(next, m.grey_next, cv::COLOR_BGR2GRAY);
  } else {
    m.grey_prev = prev;
    m.grey_next = next;
  }
  const cv::Mat* p0 = &m.grey_prev;
  const cv::Mat* p1 = &m.grey_next;
  if (f > 1) {
    cv::resize(m.grey_prev, m.small_prev, small, 0, 0, cv::INTER_AREA);
    cv::resize(m.grey_next, m.small_next, small, 0, 0, cv::INTER_AREA);
    p0 = &m.small_prev;
    p1 = &m.small_next;
  }

  // The flow itself. A fresh output each call unless a guess is given: DIS takes a same-sized
  // CV_32FC2 output as its candidates (OpenCV 4.6 DISOpticalFlow::calc).
  FlowResult result;
  result.computed_size = small;
  cv::Mat flow;
  if (!initial_flow.empty() && config_.method == FlowMethod::kDis) {
    if (f > 1) {
      cv::resize(initial_flow, flow, small, 0, 0, cv::INTER_AREA);
      cv::multiply(flow,
                   cv::Scalar(static_cast<double>(small.width) / input.width,
                              static_cast<double>(small.height) / input.height),
                   flow);
    } else {
      flow = initial_flow.clone();
    }
  }
  if (config_.method == FlowMethod::kFarneback) {
    cv::calcOpticalFlowFarneback(
        *p0, *p1, flow, config_.farneback_pyr_scale, config_.farneback_levels,
        config_.farneback_window_px, config_.farneback_iterations, config_.farneback_poly_n,
        config_.farneback_poly_sigma,
        config_.farneback_gaussian_window ? cv::OPTFLOW_FARNEBACK_GAUSSIAN : 0);
  } else {
    m.dis->calc(*p0, *p1, flow);
  }
  if (f > 1) {
    // Back to input pixels: bilinear upsampling, vectors scaled by the size ratio per axis.
    cv::resize(flow, result.flow, input, 0, 0, cv::INTER_LINEAR);
    cv::multiply(result.flow,
                 cv::Scalar(static_cast<double>(input.width) / small.width,
                            static_cast<double>(input.height) / small.height),
                 result.flow);
  } else {
    result.flow = flow;
  }

  // Texture test: smaller eigenvalue of the structure tensor. cv::cornerMinEigenVal on an 8-bit
  // image with a 3x3 Sobel scales the derivatives by 1 / (4 * block * 255) and sums their
  // products over the block, so it returns lambda * 4 / 255^2 for the eigenvalue lambda of the
  // block-averaged tensor of gradients in levels/px (Sobel / 8); checked in optical_flow_test.
  if (config_.min_texture > 0.0) {
    cv::cornerMinEigenVal(*p0, m.min_eig, config_.texture_window_px, 3);
    const double threshold = config_.min_texture * 4.0 / (255.0 * 255.0);
    cv::Mat valid_small;
    cv::compare(m.min_eig, threshold, valid_small, cv::CMP_GE);
    if (f > 1) {
      cv::resize(valid_small, result.valid, input, 0, 0, cv::INTER_NEAREST);
    } else {
      result.valid = valid_small;
    }
    result.valid_fraction =
        cv::countNonZero(result.valid) / static_cast<double>(result.valid.total());
  }

  std::ostringstream msg;
  msg << (config_.method == FlowMethod::kFarneback ? "Farneback" : "DIS") << " flow " << input.width
      << "x" << input.height;
  if (f > 1) msg << " (computed at " << small.width << "x" << small.height << ")";
  if (config_.min_texture > 0.0) msg << ", " << 100.0 * result.valid_fraction << " % textured";
  result.message = msg.str();
  return result;
}

FlowResult computeOpticalFlow(const cv::Mat& prev, const cv::Mat& next, const FlowConfig& config) {
  OpticalFlow estimator(config);
  return estimator.compute(prev, next);
}

}  // namespace nudge::collision
