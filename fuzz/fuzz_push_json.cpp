// Fuzzes the readers of robot/episode_io: a recording (readRecording, readRecordedPush,
// loadRecordedFrame: push.json of the push executed, the frames' camera.json) and an episode
// directory's segmentation.json and push-K/push.json (readEpisodeSummary, readPushSummary, which
// `nudge complete` reads).
//
// Input: one selector byte, then the payload. Selector bits:
//   0-1  which file the payload replaces: 0 the recording's push-1/push.json, 1 the recording's
//        push-1/after/camera.json, 2 the episode's segmentation.json, 3 the episode's
//        push-1/push.json
//   2    also delete the recording's push-1/before-2/ (a missing frame)
//   3    also create push-3/ of the recording (a gap in the push numbers)
// The other files are those of a valid recording of one push with two 8x6 frames before it, and
// of a valid episode summary.
//
// episode_io.cpp also holds the episode writers, which call two functions of the perception
// layer that no reader calls (interactive_segmenter.cpp, with its ICP, clustering and change
// detection); they are defined below as traps, so that the fuzz build compiles no perception
// code. A reader that starts to call one is a finding.

#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "fuzz_support.hpp"
#include "nudge/core/frame_io.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/robot/episode_io.hpp"

namespace nudge {

const char* toString(HypothesisUpdate::Status) {
  fuzz::finding("episode_io", "a reader called toString(HypothesisUpdate::Status)");
}

PointCloud TrackedHypothesis::confirmed() const {
  fuzz::finding("episode_io", "a reader called TrackedHypothesis::confirmed()");
}

}  // namespace nudge

namespace nudge::fuzz {
namespace fs = std::filesystem;

namespace {

enum Part { kRecordedPush, kAfterCamera, kSegmentation, kEpisodePush, kNumParts };

constexpr std::array<const char*, 3> kFrameFiles = {"color.png", "depth.png", "camera.json"};
std::array<std::string, kNumParts> g_default;  // the valid files
std::array<std::string, 3> g_frame;            // a valid 8x6 frame's files (kFrameFiles)

RgbdFrame defaultFrame() {
  RgbdFrame f;
  f.camera.width = 8;
  f.camera.height = 6;
  f.camera.fx = f.camera.fy = 10.0;
  f.camera.cx = 3.5;
  f.camera.cy = 2.5;
  f.color = cv::Mat(6, 8, CV_8UC3, cv::Scalar(20, 120, 220));
  f.depth_m = cv::Mat(6, 8, CV_32FC1, cv::Scalar(0.7));
  f.X_WC.translation() << 0.1, -0.2, 1.0;
  return f;
}

/// Writes the valid frame into `to` (from memory: std::filesystem::copy_file fails with EINTR
/// when libFuzzer's timer signal interrupts its sendfile).
void writeFrame(const fs::path& to) {
  fs::create_directories(to);
  for (std::size_t i = 0; i < kFrameFiles.size(); ++i) writeFile(to / kFrameFiles[i], g_frame[i]);
}

}  // namespace

void setUp() {
  const fs::path frame_dir = freshDir("frame");
  saveFrame(defaultFrame(), frame_dir);
  for (std::size_t i = 0; i < kFrameFiles.size(); ++i)
    g_frame[i] = readFile(frame_dir / kFrameFiles[i]);
  g_default[kRecordedPush] = Json{{"push", 1},
                                  {"target", "initial 3"},
                                  {"hypothesis_id", 3},
                                  {"start_W", {0.30, -0.20, 0.78}},
                                  {"end_W", {0.45, -0.05, 0.78}},
                                  {"direction_W", {0.7071067811865476, 0.7071067811865476, 0.0}},
                                  {"new_hypotheses_before", false},
                                  {"outcome", "pushed"},
                                  {"message", "pushed 150 mm"}}
                                 .dump(2);
  g_default[kAfterCamera] = g_frame[2];
  const Json pose = {1, 0, 0, 0.01, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  g_default[kSegmentation] =
      Json{{"pushes", Json::array({{{"push", 1}, {"selected_id", 4}}})},
           {"restarts", 0},
           {"segmented", true},
           {"segmentation", {{"id", 4}, {"confirmed", 10}, {"X_now_first", pose}}}}
          .dump(2);
  g_default[kEpisodePush] =
      Json{{"push", 1},
           {"selected_id", 4},
           {"hypotheses", Json::array({{{"id", 4}, {"X_now_first", pose}},
                                       {{"id", 7}, {"X_now_first", pose}}})}}
          .dump(2);
}

std::vector<Seed> seeds() {
  setUp();
  std::vector<Seed> out;
  const auto add = [&](std::uint8_t selector, Part p, const std::string& name) {
    out.emplace_back(name, std::string(1, static_cast<char>(selector)) + g_default[p]);
  };
  add(0x00, kRecordedPush, "recorded-push");
  add(0x01, kAfterCamera, "after-camera");
  add(0x02, kSegmentation, "segmentation");
  add(0x03, kEpisodePush, "episode-push");
  add(0x04, kRecordedPush, "recorded-push-frame-missing");
  add(0x08, kRecordedPush, "recorded-push-gap");
  out.emplace_back("recorded-push-minimal",
                   std::string(1, '\0') + R"({"start_W": [0.3, -0.2, 0.78], "end_W": [0.3, 0.0, 0.78]})");
  return out;
}

}  // namespace nudge::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace nudge::fuzz;
  namespace fs = std::filesystem;
  using nudge::robot::ExecutedPush;
  if (size < 1) return 0;
  const auto which = static_cast<Part>(data[0] & 3u);
  const bool delete_frame = (data[0] & 4u) != 0;
  const bool gap = (data[0] & 8u) != 0;
  const std::string_view payload(reinterpret_cast<const char*>(data) + 1, size - 1);
  const auto content = [&](Part p) -> std::string_view {
    return p == which ? payload : std::string_view(g_default[p]);
  };

