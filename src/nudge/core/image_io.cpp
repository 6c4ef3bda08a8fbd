#include "nudge/core/image_io.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <string>
#include <vector>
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

/// Largest decoded image accepted [bytes]: 8192 x 8192 RGBA at 8 bits, or 16 times a 1280 x 720
/// RGB-D pair. Within kMaxSidePx, a 16-bit RGBA header would still ask for 2 GiB.
constexpr std::uint64_t kMaxDecodedBytes = std::uint64_t{256} << 20;

std::uint32_t be32(const std::vector<uchar>& b, std::size_t at) {
  return (std::uint32_t{b[at]} << 24) | (std::uint32_t{b[at + 1]} << 16) |
         (std::uint32_t{b[at + 2]} << 8) | std::uint32_t{b[at + 3]};
}

/// Checks a PNG before anything is decoded: the signature (cv::imdecode would also decode JPEG,
/// TIFF, WebP, ... from a file named .png), the IHDR size, and the chunk structure: every chunk
/// within the file, no animation chunks (Debian's libpng decodes APNG, and an fcTL chunk can make
/// it allocate gigabytes for a 4 x 3 image), an IEND at the end.
void checkPng(const fs::path& file, const std::vector<uchar>& b) {
  static constexpr std::array<unsigned char, 8> kSignature{0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  NUDGE_CHECK(b.size() >= 33 && std::equal(kSignature.begin(), kSignature.end(), b.begin()),
              file.string(), ": not a PNG file");
  NUDGE_CHECK(be32(b, 8) == 13 && b[12] == 'I' && b[13] == 'H' && b[14] == 'D' && b[15] == 'R',
              file.string(), ": not a PNG file (no IHDR chunk first)");
  const std::uint32_t w = be32(b, 16), ht = be32(b, 20);
  NUDGE_CHECK(w >= 1 && ht >= 1 && w <= kMaxSidePx && ht <= kMaxSidePx, file.string(),
              ": PNG size ", w, "x", ht, " outside 1..", kMaxSidePx, " px");
  // What cv::imdecode(IMREAD_UNCHANGED) makes of it: grey stays one channel, RGB three; palette,
  // grey + alpha and RGBA may become four. 16-bit samples take two bytes.
  const unsigned bit_depth = b[24], colour_type = b[25];
  const std::uint64_t channels = colour_type == 0 ? 1 : colour_type == 2 ? 3 : 4;
  const std::uint64_t bytes = std::uint64_t{w} * ht * channels * (bit_depth > 8 ? 2 : 1);
  NUDGE_CHECK(bytes <= kMaxDecodedBytes, file.string(), ": PNG size ", w, "x", ht, " would decode to ",
              bytes >> 20, " MiB, more than the ", kMaxDecodedBytes >> 20, " MiB accepted");
  // Each chunk: length, type, data, CRC.
  for (std::size_t at = 8;;) {
    NUDGE_CHECK(b.size() - at >= 12, file.string(), ": truncated PNG (no IEND chunk)");
    const std::uint64_t length = be32(b, at);
    const std::string type(reinterpret_cast<const char*>(&b[at + 4]), 4);
    NUDGE_CHECK(length <= b.size() - at - 12, file.string(), ": truncated PNG (", type,
                " chunk of ", length, " bytes at byte ", at, " runs past the end)");
    NUDGE_CHECK(type != "acTL" && type != "fcTL" && type != "fdAT", file.string(),
                ": animated PNG (", type, " chunk) not supported; save one frame");
    if (type == "IEND") return;
    at += 12 + length;
  }
}

cv::Mat readAny(const fs::path& file) {
  NUDGE_CHECK(fs::is_regular_file(file), file.string(), ": file not found");
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(file, ec);
  NUDGE_CHECK(!ec && size <= 2 * kMaxDecodedBytes, file.string(), ": PNG file of ", size >> 20,
              " MiB, more than the ", (2 * kMaxDecodedBytes) >> 20, " MiB accepted");
  std::vector<uchar> bytes(size);
  std::ifstream in(file, std::ios::binary);
  in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size));
  NUDGE_CHECK(in.gcount() == static_cast<std::streamsize>(size), file.string(), ": cannot read");
  checkPng(file, bytes);
  cv::Mat image;
  try {
    image = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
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
