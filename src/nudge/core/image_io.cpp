#include "nudge/core/image_io.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"

namespace nudge {
namespace fs = std::filesystem;

namespace {
cv::Mat readAny(const fs::path& file) {
  NUDGE_CHECK(fs::is_regular_file(file), file.string(), ": file not found");
  cv::Mat image;
  try {
    image = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    image.release();
  }
  NUDGE_CHECK(!image.empty(), file.string(), ": not a decodable image");
  return image;
}
}  // namespace

cv::Mat readColorPng(const fs::path& file) {
  cv::Mat image = readAny(file);
  NUDGE_CHECK(image.depth() == CV_8U && (image.channels() == 3 || image.channels() == 4),
              file.string(), ": expected an 8-bit RGB image, got ", image.channels(),
              " channel(s) of depth code ", image.depth());
  if (image.channels() == 4) cv::cvtColor(image, image, cv::COLOR_BGRA2BGR);
  return image;
}

cv::Mat readU16Png(const fs::path& file) {
  cv::Mat image = readAny(file);
  NUDGE_CHECK(image.depth() == CV_16U && image.channels() == 1, file.string(),
              ": expected a 16-bit single-channel image, got ", image.channels(),
              " channel(s) of depth code ", image.depth());
  return image;
}

void writePng(const fs::path& file, const cv::Mat& image) {
  NUDGE_CHECK(!image.empty(), file.string(), ": refusing to write an empty image");
  writeAtomically(file, [&](const fs::path& tmp) {
    bool ok = false;
    try {
      ok = cv::imwrite(tmp.string(), image);
    } catch (const cv::Exception&) {
      ok = false;
    }
    NUDGE_CHECK(ok, file.string(), ": cannot write PNG");
  });
}

}  // namespace nudge