  if (which == kSegmentation) {
    const fs::path dir = freshDir("episode");
    writeFile(dir / "segmentation.json", content(kSegmentation));
    expectLoadOrError("readEpisodeSummary", [&] {
      const auto s = nudge::robot::readEpisodeSummary(dir / "segmentation.json");
      if (s.segmented && (s.num_pushes < 1 || !s.X_now_first.matrix().allFinite()))
        finding("readEpisodeSummary", "accepted a segmentation without pushes or a finite pose");
    });
    return 0;
  }
  if (which == kEpisodePush) {
    const fs::path dir = freshDir("episode");
    writeFile(dir / "push.json", content(kEpisodePush));
    expectLoadOrError("readPushSummary", [&] {
      const auto s = nudge::robot::readPushSummary(dir / "push.json");
      for (const auto& [id, X] : s.X_now_first)
        if (!X.matrix().allFinite()) finding("readPushSummary", "accepted a non-finite pose");
      (void)s.motionOf(s.selected_id);
    });
    return 0;
  }

  // A recording: initial/, push-1/{before-1, before-2, after}/, push-1/push.json.
  const fs::path dir = freshDir("recording");
  writeFrame(dir / "initial");
  const fs::path push1 = dir / "push-1";
  writeFrame(push1 / "before-1");
  if (!delete_frame) writeFrame(push1 / "before-2");
  writeFrame(push1 / "after");
  writeFile(push1 / "after" / "camera.json", content(kAfterCamera));
  writeFile(push1 / "push.json", content(kRecordedPush));
  if (gap) fs::create_directories(dir / "push-3");

  expectLoadOrError("readRecordedPush", [&] {
    const ExecutedPush e = nudge::robot::readRecordedPush(push1 / "push.json", 1);
    const double n = e.plan.direction_W.norm();
    if (!(n == 0.0 || std::abs(n - 1.0) < 1e-9))
      finding("readRecordedPush", "accepted a direction_W of norm " + std::to_string(n));
    if (!e.plan.start_W.allFinite() || !e.plan.end_W.allFinite())
      finding("readRecordedPush", "accepted non-finite push points");
  });
  expectLoadOrError("readRecording", [&] {
    const nudge::robot::Recording r = nudge::robot::readRecording(dir, 2);
    if (r.pushes.empty() || r.frames.size() != r.pushes.size())
      finding("readRecording", "accepted a recording without pushes");
    for (int p = -1; p < static_cast<int>(r.pushes.size()); ++p) {
      const int frames = p < 0 ? 1 : r.pushes[static_cast<std::size_t>(p)].num_background_frames + 1;
      for (int i = 0; i < frames; ++i) {
        const nudge::RgbdFrame f = nudge::robot::loadRecordedFrame(r, p, i);
        if (const std::string e = f.validate(); !e.empty())
          finding("loadRecordedFrame", "loaded a frame that fails RgbdFrame::validate(): " + e);
        if (f.camera.width != r.width || f.camera.height != r.height || !f.pose_known)
          finding("loadRecordedFrame", "loaded a frame of another size or without a pose");
      }
    }
  });
  return 0;
}
