#pragma once
// Dense optical flow between two camera frames (thesis §5.1.2): "the optical flow between the
// current camera image and the one taken at the last iteration of the collision check", computed
// with OpenCV 4.6. Two methods:
// - Farneback (2003), the thesis's choice: each neighbourhood approximated by a quadratic
//   polynomial whose translation is found in closed form, coarse to fine over a pyramid.
// - DIS (Kroeger et al. 2016, "Fast Optical Flow using Dense Inverse Search"), several times
//   faster at similar accuracy on textured scenes: the choice that leaves time for hand tracking
//   within the 30 frames/s of the whole chain (docs/benchmarks.md).
// Both run on the grey image. An optional downscale computes the flow at 1/downscale of the input
// resolution (area averaging); the result is always returned at the input resolution, upsampled
// bilinearly with the vectors scaled back to input pixels.
//
// Besides the flow, the estimator can mark where the previous frame has texture enough for the
// flow to mean anything (FlowResult::valid): the thesis notes that "in larger monotone image
// regions it does not return any values"; Farneback and DIS do return values there (zero or
// propagated), so nudge tests the structure tensor's smaller eigenvalue (the aperture problem:
// flow is determined only where the image has gradients in two directions) and the collision
// detector ignores the flow where it fails.

#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>

namespace nudge::collision {

/// The dense optical flow algorithm.
enum class FlowMethod {
  kFarneback,  ///< cv::calcOpticalFlowFarneback (thesis §5.1.2)
  kDis,        ///< cv::DISOpticalFlow (faster)
};

/// cv::DISOpticalFlow's presets (OpenCV 4.6 DISOpticalFlow::create; all use 8-px patches).
enum class DisPreset {
  kUltrafast,  ///< finest scale 2, stride 4, 12 descent iterations, no variational refinement
  kFast,       ///< finest scale 2, stride 4, 16 descent iterations, 5 variational iterations
  kMedium,     ///< finest scale 1, stride 3, 25 descent iterations, 5 variational iterations
};

/// Options of OpticalFlow.
struct FlowConfig {
  /// DIS by default: at 640x480 it leaves time for tracking at 30 frames/s, Farneback does not
  /// (bench/collision_bench.cpp), and on weak texture Farneback shrinks the motion (measured on
  /// value noise of 24-px cells, most pixels below min_texture = 4: 2.68 px for a 3 px shift,
  /// DIS 2.99 px). kFarneback reproduces the thesis.
  FlowMethod method = FlowMethod::kDis;

  // Farneback parameters (cv::calcOpticalFlowFarneback). Defaults are OpenCV's documented
  // example values, which the thesis's setup presumably used.
  /// Scale between pyramid levels, in (0, 1); 0.5 is the classical image pyramid.
  double farneback_pyr_scale = 0.5;
  /// Pyramid levels beyond the input (0 = only the input). 3 levels at scale 0.5 follow motions
  /// of up to ~8x the window's reach, well above the few pixels per frame of a grasp approach.
  int farneback_levels = 3;
  /// Averaging window [px], odd or even >= 3. 15 is robust to noise at the cost of blurring
  /// motion boundaries over ~7 px (the object's outline; its interior stays sharp).
  int farneback_window_px = 15;
  /// Iterations per pyramid level. 3 converges for motions of a few pixels.
  int farneback_iterations = 3;
  /// Pixel neighbourhood of the polynomial expansion: 5 or 7 (OpenCV supports only these).
  int farneback_poly_n = 5;
  /// Gaussian sigma of the polynomial expansion; OpenCV recommends 1.1 for poly_n 5, 1.5 for 7.
  /// 1.2 is its example value for 5.
  double farneback_poly_sigma = 1.2;
  /// Gaussian instead of box averaging window: more accurate, ~2x slower. Off as in the example.
  bool farneback_gaussian_window = false;

  /// DIS preset. kUltrafast with dis_finest_scale = 1 (below) is as accurate as kFast at that
  /// scale on the tests' rendered scenes at half its cost (the variational refinement that kFast
  /// adds matters little once the patches run at half resolution).
  DisPreset dis_preset = DisPreset::kUltrafast;
  /// Overrides the preset's finest pyramid level (0 = full resolution of the flow's input, 1 =
  /// half, 2 = quarter); -1 keeps the preset's (2 for kUltrafast and kFast). At a quarter of the
  /// resolution a small object's fine texture aliases: on a rendered 60x44 px object moved with
  /// the background, DIS kFast at scale 2 reported it moving by up to 3.5 px in 1 of 12 scenes
  /// (fine speckle) and 6 of 12 (2-4 px checks); at scale 1, 0 and 3 of 12. Scale 0 costs ~4x
  /// scale 1 (bench/collision_bench.cpp).
  int dis_finest_scale = 1;

