#pragma once
// Pinhole camera without distortion. Pixel (0,0) is the centre of the top-left pixel; the camera
// frame C has x right, y down, z forward (the convention of ../shared/real and OpenCV).

#include <Eigen/Core>
#include <optional>
#include <string>

namespace nudge {

struct CameraModel {
  int width = 640;   ///< [px]
  int height = 480;  ///< [px]
  double fx = 525.0;  ///< focal length [px]
  double fy = 525.0;  ///< focal length [px]
  double cx = 319.5;  ///< principal point [px]
  double cy = 239.5;  ///< principal point [px]

  /// Point in C of pixel (u, v) at depth z (z along the optical axis, not the ray).
  Eigen::Vector3d backProject(double u, double v, double z) const {
    return {(u - cx) * z / fx, (v - cy) * z / fy, z};
  }
  /// Pixel of a point p_C in front of the camera; nullopt when z <= 0.
  std::optional<Eigen::Vector2d> project(const Eigen::Vector3d& p_C) const {
    if (p_C.z() <= 0.0) return std::nullopt;
    return Eigen::Vector2d(fx * p_C.x() / p_C.z() + cx, fy * p_C.y() / p_C.z() + cy);
  }
  bool contains(const Eigen::Vector2d& uv) const {
    return uv.x() >= -0.5 && uv.y() >= -0.5 && uv.x() < width - 0.5 && uv.y() < height - 0.5;
  }
  /// Empty string if valid, otherwise a message naming the bad field.
  std::string validate() const;
};

}  // namespace nudge
