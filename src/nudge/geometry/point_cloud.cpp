#include "nudge/geometry/point_cloud.hpp"

#include <cmath>
#include <sstream>

#include "nudge/core/check.hpp"

namespace nudge {

void PointCloud::reserve(std::size_t n, bool with_normals) {
  points_W.reserve(n);
  colors.reserve(n);
  pixels.reserve(n);
  if (with_normals || hasNormals()) normals_W.reserve(n);
}

void PointCloud::clear() {
  points_W.clear();
  normals_W.clear();
  colors.clear();
  pixels.clear();
}

void PointCloud::push_back(const Eigen::Vector3f& p_W, const Rgb8& rgb,
                           const Eigen::Vector2i& pixel) {
  NUDGE_CHECK(!hasNormals(), "PointCloud::push_back: the cloud has normals (", normals_W.size(),
              "), so a point must come with its normal");
  points_W.push_back(p_W);
  colors.push_back(rgb);
  pixels.push_back(pixel);
}

void PointCloud::push_back(const Eigen::Vector3f& p_W, const Eigen::Vector3f& n_W,
                           const Rgb8& rgb, const Eigen::Vector2i& pixel) {
  NUDGE_CHECK(normals_W.size() == points_W.size(), "PointCloud::push_back: the cloud has ",
              points_W.size(), " points but ", normals_W.size(),
              " normals, so a point with a normal cannot be added");
  points_W.push_back(p_W);
  normals_W.push_back(n_W);
  colors.push_back(rgb);
  pixels.push_back(pixel);
}

PointCloud PointCloud::subset(std::span<const int> indices) const {
  PointCloud out;
  out.reserve(indices.size(), hasNormals());
  const int n = static_cast<int>(size());
  for (const int i : indices) {
    NUDGE_CHECK(i >= 0 && i < n, "PointCloud::subset: index ", i, " outside [0, ", n, ")");
    out.points_W.push_back(points_W[i]);
    out.colors.push_back(colors[i]);
    out.pixels.push_back(pixels[i]);
    if (hasNormals()) out.normals_W.push_back(normals_W[i]);
  }
  return out;
}

PointCloud PointCloud::transformed(const Eigen::Isometry3d& X_NW) const {
  PointCloud out = *this;
  const Eigen::Isometry3f X = X_NW.cast<float>();
  const Eigen::Matrix3f R = X.linear();
  for (auto& p : out.points_W) p = X * p;
  for (auto& n : out.normals_W) n = R * n;
  return out;
}

PointCloud PointCloud::fromPoints(std::vector<Eigen::Vector3f> points) {
  PointCloud out;
  const std::size_t n = points.size();
  out.points_W = std::move(points);
  out.colors.assign(n, Rgb8::Zero());
  out.pixels.assign(n, noPixel());
  return out;
}

std::string PointCloud::validate() const {
  std::ostringstream os;
  if (colors.size() != size()) {
    os << "colors has " << colors.size() << " entries but points_W has " << size();
  } else if (pixels.size() != size()) {
    os << "pixels has " << pixels.size() << " entries but points_W has " << size();
  } else if (!normals_W.empty() && normals_W.size() != size()) {
    os << "normals_W has " << normals_W.size() << " entries but points_W has " << size()
       << " (must be empty or equal)";
  }
  return os.str();
}

std::string CloudConfig::validate() const {
  std::ostringstream os;
  if (pixel_stride < 1 || pixel_stride > 64) {
    os << "CloudConfig.pixel_stride = " << pixel_stride << " must be within 1..64";
  } else if (!(std::isfinite(min_depth_m) && min_depth_m >= 0.0)) {
    os << "CloudConfig.min_depth_m = " << min_depth_m << " must be finite and >= 0";
  } else if (!(max_depth_m > min_depth_m)) {
    os << "CloudConfig.max_depth_m = " << max_depth_m << " must exceed min_depth_m = "
       << min_depth_m;
  }
  return os.str();
}

int OrganizedCloud::atPixel(int u, int v) const {
  if (u < 0 || v < 0 || u % stride != 0 || v % stride != 0) return -1;
  const int col = u / stride;
  const int row = v / stride;
  if (col >= width || row >= height) return -1;
  return at(col, row);
}

OrganizedCloud makeOrganizedCloud(const RgbdFrame& frame, const CloudConfig& config) {
  if (const std::string e = frame.validate(); !e.empty()) NUDGE_FAIL("makeOrganizedCloud: ", e);
  if (const std::string e = config.validate(); !e.empty()) NUDGE_FAIL("makeOrganizedCloud: ", e);

  const int s = config.pixel_stride;
  OrganizedCloud out;
  out.stride = s;
  out.camera = frame.camera;
  out.X_WC = frame.X_WC;
  out.width = (frame.camera.width + s - 1) / s;
  out.height = (frame.camera.height + s - 1) / s;
  out.index.assign(static_cast<std::size_t>(out.width) * out.height, -1);
  out.cloud.reserve(out.index.size());

  // Back-project in the camera frame with precomputed ray slopes, then map into W in float:
  // float keeps 0.1 mm resolution up to kilometres, far below depth noise.
  const Eigen::Matrix3f R_WC = frame.X_WC.linear().cast<float>();
  const Eigen::Vector3f t_WC = frame.X_WC.translation().cast<float>();
  const CameraModel& cam = frame.camera;
  std::vector<float> slope_x(out.width);
  for (int c = 0; c < out.width; ++c) slope_x[c] = static_cast<float>((c * s - cam.cx) / cam.fx);
  const auto z_min = static_cast<float>(config.min_depth_m);
  const auto z_max = static_cast<float>(config.max_depth_m);

  for (int r = 0; r < out.height; ++r) {
    const int v = r * s;
    const float slope_y = static_cast<float>((v - cam.cy) / cam.fy);
    const float* depth_row = frame.depth_m.ptr<float>(v);
    const cv::Vec3b* color_row = frame.color.ptr<cv::Vec3b>(v);
    int* index_row = out.index.data() + static_cast<std::size_t>(r) * out.width;
    for (int c = 0; c < out.width; ++c) {
      const int u = c * s;
      const float z = depth_row[u];
      if (!(z >= z_min && z <= z_max)) continue;  // also rejects NaN
      const Eigen::Vector3f p_C(slope_x[c] * z, slope_y * z, z);
      const cv::Vec3b bgr = color_row[u];
      index_row[c] = static_cast<int>(out.cloud.size());
      out.cloud.points_W.push_back(R_WC * p_C + t_WC);
      out.cloud.colors.emplace_back(bgr[2], bgr[1], bgr[0]);
      out.cloud.pixels.emplace_back(u, v);
    }
  }
  return out;
}

}  // namespace nudge
