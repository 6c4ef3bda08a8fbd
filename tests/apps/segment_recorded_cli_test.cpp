// `nudge segment --record` and `nudge segment-recorded` through the binary, on the built-in
// procedural objects: a recording of a live simulated episode, analysed offline, gives the live
// episode's segmentation (the same hypothesis selected after each push, the same confirmed
// points, the same motions: frames round-trip exactly through the frame files, whose depth is
// whole millimetres like the simulated sensor's, so only a change there would open a gap); and a
// broken recording -- push.json missing or not JSON, a frame missing or of another size, no push
// at all -- exits 1 with one `error:` line naming the file and writes no segmentation.json.
//
// Run time: the live episode of 2 pushes takes ~9 s, its offline analysis ~4 s; each broken
// recording fails before any analysis (readRecording checks the whole recording first) except
// the image of another size, which fails when its frame is loaded.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Core>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "nudge/geometry/point_cloud_io.hpp"
#include "support/temp_dir.hpp"

namespace {
namespace fs = std::filesystem;
using nlohmann::json;

struct CliResult {
  int code = -1;
  std::string out, err;
  double seconds = 0.0;
};

std::string readFile(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::ostringstream text;
  if (in) text << in.rdbuf();
  return text.str();
}

std::vector<std::string> lines(const std::string& s) {
  std::vector<std::string> v;
  std::istringstream in(s);
  for (std::string l; std::getline(in, l);) v.push_back(l);
  return v;
}

/// `nudge <args>`; stdout and stderr kept apart through files in `scratch`.
CliResult nudge(const std::string& args, const fs::path& scratch) {
  const fs::path out = scratch / "stdout.txt", err = scratch / "stderr.txt";
  const std::string cmd =
      std::string(NUDGE_CLI) + " " + args + " >" + out.string() + " 2>" + err.string();
  const auto t0 = std::chrono::steady_clock::now();
  const int status = std::system(cmd.c_str());
  CliResult r;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = readFile(out);
  r.err = readFile(err);
  fs::remove(out);
  fs::remove(err);
  return r;
}

json readJson(const fs::path& file) {
  std::ifstream in(file);
  if (!in) ADD_FAILURE() << file << ": cannot open";
  return json::parse(in, nullptr, /*allow_exceptions=*/false);
}

/// The CLI contract for a failure: nothing on stdout, exactly one `error:` line on stderr, the
/// last, naming `needle`.
void expectOneErrorLine(const CliResult& r, const std::string& needle) {
  EXPECT_EQ(r.out, "");
  const std::vector<std::string> err = lines(r.err);
  ASSERT_FALSE(err.empty()) << "no error line";
  int errors = 0;
  for (const std::string& l : err) errors += l.rfind("error: ", 0) == 0;
  EXPECT_EQ(errors, 1) << r.err;
  EXPECT_EQ(err.back().rfind("error: ", 0), 0u) << r.err;
  EXPECT_NE(err.back().find(needle), std::string::npos) << "should name " << needle << ": "
                                                         << r.err;
}

/// Translation part of a row-major 4x4 of push.json.
std::vector<double> translation(const json& X) {
  return {X.at(3).get<double>(), X.at(7).get<double>(), X.at(11).get<double>()};
}

void expectSameSegmentation(const fs::path& live, const fs::path& offline, int pushes) {
  const json a = readJson(live / "segmentation.json"), b = readJson(offline / "segmentation.json");
  ASSERT_TRUE(a.is_object() && b.is_object());
  ASSERT_EQ(b.at("pushes").size(), static_cast<std::size_t>(pushes));
  EXPECT_EQ(a.at("segmented"), b.at("segmented"));
  EXPECT_EQ(a.at("restarts"), b.at("restarts"));
  ASSERT_TRUE(a.at("segmented").get<bool>()) << "seed 1 segments an object: " << a.dump(2);
  EXPECT_EQ(a.at("segmentation").at("id"), b.at("segmentation").at("id"));
  for (int k = 1; k <= pushes; ++k) {
    SCOPED_TRACE("push-" + std::to_string(k));
    const std::string push = "push-" + std::to_string(k);
    const json pa = readJson(live / push / "push.json"), pb = readJson(offline / push / "push.json");
    ASSERT_TRUE(pa.is_object() && pb.is_object());
    EXPECT_EQ(pa.at("target"), pb.at("target"));
    EXPECT_EQ(pa.at("scene_changed"), pb.at("scene_changed"));
    EXPECT_EQ(pa.at("restarted"), pb.at("restarted"));
    EXPECT_EQ(pa.at("updates").size(), pb.at("updates").size());
    const int selected = pa.at("selected_id").get<int>();
    EXPECT_EQ(pb.at("selected_id").get<int>(), selected);
    if (selected < 0 || !pb.contains("selected")) continue;
    // Confirmed points within 1 % (today: identical), the motion within 1 mm.
    const double ca = pa.at("selected").at("confirmed").get<double>();
    const double cb = pb.at("selected").at("confirmed").get<double>();
    EXPECT_LE(std::abs(ca - cb), 0.01 * ca) << ca << " live, " << cb << " offline";
    const std::vector<double> ta = translation(pa.at("selected").at("X_new_old"));
    const std::vector<double> tb = translation(pb.at("selected").at("X_new_old"));
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(ta[i], tb[i], 0.001) << "axis " << i;
    const std::vector<double> fa = translation(pa.at("selected").at("X_now_first"));
    const std::vector<double> fb = translation(pb.at("selected").at("X_now_first"));
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(fa[i], fb[i], 0.001) << "axis " << i;
    // The confirmed points themselves, by count and centroid (within 1 mm).
    const nudge::PointCloud qa = nudge::readPointCloudPly(live / push / "confirmed.ply");
    const nudge::PointCloud qb = nudge::readPointCloudPly(offline / push / "confirmed.ply");
    ASSERT_GT(qa.size(), 0u);
    ASSERT_GT(qb.size(), 0u);
    Eigen::Vector3d ma = Eigen::Vector3d::Zero(), mb = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3f& p : qa.points_W) ma += p.cast<double>();
    for (const Eigen::Vector3f& p : qb.points_W) mb += p.cast<double>();
    ma /= static_cast<double>(qa.size());
    mb /= static_cast<double>(qb.size());
    EXPECT_LT((ma - mb).norm(), 0.001);
  }
  // The offline directory has the layout of `nudge segment` (robot/episode_io.hpp).
  for (const char* f : {"segmentation.ply", "hypotheses.png", "initial/color.png",
                        "push-1/before/depth.png", "push-1/after/camera.json",
                        "push-1/change.png", "push-1/overlay.png", "push-1/candidates.ply"})
    EXPECT_TRUE(fs::is_regular_file(offline / f)) << f;
  EXPECT_EQ(nudge::readPointCloudPly(live / "segmentation.ply").size(),
            nudge::readPointCloudPly(offline / "segmentation.ply").size());
}

