#include "nudge/core/rgbd_frame.hpp"

#include <sstream>

namespace nudge {

std::string RgbdFrame::validate() const {
  if (std::string e = camera.validate(); !e.empty()) return "camera: " + e;
  std::ostringstream os;
  if (color.empty() || color.type() != CV_8UC3) {
    os << "colour image must be 8-bit, 3 channels";
  } else if (depth_m.empty() || depth_m.type() != CV_32FC1) {
    os << "depth image must be 32-bit float, 1 channel";
  } else if (color.size() != depth_m.size()) {
    os << "colour " << color.cols << "x" << color.rows << " and depth " << depth_m.cols << "x"
       << depth_m.rows << " differ in size";
  } else if (color.cols != camera.width || color.rows != camera.height) {
    os << "images are " << color.cols << "x" << color.rows << " but the camera is "
       << camera.width << "x" << camera.height;
  }
  return os.str();
}

}  // namespace nudge
