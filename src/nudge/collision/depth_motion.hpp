#pragma once
// Motion along the line of sight, from the depth images (beyond the thesis, §6.3.1's 90 deg
// case). An object pushed straight away from or towards the camera barely moves in the image: a
// 5 mm push at 90 deg to the image plane expands it by a fraction of a pixel, which leaves the
// optical flow of §5.1.3 fewer than a handful of distinct vectors. Its depth, though, changes by
// the full 5 mm over its whole visible surface, well above an RGB-D sensor's noise once a few
// dozen pixels are averaged (Kinect v1: 1.3-1.6 mm per pixel and frame at 0.6-0.8 m).
//
// The test, in the window in front of the hand: each pixel p of the previous frame with depth d0
// is moved by the head's motion (X_C1C0, the kinematic ego-motion of collision_detector.hpp) to
// the point X1 = X_C1C0 * backproject(p, d0), and the current depth at project(X1) is compared
// with X1's depth. The change is measured only where both depths lie on a smooth surface (no depth
// edge within edge_radius_px: at an object's outline a sub-pixel error of the pose or the
// sensor's edge jitter makes changes of centimetres), outside the (dilated) hand and arm mask,
// and below max_change_m (a hand arriving in front of the table is a change of decimetres, not a
// push). The changes are averaged over cells of cell_px x cell_px pixels; the per-pixel noise
// sigma is measured robustly over the whole image (the median absolute change, which also
// removes a common offset of a slightly wrong head pose). A cell moved when its mean change
// exceeds min_change_m and min_change_sigma standard errors; a collision is a 4-connected group of
// moved cells of one sign covering at least min_area_px.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <limits>
#include <opencv2/core/mat.hpp>
#include <string>

#include "nudge/core/camera_model.hpp"

namespace nudge::collision {

/// Options of detectDepthMotion().
struct DepthMotionConfig {
  /// Run the test (CollisionConfig::depth_motion; it needs both depth images and the poses).
  bool enabled = true;
  /// Pixels are sampled on a grid of this spacing [px]; 2 keeps a quarter of them.
  int stride_px = 2;
  /// Side of the cells the changes are averaged over [px]: 8 x 8 px hold 16 samples at stride 2,
  /// the standard error of their mean a quarter of the per-pixel noise (~0.5 mm at 0.7 m).
  int cell_px = 8;
  /// A cell needs this many valid samples.
  int min_cell_samples = 8;
  /// No depth edge (a jump of more than edge_jump_m between the sample and a pixel this far
  /// from it, in either frame) [px]: 3 covers the sensor's 2-px edge jitter.
  int edge_radius_px = 3;
  double edge_jump_m = 0.008;
  /// The hand and arm mask is dilated by this radius [px] before sampling.
  int mask_dilation_px = 8;
  /// Changes above this are not a push [m] (the hand, a neighbour uncovered).
  double max_change_m = 0.03;
  /// A moved cell's mean change is at least this [m] and this many standard errors of the
  /// mean: 3 mm is half the displacement of §6.3.1's 5 mm test, 6 standard errors leave a noise
  /// cell a chance of 2e-9.
  double min_change_m = 0.003;
  double min_change_sigma = 6.0;
  /// A collision is a connected group of moved cells of one sign of at least this area [px]:
  /// 4 cells of 8 x 8 px, a 2.5-cm patch at 0.7 m.
  double min_area_px = 256.0;
  /// Sigma is measured on at most this many samples spread over the image.
  int noise_samples = 4000;

  std::string validate() const;  ///< empty if valid, else the field at fault
};

/// What detectDepthMotion() found.
struct DepthMotion {
  bool measured = false;   ///< the inputs were there and valid
  bool moved = false;      ///< a group of moved cells passed the test
  double sigma_m = 0;      ///< robust per-sample noise of the change [m]
  double offset_m = 0;     ///< median change over the image, removed [m]
  int cells = 0;           ///< cells of the window with enough samples
  int moved_cells = 0;     ///< of them moved (either sign)
  double area_px = 0;      ///< area of the largest group of one sign [px]
  double mean_change_m = 0;  ///< its mean change (negative: towards the camera) [m]
  Eigen::Vector2d centroid_px = Eigen::Vector2d::Zero();  ///< its centre
  /// Per jaw: distance from its fingertip to the nearest cell centre of the group [px] (NaN if
  /// the fingertip is not visible or nothing moved).
  std::array<double, 2> jaw_distance_px{std::numeric_limits<double>::quiet_NaN(),
                                        std::numeric_limits<double>::quiet_NaN()};
  std::string message;  ///< one line
};

/// The depth test in `window` (clipped to the image) between the previous depth `depth0_m` and
/// the current `depth1_m` (CV_32FC1 [m], 0 or non-finite = invalid), the previous camera's pose in
/// the current one `X_C1C0`, pixels of `ignore_mask` (CV_8UC1, non-zero = hand or arm; may be
/// empty) left out. `jaw_tips_px` (NaN = not visible) give DepthMotion::jaw_distance_px. Never
/// throws for bad images (measured = false and the message says why); throws nudge::Error for
/// an invalid config.
DepthMotion detectDepthMotion(const cv::Mat& depth0_m, const cv::Mat& depth1_m,
                              const CameraModel& camera, const Eigen::Isometry3d& X_C1C0,
                              const cv::Rect& window, const cv::Mat& ignore_mask,
                              const std::array<Eigen::Vector2d, 2>& jaw_tips_px,
                              const DepthMotionConfig& config = {});

}  // namespace nudge::collision
