// Fuzzes the frame loader (core/frame_io: loadFrame, listFrames) over a frame directory of
// docs/architecture.md: camera.json, colour PNG, depth PNG and, for the sequence layout
// NNNNNN-color.png / NNNNNN-depth.png, frame_poses.json.
//
// Input: one selector byte, then the payload. Selector bits:
//   0-1  which file the payload replaces: 0 camera.json, 1 colour PNG, 2 depth PNG,
//        3 frame_poses.json (implies the sequence layout)
//   2    sequence layout: files 000000-color.png / 000000-depth.png, frame "000000"
//   3    also delete the next file (which + 1 mod 4), to exercise missing files
// The other files are those of a valid 8x6 frame, so each file is corrupted independently.

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>

#include <opencv2/core.hpp>

#include "fuzz_support.hpp"
#include "nudge/core/frame_io.hpp"
#include "nudge/core/json_io.hpp"

namespace nudge::fuzz {
namespace fs = std::filesystem;

namespace {

enum Part { kCamera, kColor, kDepth, kPoses, kNumParts };

std::array<std::string, kNumParts> g_default;  // the valid frame's files

RgbdFrame defaultFrame() {
  RgbdFrame f;
  f.camera.width = 8;
  f.camera.height = 6;
  f.camera.fx = f.camera.fy = 10.0;
  f.camera.cx = 3.5;
  f.camera.cy = 2.5;
  f.color = cv::Mat(6, 8, CV_8UC3);
  f.depth_m = cv::Mat(6, 8, CV_32FC1);
  for (int v = 0; v < 6; ++v) {
    for (int u = 0; u < 8; ++u) {
      f.color.at<cv::Vec3b>(v, u) = cv::Vec3b(static_cast<uchar>(30 * u), static_cast<uchar>(40 * v), 128);
      f.depth_m.at<float>(v, u) = (u + v) % 5 == 0 ? 0.0f : 0.5f + 0.01f * static_cast<float>(u + 8 * v);
    }
  }
  f.X_WC.translation() << 0.1, -0.2, 1.0;
  return f;
}

std::string fileName(Part p, bool sequence) {
  const std::string prefix = sequence ? "000000-" : "";
  switch (p) {
    case kCamera:
      return "camera.json";
    case kColor:
      return prefix + "color.png";
    case kDepth:
      return prefix + "depth.png";
    case kPoses:
      return "frame_poses.json";
    default:
      return "?";
  }
}

}  // namespace

void setUp() {
  const fs::path dir = freshDir("default");
  saveFrame(defaultFrame(), dir);
  g_default[kCamera] = readFile(dir / "camera.json");
  g_default[kColor] = readFile(dir / "color.png");
  g_default[kDepth] = readFile(dir / "depth.png");
  Json poses = {{"frames", Json::array({{{"frame", "000000"},
                                         {"T_cam0_from_cam",
                                          {1, 0, 0, 0.01, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}}}})}};
  g_default[kPoses] = poses.dump();
}

std::vector<Seed> seeds() {
  setUp();
  std::vector<Seed> out;
  const auto add = [&](std::uint8_t selector, Part p, const std::string& name) {
    out.emplace_back(name, std::string(1, static_cast<char>(selector)) + g_default[p]);
  };
  add(0x00, kCamera, "camera");
  add(0x01, kColor, "color");
  add(0x02, kDepth, "depth");
  add(0x07, kPoses, "sequence-poses");
  add(0x05, kColor, "sequence-color");
  add(0x08, kCamera, "camera-color-missing");
  return out;
}

}  // namespace nudge::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace nudge::fuzz;
  namespace fs = std::filesystem;
  if (size < 1) return 0;
  const auto which = static_cast<Part>(data[0] & 3u);
  const bool sequence = (data[0] & 4u) != 0 || which == kPoses;
  const bool delete_next = (data[0] & 8u) != 0;
  const std::string_view payload(reinterpret_cast<const char*>(data) + 1, size - 1);

  const fs::path dir = freshDir("frame");
  for (int p = 0; p < kNumParts; ++p) {
    const auto part = static_cast<Part>(p);
    if (part == kPoses && !sequence) continue;
    if (delete_next && p == (which + 1) % kNumParts) continue;
    writeFile(dir / fileName(part, sequence), part == which ? payload : g_default[p]);
  }
  const std::string name = sequence ? "000000" : "";
  expectLoadOrError("listFrames", [&] { (void)nudge::listFrames(dir); });
  expectLoadOrError("loadFrame", [&] {
    const nudge::RgbdFrame frame = nudge::loadFrame(dir, name);
    // A frame that loads must satisfy its own invariant: later stages rely on it.
    if (const std::string e = frame.validate(); !e.empty()) {
      finding("loadFrame", "loaded a frame that fails RgbdFrame::validate(): " + e);
    }
    if (!frame.X_WC.matrix().allFinite()) finding("loadFrame", "loaded a non-finite X_WC");
  });
  return 0;
}
