// Fuzzes the PNG readers of core/image_io (readColorPng, readU16Png) with the whole input as
// the file. Both readers go through cv::imread, which picks a decoder by the file's signature,
// so the fuzzer can reach every codec OpenCV was built with, not only PNG.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "fuzz_support.hpp"
#include "nudge/core/image_io.hpp"

namespace nudge::fuzz {
namespace fs = std::filesystem;

namespace {
fs::path g_file;

std::string encodePng(const cv::Mat& image) {
  std::vector<uchar> buf;
  if (!cv::imencode(".png", image, buf)) finding("seeds", "cannot encode a PNG");
  return {buf.begin(), buf.end()};
}
}  // namespace

void setUp() { g_file = freshDir("png") / "image.png"; }

std::vector<Seed> seeds() {
  cv::Mat rgb(3, 4, CV_8UC3), rgba(3, 4, CV_8UC4), gray(3, 4, CV_8UC1), d16(3, 4, CV_16UC1),
      rgb16(2, 2, CV_16UC3);
  cv::randu(rgb, 0, 255);
  cv::randu(rgba, 0, 255);
  cv::randu(gray, 0, 255);
  cv::randu(d16, 0, 65535);
  cv::randu(rgb16, 0, 65535);
  return {{"rgb8", encodePng(rgb)},     {"rgba8", encodePng(rgba)},   {"gray8", encodePng(gray)},
          {"depth16", encodePng(d16)}, {"rgb16", encodePng(rgb16)}};
}

}  // namespace nudge::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace nudge::fuzz;
  writeFile(g_file, std::string_view(reinterpret_cast<const char*>(data), size));
  expectLoadOrError("readColorPng", [&] {
    const cv::Mat m = nudge::readColorPng(g_file);
    if (m.type() != CV_8UC3 || m.empty()) finding("readColorPng", "returned a non-CV_8UC3 image");
  });
  expectLoadOrError("readU16Png", [&] {
    const cv::Mat m = nudge::readU16Png(g_file);
    if (m.type() != CV_16UC1 || m.empty()) finding("readU16Png", "returned a non-CV_16UC1 image");
  });
  return 0;
}
