#include "nudge/core/frame_io.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <regex>

#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"
#include "nudge/core/image_io.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/core/pose.hpp"

namespace nudge {
namespace fs = std::filesystem;

namespace {

struct CameraFile {
  CameraModel camera;
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
  bool pose_known = false;
  double depth_scale_m_per_unit = 0.001;
};

CameraFile readCameraJson(const fs::path& file) {
  const Json j = readJsonFile(file);
  NUDGE_CHECK(j.is_object(), file.string(), ": expected a JSON object");
  CameraFile c;
  const double w = jsonNumber(j, "width", file), h = jsonNumber(j, "height", file);
  NUDGE_CHECK(w == std::floor(w) && h == std::floor(h) && w >= 1 && h >= 1 && w <= 16384 &&
                  h <= 16384,
              file.string(), ": width/height must be whole numbers in 1..16384, got ", w, "x", h);
  c.camera.width = static_cast<int>(w);
  c.camera.height = static_cast<int>(h);
  c.camera.fx = jsonNumber(j, "fx", file);
  c.camera.fy = jsonNumber(j, "fy", file);
  c.camera.cx = jsonNumber(j, "cx", file);
  c.camera.cy = jsonNumber(j, "cy", file);
  if (std::string e = c.camera.validate(); !e.empty()) NUDGE_FAIL(file.string(), ": ", e);
  if (j.contains("depth_scale_m_per_unit")) {
    c.depth_scale_m_per_unit = jsonNumber(j, "depth_scale_m_per_unit", file);
    NUDGE_CHECK(c.depth_scale_m_per_unit > 0 && c.depth_scale_m_per_unit < 1, file.string(),
                ": field 'depth_scale_m_per_unit' must be in (0, 1), got ",
                c.depth_scale_m_per_unit);
  }
  if (j.contains("X_WC")) {
    const Json& x = j["X_WC"];
    NUDGE_CHECK(x.is_array() && x.size() == 16, file.string(),
                ": field 'X_WC' must be an array of 16 numbers (row-major 4x4)");
    std::array<double, 16> m{};
    for (size_t i = 0; i < 16; ++i) {
      NUDGE_CHECK(x[i].is_number(), file.string(), ": field 'X_WC' element ", i,
                  " is not a number");
      m[i] = x[i].get<double>();
    }
    const std::string what = file.string() + ": field 'X_WC'";
    c.X_WC = fromRowMajor(m, what.c_str());
    c.pose_known = true;
  }
  return c;
}

// The per-frame camera motion of a recording whose camera moved (../shared/real/pcl_kinect_static).
bool readFramePose(const fs::path& dir, const std::string& name, Eigen::Isometry3d* X_C0C) {
  const fs::path file = dir / "frame_poses.json";
  if (name.empty() || !fs::exists(file)) return false;
  const Json j = readJsonFile(file);
  NUDGE_CHECK(j.is_object() && j.contains("frames") && j["frames"].is_array(), file.string(),
              ": expected an object with a 'frames' array");
  for (const Json& f : j["frames"]) {
    if (!f.is_object() || !f.contains("frame") || !f["frame"].is_string() ||
        f["frame"].get<std::string>() != name)
      continue;
    const auto m = jsonField<std::array<double, 16>>(f, "T_cam0_from_cam", file);
    const std::string what = file.string() + ": frame " + name;
    *X_C0C = fromRowMajor(m, what.c_str());
    return true;
  }
  return false;
}

}  // namespace

std::vector<std::string> listFrames(const fs::path& dir) {
  NUDGE_CHECK(fs::is_directory(dir), dir.string(), ": frame directory not found");
  std::vector<std::string> names;
  if (fs::exists(dir / "color.png")) names.emplace_back();
  static const std::regex pattern(R"((\d{6})-color\.png)");
  for (const auto& entry : fs::directory_iterator(dir)) {
    std::smatch m;
    const std::string file = entry.path().filename().string();
    if (std::regex_match(file, m, pattern)) names.push_back(m[1]);
  }
  std::sort(names.begin(), names.end());
  NUDGE_CHECK(!names.empty(), dir.string(),
              ": no frame found (expected color.png or NNNNNN-color.png)");
  return names;
}

RgbdFrame loadFrame(const fs::path& dir, const std::string& name) {
  NUDGE_CHECK(fs::is_directory(dir), dir.string(), ": frame directory not found");
  const std::string prefix = name.empty() ? "" : name + "-";
  const CameraFile cam = readCameraJson(dir / "camera.json");
  RgbdFrame frame;
  frame.camera = cam.camera;
  frame.X_WC = cam.X_WC;
  frame.pose_known = cam.pose_known;
  Eigen::Isometry3d X_C0C;
  if (readFramePose(dir, name, &X_C0C)) frame.X_WC = cam.X_WC * X_C0C;

  const fs::path color_file = dir / (prefix + "color.png");
  const fs::path depth_file = dir / (prefix + "depth.png");
  frame.color = readColorPng(color_file);
  const cv::Mat depth_raw = readU16Png(depth_file);
  NUDGE_CHECK(depth_raw.size() == frame.color.size(), depth_file.string(), ": depth is ",
              depth_raw.cols, "x", depth_raw.rows, " but colour is ", frame.color.cols, "x",
              frame.color.rows);
  NUDGE_CHECK(frame.color.cols == cam.camera.width && frame.color.rows == cam.camera.height,
              color_file.string(), ": image is ", frame.color.cols, "x", frame.color.rows,
              " but camera.json says ", cam.camera.width, "x", cam.camera.height);
  depth_raw.convertTo(frame.depth_m, CV_32F, cam.depth_scale_m_per_unit);
  return frame;
}

void saveCameraJson(const CameraModel& camera, const Eigen::Isometry3d& X_WC,
                    const fs::path& file) {
  Json j;
  j["width"] = camera.width;
  j["height"] = camera.height;
  j["fx"] = camera.fx;
  j["fy"] = camera.fy;
  j["cx"] = camera.cx;
  j["cy"] = camera.cy;
  j["depth_scale_m_per_unit"] = 0.001;
  j["X_WC"] = toRowMajor(X_WC);
  writeJsonFile(file, j);
}

void saveFrame(const RgbdFrame& frame, const fs::path& dir) {
  if (std::string e = frame.validate(); !e.empty()) NUDGE_FAIL("cannot save frame: ", e);
  ensureWritableDir(dir);
  cv::Mat depth_mm;
  // Round to whole millimetres; NaN and negatives become 0 = invalid; beyond 65.535 m invalid.
  cv::Mat d = frame.depth_m.clone();
  cv::patchNaNs(d, 0.0);
  d.setTo(0.0f, d < 0.0f);
  d.setTo(0.0f, d > 65.535f);
  d.convertTo(depth_mm, CV_16U, 1000.0);
  writePng(dir / "color.png", frame.color);
  writePng(dir / "depth.png", depth_mm);
  saveCameraJson(frame.camera, frame.X_WC, dir / "camera.json");
}

}  // namespace nudge