TEST(SegmentRecordedCli, ARecordedLiveEpisodeAnalysedOfflineGivesTheLiveSegmentation) {
  const nudge::test::TempDir scratch_base("rec-cli-replay");
  const fs::path& base = scratch_base.path();
  const fs::path live = base / "live", rec = base / "rec", off = base / "off";
  const CliResult rl = nudge("segment --seed 1 --pushes 2 --out " + live.string() + " --record " +
                                 rec.string(),
                             base);
  ASSERT_EQ(rl.code, 0) << rl.out << rl.err;
  std::printf("nudge segment --seed 1 --pushes 2 --record: %.1f s\n", rl.seconds);

  // The recording: initial/, per push 5 frames before (§3.3.1), the frame after, push.json.
  for (const char* f : {"initial/color.png", "initial/depth.png", "initial/camera.json"})
    EXPECT_TRUE(fs::is_regular_file(rec / f)) << f;
  for (int k = 1; k <= 2; ++k) {
    const fs::path p = rec / ("push-" + std::to_string(k));
    for (const char* d : {"before-1", "before-2", "before-3", "before-4", "before-5", "after"})
      for (const char* f : {"color.png", "depth.png", "camera.json"})
        EXPECT_TRUE(fs::is_regular_file(p / d / f)) << p / d / f;
    EXPECT_FALSE(fs::exists(p / "before-6"));
    const json push = readJson(p / "push.json");
    ASSERT_TRUE(push.is_object());
    EXPECT_EQ(push.at("push").get<int>(), k);
    const json live_push = readJson(live / ("push-" + std::to_string(k)) / "push.json");
    for (const char* key : {"start_W", "end_W", "direction_W"})
      EXPECT_EQ(push.at(key), live_push.at("plan").at(key)) << key;
    EXPECT_EQ(push.at("hypothesis_id"), live_push.at("plan").at("hypothesis_id"));
    EXPECT_EQ(push.at("target"), live_push.at("target"));
    EXPECT_EQ(push.at("outcome"), live_push.at("execution").at("outcome"));
  }
  // The recording's first frame before a push is the episode's push-K/before/.
  EXPECT_EQ(readFile(rec / "push-1" / "before-1" / "depth.png"),
            readFile(live / "push-1" / "before" / "depth.png"));
  EXPECT_EQ(readFile(rec / "initial" / "color.png"), readFile(live / "initial" / "color.png"));

  const CliResult ro =
      nudge("segment-recorded --dir " + rec.string() + " --out " + off.string(), base);
  ASSERT_EQ(ro.code, 0) << ro.out << ro.err;
  std::printf("nudge segment-recorded: %.1f s\n", ro.seconds);
  const std::vector<std::string> out = lines(ro.out);
  ASSERT_EQ(out.size(), 1u) << ro.out;
  const json seg = readJson(off / "segmentation.json");
  EXPECT_EQ(out[0], "segment-recorded " + rec.string() + ": " +
                        seg.at("message").get<std::string>() + "; wrote " + off.string());
  EXPECT_EQ(seg.at("message"), readJson(live / "segmentation.json").at("message"));
  int push_lines = 0;
  for (const std::string& l : lines(ro.err))
    push_lines += l.find("segment-recorded: push ") != std::string::npos;
  EXPECT_EQ(push_lines, 2) << ro.err;
  expectSameSegmentation(live, off, 2);
  EXPECT_FALSE(fs::exists(off / "evaluation.json"));  // no ground truth offline

  // The default output folder is DIR/segmentation; the recording itself is never overwritten.
  const CliResult rd = nudge("segment-recorded --dir " + rec.string(), base);
  ASSERT_EQ(rd.code, 0) << rd.out << rd.err;
  EXPECT_EQ(readFile(rec / "segmentation" / "segmentation.ply"),
            readFile(off / "segmentation.ply"));
  const CliResult rs =
      nudge("segment-recorded --dir " + rec.string() + " --out " + rec.string(), base);
  EXPECT_EQ(rs.code, 1);
  expectOneErrorLine(rs, rec.string());
  EXPECT_FALSE(fs::exists(rec / "segmentation.json"));
  // A recording is never written over another: a stale push-K/ would be replayed with it.
  const CliResult rr = nudge("segment --seed 1 --pushes 1 --out " + (base / "again").string() +
                                 " --record " + rec.string(),
                             base);
  EXPECT_EQ(rr.code, 1);
  expectOneErrorLine(rr, rec.string() + ": a recording needs a new or empty directory");
  EXPECT_FALSE(fs::exists(base / "again" / "segmentation.json"));
  fs::remove_all(base);
}

