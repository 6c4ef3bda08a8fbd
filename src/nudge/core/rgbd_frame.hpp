#pragma once
// One RGB-D observation as perception receives it: colour, metric depth, intrinsics and the
// camera pose X_WC. This is everything that crosses the firewall from a camera.

#include <Eigen/Geometry>
#include <opencv2/core/mat.hpp>

#include "nudge/core/camera_model.hpp"

namespace nudge {

struct RgbdFrame {
  cv::Mat color;    ///< CV_8UC3, BGR order (OpenCV's), width x height of `camera`
  cv::Mat depth_m;  ///< CV_32FC1, z along the optical axis in metres; 0 = invalid
  CameraModel camera;
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();  ///< camera pose in the world
  /// False when the source gave no pose (e.g. a real frame without X_WC in camera.json): X_WC is
  /// then the identity and perception must estimate gravity itself (from the support plane).
  bool pose_known = true;
  double stamp_s = 0.0;  ///< capture time [s]

  bool empty() const { return color.empty(); }
  /// Empty string if colour, depth and intrinsics agree, otherwise what is wrong.
  std::string validate() const;
};

}  // namespace nudge