  /// Compute the flow at 1/downscale of the input resolution (1 = full resolution), in [1, 8].
  /// 2 divides the cost by ~3-4 and still resolves a 5 cm object at 1 m (29 px -> 14 px).
  int downscale = 1;

  /// FlowResult::valid marks pixels where the previous grey image's structure tensor, averaged
  /// over texture_window_px, has its smaller eigenvalue >= min_texture, in (grey levels / px)^2
  /// (gradients as Sobel / 8, the central difference). Pixel noise of sigma levels alone gives
  /// ~0.19 sigma^2 on a plain surface (1.2 for a camera's 2.5 levels); 2 is 1.7x that, so plain
  /// surfaces stay invalid while weak real texture passes: measured fractions of valid pixels at
  /// 2 are 16-58 % on the real Kinect frames of ../shared/real, 58 % on the simulator's linen
  /// table texture, 2-5 % on its wood (grain is one-directional: the aperture problem). 0 skips
  /// the test and leaves FlowResult::valid empty.
  double min_texture = 2.0;
  /// Side of the structure tensor's box window [px, at the flow's resolution], odd >= 3. 7 is
  /// about DIS's 8-px patch, the support over which the flow is actually estimated.
  int texture_window_px = 7;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// Outcome of OpticalFlow::compute().
struct FlowResult {
  /// CV_32FC2 at the input size: flow(y, x) = (dx, dy) [px] such that prev(y, x) ~ next(y + dy,
  /// x + dx) (OpenCV's convention).
  cv::Mat flow;
  /// CV_8UC1 at the input size, 255 where the previous frame has texture enough for a flow
  /// estimate (FlowConfig::min_texture), else 0; empty when min_texture = 0.
  cv::Mat valid;
  /// Size at which the flow was computed (input size / downscale, rounded).
  cv::Size computed_size;
  /// Fraction of valid pixels (1 when the texture test is off).
  double valid_fraction = 1.0;
  /// One-line summary.
  std::string message;
};

/// Dense optical flow estimator (§5.1.2). Keeps the DIS instance and scratch images across calls
/// (one estimator per camera stream); compute() is not thread-safe on one instance.
class OpticalFlow {
 public:
  /// Throws nudge::Error if `config` is invalid.
  explicit OpticalFlow(const FlowConfig& config = {});
  ~OpticalFlow();
  OpticalFlow(OpticalFlow&&) noexcept;
  OpticalFlow& operator=(OpticalFlow&&) noexcept;
  OpticalFlow(const OpticalFlow&) = delete;
  OpticalFlow& operator=(const OpticalFlow&) = delete;

  /// Flow from `prev` to `next`: both CV_8UC3 (BGR) or CV_8UC1 (grey), of the same size, at
  /// least 16x16 px (the smallest pyramid either method runs on at downscale 1). Throws
  /// nudge::Error naming the fault for an empty image, different sizes or types, or another type.
  /// `initial_flow`, if not empty, is a guess of the flow (CV_32FC2 of the frames' size, in
  /// their pixels; e.g. predictedEgoFlowField(), the head's motion): DIS tries it at every patch
  /// of every pyramid level besides its own candidates and starts where the patch fits best
  /// (OpenCV's "temporal candidates"). Farneback does not use it: OPTFLOW_USE_INITIAL_FLOW only
  /// starts its coarsest level there, which on a texture repeating every 16 px lost a 19-px
  /// guess to the 3-px alias (optical_flow_test), and the thesis's method stays as it was.
  /// Throws nudge::Error for a guess of another size or type.
  FlowResult compute(const cv::Mat& prev, const cv::Mat& next,
                     const cv::Mat& initial_flow = cv::Mat());

  const FlowConfig& config() const { return config_; }  ///< the options in use

 private:
  struct Impl;
  FlowConfig config_;
  std::unique_ptr<Impl> impl_;
};

/// One-shot convenience: OpticalFlow(config).compute(prev, next).
FlowResult computeOpticalFlow(const cv::Mat& prev, const cv::Mat& next,
                              const FlowConfig& config = {});

}  // namespace nudge::collision