/// A small valid recording of one push, written without the simulator: 64x48 frames of a
/// table with a box that moved 3 cm between the frames before the push and the one after.
void writeSmallRecording(const fs::path& dir) {
  const int w = 64, h = 48;
  const auto frame = [&](const fs::path& d, int box_u) {
    fs::create_directories(d);
    cv::Mat color(h, w, CV_8UC3, cv::Scalar(90, 110, 130));
    cv::Mat depth(h, w, CV_16UC1, cv::Scalar(800));
    cv::rectangle(color, cv::Rect(box_u, 18, 12, 12), cv::Scalar(20, 40, 200), cv::FILLED);
    cv::rectangle(depth, cv::Rect(box_u, 18, 12, 12), cv::Scalar(740), cv::FILLED);
    cv::imwrite((d / "color.png").string(), color);
    cv::imwrite((d / "depth.png").string(), depth);
    std::ofstream(d / "camera.json")
        << R"({"width": 64, "height": 48, "fx": 60, "fy": 60, "cx": 31.5, "cy": 23.5,
               "depth_scale_m_per_unit": 0.001,
               "X_WC": [1, 0, 0, 0, 0, -1, 0, 0, 0, 0, -1, 0.8, 0, 0, 0, 1]})";
  };
  frame(dir / "initial", 20);
  for (int f = 1; f <= 5; ++f) frame(dir / "push-1" / ("before-" + std::to_string(f)), 20);
  frame(dir / "push-1" / "after", 30);
  std::ofstream(dir / "push-1" / "push.json")
      << R"({"start_W": [-0.05, 0.0, 0.02], "end_W": [0.05, 0.0, 0.02]})";
}

