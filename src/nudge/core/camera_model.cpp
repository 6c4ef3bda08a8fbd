#include "nudge/core/camera_model.hpp"

#include <cmath>
#include <sstream>

namespace nudge {

std::string CameraModel::validate() const {
  std::ostringstream os;
  if (width < 1 || height < 1 || width > 16384 || height > 16384) {
    os << "image size " << width << "x" << height << " must be within 1..16384";
  } else if (!(std::isfinite(fx) && fx > 0) || !(std::isfinite(fy) && fy > 0)) {
    os << "focal lengths fx=" << fx << ", fy=" << fy << " must be finite and positive";
  } else if (!std::isfinite(cx) || !std::isfinite(cy)) {
    os << "principal point cx=" << cx << ", cy=" << cy << " must be finite";
  }
  return os.str();
}

}  // namespace nudge
