#include "nudge/core/image_io.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"

namespace nudge {
namespace fs = std::filesystem;

namespace {
/// Largest image side accepted [px]: camera.json's limit. A 69-byte PNG may claim 30000 x 30000
/// pixels, and the decoder would allocate gigabytes for it.
constexpr std::uint32_t kMaxSidePx = 16384;

/// Checks the PNG signature and the IHDR size before anything is decoded (cv::imread would also
/// decode JPEG, TIFF, WebP, ... from a file named .png).
void checkPngHeader(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::array<unsigned char, 24> h{};
  in.read(reinterpret_cast<char*>(h.data()), h.size());
  static constexpr std::array<unsigned char, 8> kSignature{0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  NUDGE_CHECK(in.gcount() == static_cast<std::streamsize>(h.size()) &&
                  std::equal(kSignature.begin(), kSignature.end(), h.begin()),
              file.string(), ": not a PNG file");
  NUDGE_CHECK(h[12] == 'I' && h[13] == 'H' && h[14] == 'D' && h[15] == 'R', file.string(),
              ": not a PNG file (no IHDR chunk first)");
  auto be32 = [&](int at) {
    return (std::uint32_t{h[at]} << 24) | (std::uint32_t{h[at + 1]} << 16) |
           (std::uint32_t{h[at + 2]} << 8) | std::uint32_t{h[at + 3]};
  };
  const std::uint32_t w = be32(16), ht = be32(20);
  NUDGE_CHECK(w >= 1 && ht >= 1 && w <= kMaxSidePx && ht <= kMaxSidePx, file.string(),
              ": PNG size ", w, "x", ht, " outside 1..", kMaxSidePx, " px");
}

cv::Mat readAny(const fs::path& file) {
  NUDGE_CHECK(fs::is_regular_file(file), file.string(), ": file not found");
  checkPngHeader(file);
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

cv::Scalar distinctColor(int id) {
  const double hue = std::fmod(id * 137.508, 360.0) / 2.0;  // OpenCV hue is 0..180
  cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(hue, 230, 255)), bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  const cv::Vec3b c = bgr.at<cv::Vec3b>(0, 0);
  return {static_cast<double>(c[0]), static_cast<double>(c[1]), static_cast<double>(c[2])};
}

}  // namespace nudge