TEST(SegmentRecordedCli, BrokenRecordingsAreNamedAndNothingIsWritten) {
  const nudge::test::TempDir scratch_base("rec-cli-broken");
  const fs::path& base = scratch_base.path();
  const fs::path rec = base / "rec", out = base / "out";
  struct Case {
    std::string what;
    std::function<void()> breakIt;
    std::string needle;  // in the error line
  };
  const fs::path push1 = rec / "push-1";
  const std::vector<Case> cases = {
      {"push.json missing", [&] { fs::remove(push1 / "push.json"); }, "push-1/push.json"},
      {"push.json not JSON", [&] { std::ofstream(push1 / "push.json") << R"({"start_W": [0.1,)"; },
       "push-1/push.json"},
      {"push.json without end_W",
       [&] { std::ofstream(push1 / "push.json") << R"({"start_W": [0.1, 0, 0]})"; },
       "push-1/push.json: missing field 'end_W'"},
      {"push.json with a bad direction",
       [&] {
         std::ofstream(push1 / "push.json")
             << R"({"start_W": [0, 0, 0], "end_W": [1, 0, 0], "direction_W": [2, 0, 0]})";
       },
       "direction_W"},
      {"after/ missing", [&] { fs::remove_all(push1 / "after"); }, "push-1/after"},
      {"a colour image missing", [&] { fs::remove(push1 / "before-3" / "color.png"); },
       "push-1/before-3/color.png"},
      {"too few frames before the push",
       [&] {
         for (int f = 2; f <= 5; ++f) fs::remove_all(push1 / ("before-" + std::to_string(f)));
       },
       "push-1/before-2"},
      {"camera.json of another size",
       [&] {
         std::ofstream(push1 / "after" / "camera.json")
             << R"({"width": 32, "height": 24, "fx": 30, "fy": 30, "cx": 15.5, "cy": 11.5,
                    "X_WC": [1, 0, 0, 0, 0, -1, 0, 0, 0, 0, -1, 0.8, 0, 0, 0, 1]})";
       },
       "push-1/after/camera.json"},
      {"an image of another size",
       [&] {
         // Both images, so that only camera.json (64x48) disagrees with them.
         cv::imwrite((push1 / "before-2" / "color.png").string(),
                     cv::Mat(24, 32, CV_8UC3, cv::Scalar(1, 2, 3)));
         cv::imwrite((push1 / "before-2" / "depth.png").string(),
                     cv::Mat(24, 32, CV_16UC1, cv::Scalar(800)));
       },
       "push-1/before-2/color.png"},
      {"no pushes", [&] { fs::remove_all(push1); }, "push-1"},
      {"a gap in the pushes",
       [&] { fs::create_directories(rec / "push-3"); }, "push-2"},
      {"no recording", [&] { fs::remove_all(rec); }, rec.string()},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    fs::remove_all(rec);
    fs::remove_all(out);
    writeSmallRecording(rec);
    c.breakIt();
    const CliResult r =
        nudge("segment-recorded --dir " + rec.string() + " --out " + out.string(), base);
    EXPECT_EQ(r.code, 1) << r.out << r.err;
    expectOneErrorLine(r, c.needle);
    EXPECT_FALSE(fs::exists(out / "segmentation.json"));
    EXPECT_FALSE(fs::exists(rec / "segmentation" / "segmentation.json"));
  }

  // The small recording itself is accepted and analysed (whether it segments the box or not).
  fs::remove_all(rec);
  writeSmallRecording(rec);
  const CliResult ok =
      nudge("segment-recorded --dir " + rec.string() + " --out " + out.string(), base);
  EXPECT_EQ(ok.code, 0) << ok.out << ok.err;
  EXPECT_TRUE(fs::exists(out / "segmentation.json"));

  // Usage errors exit with 2.
  const CliResult u = nudge("segment-recorded --out " + out.string(), base);
  EXPECT_EQ(u.code, 2);
  expectOneErrorLine(u, "--dir");
  fs::remove_all(base);
}

}  // namespace
