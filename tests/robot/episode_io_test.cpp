// robot/episode_io's readers: a recording written by writeRecordedPush/writeRecordedInitial reads
// back as the pushes and frames that were written (frames bit-exact: whole-millimetre depth);
// push.json's optional fields take their documented defaults; every malformed field is a
// nudge::Error whose one line names the file; the episode summaries `nudge complete` reads.

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <string>

#include "nudge/core/check.hpp"
#include "nudge/core/frame_io.hpp"
#include "nudge/robot/episode_io.hpp"
#include "support/temp_dir.hpp"

namespace nudge::robot {
namespace {
namespace fs = std::filesystem;

/// A 16x12 frame whose pixels depend on `seed`, depth in whole millimetres.
RgbdFrame frame(int seed) {
  RgbdFrame f;
  f.camera.width = 16;
  f.camera.height = 12;
  f.camera.fx = f.camera.fy = 20.0;
  f.camera.cx = 7.5;
  f.camera.cy = 5.5;
  f.color = cv::Mat(12, 16, CV_8UC3);
  f.depth_m = cv::Mat(12, 16, CV_32FC1);
  for (int v = 0; v < 12; ++v)
    for (int u = 0; u < 16; ++u) {
      f.color.at<cv::Vec3b>(v, u) = cv::Vec3b(static_cast<uchar>(10 * u + seed),
                                              static_cast<uchar>(20 * v), 77);
      f.depth_m.at<float>(v, u) = static_cast<float>(700 + u + v + seed) * 0.001f;
    }
  f.X_WC.translation() << 0.1, -0.2, 0.9;
  return f;
}

void write(const fs::path& file, const std::string& text) { std::ofstream(file) << text; }

/// The message of the nudge::Error `f` throws ("" if none).
template <typename F>
std::string errorOf(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

void expectSameFrame(const RgbdFrame& a, const RgbdFrame& b) {
  EXPECT_EQ(cv::norm(a.color, b.color, cv::NORM_INF), 0.0);
  EXPECT_LT(cv::norm(a.depth_m, b.depth_m, cv::NORM_INF), 1e-6);
  EXPECT_TRUE(a.X_WC.isApprox(b.X_WC, 1e-15));
}

TEST(EpisodeIo, ARecordingReadsBackAsWritten) {
  const nudge::test::TempDir scratch_dir("episode-io-roundtrip");
  const fs::path& dir = scratch_dir.path();
  writeRecordedInitial(dir, frame(0));
  for (int k = 0; k < 2; ++k) {
    PushRecord r;
    r.index = k;
    r.target = "tracked " + std::to_string(4 + k);
    r.plan.valid = true;
    r.plan.hypothesis_id = 4 + k;
    r.plan.start_W = Eigen::Vector3d(0.3, -0.2, 0.78);
    r.plan.end_W = Eigen::Vector3d(0.3 + 0.22 * 0.6, -0.2 + 0.22 * 0.8, 0.78);
    r.plan.direction_W = Eigen::Vector3d(0.6, 0.8, 0.0);
    r.execution.outcome = k == 0 ? PushExecutionResult::Outcome::kPushed
                                 : PushExecutionResult::Outcome::kSlid;
    r.execution.message = "test";
    r.new_hypotheses_before = k == 1;
    for (int f = 0; f < 3; ++f) r.background.push_back(frame(10 * k + f));
    r.after = frame(10 * k + 9);
    writeRecordedPush(dir, r);
  }
  const Recording rec = readRecording(dir, 2);
  EXPECT_EQ(rec.width, 16);
  EXPECT_EQ(rec.height, 12);
  ASSERT_EQ(rec.pushes.size(), 2u);
  ASSERT_EQ(rec.frames.size(), 2u);
  for (int k = 0; k < 2; ++k) {
    SCOPED_TRACE(k);
    const ExecutedPush& e = rec.pushes[static_cast<std::size_t>(k)];
    EXPECT_EQ(e.target, "tracked " + std::to_string(4 + k));
    EXPECT_EQ(e.plan.hypothesis_id, 4 + k);
    EXPECT_TRUE(e.plan.valid);
    EXPECT_EQ(e.plan.direction_W, Eigen::Vector3d(0.6, 0.8, 0.0));  // bit-exact
    EXPECT_EQ(e.plan.start_W, Eigen::Vector3d(0.3, -0.2, 0.78));
    EXPECT_EQ(e.execution.outcome, k == 0 ? PushExecutionResult::Outcome::kPushed
                                          : PushExecutionResult::Outcome::kSlid);
    EXPECT_EQ(e.new_hypotheses_before, k == 1);
    EXPECT_EQ(e.num_background_frames, 3);
    EXPECT_EQ(rec.frames[static_cast<std::size_t>(k)].size(), 4u);
    for (int f = 0; f < 3; ++f) expectSameFrame(loadRecordedFrame(rec, k, f), frame(10 * k + f));
    expectSameFrame(loadRecordedFrame(rec, k, 3), frame(10 * k + 9));
  }
  expectSameFrame(loadRecordedFrame(rec, -1, 0), frame(0));
  EXPECT_NE(errorOf([&] { (void)loadRecordedFrame(rec, 2, 0); }), "");
  EXPECT_NE(errorOf([&] { (void)loadRecordedFrame(rec, 0, 4); }), "");
  // More frames required before each push than recorded: the first missing one is named.
  EXPECT_NE(errorOf([&] { (void)readRecording(dir, 5); }).find("push-1/before-4"),
            std::string::npos);
  // Without its background frames a push cannot be recorded.
  PushRecord empty;
  empty.after = frame(1);
  EXPECT_NE(errorOf([&] { writeRecordedPush(dir, empty); }).find("background"), std::string::npos);
}

TEST(EpisodeIo, RecordedPushDefaultsAndDerivedDirection) {
  const nudge::test::TempDir scratch_dir("episode-io-push");
  const fs::path& dir = scratch_dir.path();
  const fs::path file = dir / "push.json";
  write(file, R"({"start_W": [0.1, 0.2, 0.05], "end_W": [0.1, 0.5, 0.08]})");
  const ExecutedPush e = readRecordedPush(file, 1);
  EXPECT_TRUE(e.plan.valid);
  EXPECT_EQ(e.plan.hypothesis_id, -1);
  EXPECT_EQ(e.target, "recorded");
  EXPECT_FALSE(e.new_hypotheses_before);
  EXPECT_EQ(e.execution.outcome, PushExecutionResult::Outcome::kPushed);
  // end - start made horizontal and unit.
  EXPECT_TRUE(e.plan.direction_W.isApprox(Eigen::Vector3d(0, 1, 0), 1e-12));
  // A vertical push has no horizontal direction: unknown (zero).
  write(file, R"({"start_W": [0.1, 0.2, 0.05], "end_W": [0.1, 0.2, 0.01]})");
  EXPECT_EQ(readRecordedPush(file).plan.direction_W, Eigen::Vector3d::Zero());
  // A given direction a little off unit length is normalised; zero means unknown.
  write(file, R"({"start_W": [0, 0, 0], "end_W": [1, 0, 0], "direction_W": [0, 1.0005, 0]})");
  EXPECT_NEAR(readRecordedPush(file).plan.direction_W.norm(), 1.0, 1e-12);
  write(file, R"({"start_W": [0, 0, 0], "end_W": [1, 0, 0], "direction_W": [0, 0, 0]})");
  EXPECT_EQ(readRecordedPush(file).plan.direction_W, Eigen::Vector3d::Zero());
}

TEST(EpisodeIo, MalformedRecordedPushesNameTheFileAndField) {
  const nudge::test::TempDir scratch_dir("episode-io-bad");
  const fs::path& dir = scratch_dir.path();
  const fs::path file = dir / "push.json";
  struct Case {
    const char* json;
    const char* field;
  };
  const Case cases[] = {
      {R"([1, 2])", "expected a JSON object"},
      {R"({"end_W": [0, 0, 0]})", "'start_W'"},
      {R"({"start_W": [0, 0], "end_W": [0, 0, 0]})", "'start_W'"},
      {R"({"start_W": [0, 0, "a"], "end_W": [0, 0, 0]})", "'start_W'"},
      {R"({"start_W": [0, 0, 0], "end_W": {"x": 1}})", "'end_W'"},
      {R"({"start_W": [0, 0, 0], "end_W": [1, 0, 0], "direction_W": [0.5, 0, 0]})",
       "'direction_W'"},
      {R"({"start_W": [0, 0, 0], "end_W": [1, 0, 0], "direction_W": [0, 0, 1]})",
       "'direction_W'"},
      {R"({"start_W": [0, 0, 0], "end_W": [1, 0, 0], "hypothesis_id": 1.5})", "'hypothesis_id'"},
      {R"({"start_W": [0, 0, 0], "end_W": [1, 0, 0], "hypothesis_id": -7})", "'hypothesis_id'"},
      {R"({"start_W": [0, 0, 0], "end_W": [1, 0, 0], "target": 3})", "'target'"},
      {R"({"start_W": [0, 0, 0], "end_W": [1, 0, 0], "outcome": "flew"})", "'outcome'"},
      {R"({"start_W": [0, 0, 0], "end_W": [1, 0, 0], "new_hypotheses_before": "yes"})",
       "'new_hypotheses_before'"},
      {R"({"start_W": [0, 0, 0], "end_W": [1, 0, 0], "push": 2})", "'push'"},
      {R"({"start_W": [0, 0, 0], )", "invalid JSON"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.json);
    write(file, c.json);
    const std::string e = errorOf([&] { (void)readRecordedPush(file, 1); });
    EXPECT_EQ(e.find(file.string()), 0u) << e;
    EXPECT_NE(e.find(c.field), std::string::npos) << e;
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  }
  fs::remove(file);
  EXPECT_NE(errorOf([&] { (void)readRecordedPush(file); }).find("not found"), std::string::npos);
}

TEST(EpisodeIo, EpisodeSummariesForLaterStages) {
  const nudge::test::TempDir scratch_dir("episode-io-summary");
  const fs::path& dir = scratch_dir.path();
  const fs::path seg = dir / "segmentation.json", push = dir / "push.json";
  const std::string pose = "[1, 0, 0, 0.25, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]";
  write(seg, R"({"segmented": true, "pushes": [{}, {}], "segmentation": {"id": 7, "X_now_first": )" +
                 pose + "}}");
  const EpisodeSummary s = readEpisodeSummary(seg);
  EXPECT_TRUE(s.segmented);
  EXPECT_EQ(s.segmentation_id, 7);
  EXPECT_EQ(s.num_pushes, 2);
  EXPECT_DOUBLE_EQ(s.X_now_first.translation().x(), 0.25);
  write(seg, R"({"segmented": false})");
  EXPECT_FALSE(readEpisodeSummary(seg).segmented);
  for (const std::string& bad :
       {std::string(R"({"segmented": 1})"), std::string(R"({"segmented": true, "pushes": []})"),
        std::string(R"({"segmented": true, "pushes": [{}], "segmentation": {"id": 7}})"),
        std::string(
            R"({"segmented": true, "pushes": [{}], "segmentation": {"id": 7, "X_now_first": [1, 2]}})")}) {
    SCOPED_TRACE(bad);
    write(seg, bad);
    EXPECT_EQ(errorOf([&] { (void)readEpisodeSummary(seg); }).find(seg.string()), 0u);
  }

  write(push, R"({"selected_id": 7, "hypotheses": [{"id": 3, "X_now_first": )" + pose +
                  R"(}, {"id": 7, "X_now_first": )" + pose + "}]}");
  const PushSummary p = readPushSummary(push);
  EXPECT_EQ(p.selected_id, 7);
  ASSERT_NE(p.motionOf(7), nullptr);
  EXPECT_DOUBLE_EQ(p.motionOf(7)->translation().x(), 0.25);
  EXPECT_EQ(p.motionOf(8), nullptr);
  // A rotation block that is not a rotation is named too.
  for (const std::string& bad :
       {std::string(R"({"hypotheses": []})"), std::string(R"({"selected_id": 7})"),
        std::string(R"({"selected_id": 7, "hypotheses": [{"id": 7}]})"),
        std::string(R"({"selected_id": 7, "hypotheses": [{"id": 7, "X_now_first": )") +
            "[2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}]}"}) {
    SCOPED_TRACE(bad);
    write(push, bad);
    EXPECT_EQ(errorOf([&] { (void)readPushSummary(push); }).find(push.string()), 0u);
  }
}

}  // namespace
}  // namespace nudge::robot
