// `nudge segment` and `nudge eval segmentation` through the binary, on the built-in procedural
// objects: the episode directory of robot/episode_io.hpp is complete and self-consistent (PLY
// point counts equal the counts in push.json / segmentation.json, the confirmed points lie on the
// depth of the frame they were written for, images are 640x480), stdout holds one summary line and
// stderr one progress line per push; the same seed writes the same files; the evaluation JSON has
// the keys of eval/segmentation_eval.hpp with F1 = 2PR/(P+R) in [0, 1]; bad input exits 1 (or 2
// for usage) with one `error:` line naming the culprit and leaves no complete-looking output.
//
// Run time: an episode of 2 pushes takes ~9 s, an evaluation scene ~8 s plus ~7 s of LCCP. ctest
// runs every TEST in its own process, so a shared fixture would rerun the episode per test; the
// episode's checks therefore live in one TEST (in SCOPED_TRACE sections) that runs it twice.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "nudge/geometry/point_cloud_io.hpp"
#include "support/temp_dir.hpp"

namespace {
namespace fs = std::filesystem;
using nlohmann::json;

/// One run of the binary with stdout and stderr kept apart (support/cli_runner.hpp merges them,
/// and this test checks what goes where).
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

/// `nudge <args>`; stdout and stderr go through files in `scratch`.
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
  return json::parse(in, nullptr, /*allow_exceptions=*/false);  // discarded on a syntax error
}

/// Progress lines are "[%7.1f s] stage: message" (apps/nudge/command.cpp).
bool isProgress(const std::string& line, const std::string& stage) {
  static const std::regex kPrefix(R"(^\[ *[0-9]+\.[0-9] s\] ([a-z ]+): .*)");
  std::smatch m;
  return std::regex_match(line, m, kPrefix) && m[1] == stage;
}

/// The CLI contract for a failure: nothing on stdout; on stderr exactly one line, the last,
/// starting "error: " and naming `needle`; anything before it is progress.
void expectOneErrorLine(const CliResult& r, const std::string& stage, const std::string& needle) {
  EXPECT_EQ(r.out, "");
  const std::vector<std::string> err = lines(r.err);
  ASSERT_FALSE(err.empty()) << "no error line";
  int errors = 0;
  for (const std::string& l : err) errors += l.rfind("error: ", 0) == 0;
  EXPECT_EQ(errors, 1) << r.err;
  EXPECT_EQ(err.back().rfind("error: ", 0), 0u) << r.err;
  EXPECT_NE(err.back().find(needle), std::string::npos)
      << "should name " << needle << ": " << r.err;
  for (std::size_t i = 0; i + 1 < err.size(); ++i)
    EXPECT_TRUE(isProgress(err[i], stage)) << "not a progress line: " << err[i];
}

/// `v` with every "ms" and "seconds" key removed, at any depth (the timing fields of push.json).
json withoutTimings(json v) {
  if (v.is_object()) {
    v.erase("ms");
    v.erase("seconds");
  }
  if (v.is_structured())
    for (auto it = v.begin(); it != v.end(); ++it) *it = withoutTimings(*it);  // object or array
  return v;
}

/// An image of the frame size, of the given OpenCV type.
void expectImage(const fs::path& file, int type) {
  const cv::Mat img = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(img.empty()) << file << " does not load";
  EXPECT_EQ(img.cols, 640) << file;
  EXPECT_EQ(img.rows, 480) << file;
  EXPECT_EQ(img.type(), type) << file;
}

/// A frame directory (core/frame_io.hpp): colour, 16-bit depth, camera.json of the same size.
void expectFrameDir(const fs::path& dir) {
  expectImage(dir / "color.png", CV_8UC3);
  expectImage(dir / "depth.png", CV_16UC1);
  const json cam = readJson(dir / "camera.json");
  ASSERT_TRUE(cam.is_object()) << dir / "camera.json";
  EXPECT_EQ(cam.at("width").get<int>(), 640);
  EXPECT_EQ(cam.at("height").get<int>(), 480);
  for (const char* k : {"fx", "fy", "cx", "cy"}) EXPECT_GT(cam.at(k).get<double>(), 0.0) << k;
  EXPECT_EQ(cam.at("X_WC").size(), 16u);
}

/// Fraction of `cloud`'s points that project into the frame in `dir` onto a pixel whose depth is
/// within 1 cm of the point's: the confirmed points are written in W for the frame after the push,
/// so nearly all of them must lie on that frame's visible surface.
double fractionOnDepth(const nudge::PointCloud& cloud, const fs::path& dir) {
  const json cam = readJson(dir / "camera.json");
  const cv::Mat depth = cv::imread((dir / "depth.png").string(), cv::IMREAD_UNCHANGED);
  if (!cam.is_object() || depth.type() != CV_16UC1 || cloud.size() == 0) return 0.0;
  const double scale = cam.value("depth_scale_m_per_unit", 0.001);
  const auto m = cam.at("X_WC").get<std::vector<double>>();
  Eigen::Matrix4d X_WC;
  for (int i = 0; i < 16; ++i) X_WC(i / 4, i % 4) = m[static_cast<std::size_t>(i)];
  const Eigen::Matrix4d X_CW = X_WC.inverse();
  const double fx = cam.at("fx"), fy = cam.at("fy"), cx = cam.at("cx"), cy = cam.at("cy");
  int on = 0;
  for (const Eigen::Vector3f& p_W : cloud.points_W) {
    const Eigen::Vector4d p_C = X_CW * p_W.cast<double>().homogeneous();
    if (p_C.z() <= 0) continue;
    const int u = static_cast<int>(std::lround(fx * p_C.x() / p_C.z() + cx));
    const int v = static_cast<int>(std::lround(fy * p_C.y() / p_C.z() + cy));
    if (u < 0 || v < 0 || u >= depth.cols || v >= depth.rows) continue;
    const double d = depth.at<std::uint16_t>(v, u) * scale;
    on += d > 0 && std::abs(d - p_C.z()) < 0.01;
  }
  return static_cast<double>(on) / static_cast<double>(cloud.size());
}

/// precision, recall, f1 in [0, 1] and f1 their harmonic mean.
void expectScore(double p, double r, double f1, const std::string& what) {
  for (double x : {p, r, f1}) {
    EXPECT_GE(x, 0.0) << what;
    EXPECT_LE(x, 1.0) << what;
  }
  EXPECT_NEAR(f1, p + r > 0 ? 2 * p * r / (p + r) : 0.0, 1e-9) << what;
}

// ---------------------------------------------------------------------------------------------
// nudge segment

void expectCompleteEpisode(const fs::path& dir, int pushes) {
  SCOPED_TRACE("episode directory " + dir.string());
  const json seg = readJson(dir / "segmentation.json");
  ASSERT_TRUE(seg.is_object()) << "segmentation.json does not parse";
  for (const char* k : {"pushes", "restarts", "segmented", "message"})
    EXPECT_TRUE(seg.contains(k)) << "segmentation.json lacks " << k;
  ASSERT_EQ(seg.at("pushes").size(), static_cast<std::size_t>(pushes));
  EXPECT_GE(seg.at("restarts").get<int>(), 0);
  expectFrameDir(dir / "initial");
  expectImage(dir / "hypotheses.png", CV_8UC3);

  for (int k = 1; k <= pushes; ++k) {
    SCOPED_TRACE("push-" + std::to_string(k));
    const fs::path p = dir / ("push-" + std::to_string(k));
    expectFrameDir(p / "before");
    expectFrameDir(p / "after");
    expectImage(p / "change.png", CV_8UC3);
    expectImage(p / "overlay.png", CV_8UC3);
    const json push = readJson(p / "push.json");
    ASSERT_TRUE(push.is_object()) << "push.json does not parse";
    for (const char* key :
         {"push", "target", "plan", "execution", "updates", "hypotheses", "selected_id", "ms"})
      EXPECT_TRUE(push.contains(key)) << "push.json lacks " << key;
    EXPECT_EQ(push.at("push").get<int>(), k);
    EXPECT_EQ(seg.at("pushes")[k - 1].at("selected_id"), push.at("selected_id"));
    EXPECT_GT(push.at("ms").at("total").get<double>(), 0.0);

    // The PLY files hold the selected hypothesis's confirmed points and candidates.
    const nudge::PointCloud confirmed = nudge::readPointCloudPly(p / "confirmed.ply");
    const nudge::PointCloud candidates = nudge::readPointCloudPly(p / "candidates.ply");
    const int selected = push.at("selected_id").get<int>();
    if (selected >= 0) {
      ASSERT_TRUE(push.contains("selected"));
      EXPECT_EQ(push.at("selected").at("id").get<int>(), selected);
      EXPECT_EQ(confirmed.size(), push.at("selected").at("confirmed").get<std::size_t>());
      EXPECT_EQ(candidates.size(), push.at("selected").at("candidates").get<std::size_t>());
      EXPECT_GT(confirmed.size(), 0u);
      EXPECT_GT(fractionOnDepth(confirmed, p / "after"), 0.9);
    } else {
      EXPECT_EQ(confirmed.size(), 0u);
      EXPECT_EQ(candidates.size(), 0u);
    }
  }

  // segmentation.ply is the last push's selection.
  const nudge::PointCloud final_cloud = nudge::readPointCloudPly(dir / "segmentation.ply");
  if (seg.at("segmented").get<bool>()) {
    EXPECT_EQ(final_cloud.size(), seg.at("segmentation").at("confirmed").get<std::size_t>());
    EXPECT_EQ(seg.at("segmentation").at("id"), seg.at("pushes").back().at("selected_id"));
    EXPECT_EQ(readFile(dir / "segmentation.ply"),
              readFile(dir / ("push-" + std::to_string(pushes)) / "confirmed.ply"));
  } else {
    EXPECT_EQ(final_cloud.size(), 0u);
  }
}

void expectEvaluation(const fs::path& dir, int pushes) {
  SCOPED_TRACE("evaluation.json");
  const json ev = readJson(dir / "evaluation.json");
  ASSERT_TRUE(ev.is_object()) << "evaluation.json does not parse";
  ASSERT_EQ(ev.at("pushes").size(), static_cast<std::size_t>(pushes));
  int found = 0;
  for (int k = 1; k <= pushes; ++k) {
    const json& e = ev.at("pushes")[k - 1];
    const json push = readJson(dir / ("push-" + std::to_string(k)) / "push.json");
    EXPECT_EQ(e.at("push").get<int>(), k);
    const std::size_t confirmed = push.at("selected_id").get<int>() >= 0
                                      ? push.at("selected").at("confirmed").get<std::size_t>()
                                      : 0u;
    EXPECT_EQ(e.at("confirmed_points").get<std::size_t>(), confirmed);
    if (e.at("object_instance").get<int>() > 0) {
      ++found;
      EXPECT_TRUE(e.contains("object"));
      expectScore(e.at("precision"), e.at("recall"), e.at("f1"), "push " + std::to_string(k));
    } else {
      EXPECT_FALSE(e.contains("f1"));
    }
  }
  // Seed 1 of the procedural heap: the episode segments an object (it is not a static scene).
  EXPECT_GT(found, 0) << ev.dump(2);
}

void expectSegmentOutput(const CliResult& r, const fs::path& dir, int pushes) {
  SCOPED_TRACE("stdout/stderr");
  const std::vector<std::string> out = lines(r.out);
  ASSERT_EQ(out.size(), 1u) << r.out;
  const json seg = readJson(dir / "segmentation.json");
  EXPECT_EQ(out[0],
            "segment seed 1: " + seg.at("message").get<std::string>() + "; wrote " + dir.string());
  int push_lines = 0;
  for (const std::string& l : lines(r.err)) {
    EXPECT_TRUE(isProgress(l, "segment")) << "not a progress line: " << l;
    const std::string want =
        "segment: push " + std::to_string(push_lines + 1) + " of " + std::to_string(pushes) + " ";
    push_lines += l.find(want) != std::string::npos;
  }
  EXPECT_EQ(push_lines, pushes) << r.err;
}

TEST(SegmentCli, WritesAConsistentEpisodeAndTheSameOneForTheSameSeed) {
  const nudge::test::TempDir scratch_base("seg-cli-episode");
  const fs::path& base = scratch_base.path();
  const fs::path a = base / "a", b = base / "b";
  const CliResult ra = nudge("segment --seed 1 --pushes 2 --out " + a.string(), base);
  ASSERT_EQ(ra.code, 0) << ra.out << ra.err;
  std::printf("nudge segment --seed 1 --pushes 2: %.1f s\n", ra.seconds);
  expectSegmentOutput(ra, a, 2);
  expectCompleteEpisode(a, 2);
  expectEvaluation(a, 2);

  // Determinism: the same seed writes the same files; push.json differs only in its timings.
  const CliResult rb = nudge("segment --seed 1 --pushes 2 --out " + b.string(), base);
  ASSERT_EQ(rb.code, 0) << rb.out << rb.err;
  int compared = 0;
  for (const auto& entry : fs::recursive_directory_iterator(a)) {
    if (!entry.is_regular_file()) continue;
    const fs::path rel = fs::relative(entry.path(), a);
    ASSERT_TRUE(fs::exists(b / rel)) << rel;
    ++compared;
    if (rel.filename() == "push.json") {
      EXPECT_EQ(withoutTimings(readJson(a / rel)).dump(2),
                withoutTimings(readJson(b / rel)).dump(2))
          << rel;
    } else {
      EXPECT_TRUE(readFile(a / rel) == readFile(b / rel)) << rel << " differs between two runs";
    }
  }
  EXPECT_GE(compared, 29);  // 4 top-level files + initial/ (3) + 2 x (before 3, after 3, 5 files)
}

// ---------------------------------------------------------------------------------------------
// nudge eval segmentation

/// The JSON of writeSegmentationEvalJson for 1 scene of seed 1 and `pushes` pushes.
void expectEvalJson(const json& j, int pushes, bool lccp) {
  for (const char* k : {"pushes", "lccp", "threshold", "scenes", "per_scene"})
    ASSERT_TRUE(j.contains(k)) << "lacks " << k;
  EXPECT_EQ(j.at("scenes").get<int>(), 1);
  const double threshold = j.at("threshold");
  EXPECT_GT(threshold, 0.0);
  EXPECT_LT(threshold, 1.0);
  ASSERT_EQ(j.at("per_scene").size(), 1u);
  const json& scene = j.at("per_scene")[0];
  EXPECT_EQ(scene.at("seed").get<int>(), 1);
  ASSERT_EQ(scene.at("f1").size(), static_cast<std::size_t>(pushes));
  ASSERT_EQ(j.at("pushes").size(), static_cast<std::size_t>(pushes));
  for (int k = 0; k < pushes; ++k) {
    SCOPED_TRACE("k = " + std::to_string(k + 1));
    const json& p = j.at("pushes")[static_cast<std::size_t>(k)];
    for (const char* key : {"k", "f1_mean", "f1_std", "precision_mean", "recall_mean"})
      ASSERT_TRUE(p.contains(key)) << "pushes[] lacks " << key;
    EXPECT_EQ(p.at("k").get<int>(), k + 1);
    // One scene: the mean is that scene's score at the chosen threshold, the spread zero.
    const auto i = static_cast<std::size_t>(k);
    const double f1 = scene.at("f1")[i], prec = scene.at("precision")[i],
                 rec = scene.at("recall")[i];
    expectScore(prec, rec, f1, "per_scene[0]");
    EXPECT_DOUBLE_EQ(p.at("f1_mean").get<double>(), f1);
    EXPECT_DOUBLE_EQ(p.at("precision_mean").get<double>(), prec);
    EXPECT_DOUBLE_EQ(p.at("recall_mean").get<double>(), rec);
    EXPECT_EQ(p.at("f1_std").get<double>(), 0.0);
    EXPECT_GE(p.at("f1_mean_at_best").get<double>(), p.at("f1_mean").get<double>());
  }
  for (const auto& row : j.at("sweep").at("f1_mean"))
    for (const auto& f : row) {
      EXPECT_GE(f.get<double>(), 0.0);
      EXPECT_LE(f.get<double>(), 1.0);
    }
  if (!lccp) {
    EXPECT_TRUE(j.at("lccp").is_null()) << j.at("lccp");
    EXPECT_FALSE(scene.contains("lccp"));
    return;
  }
  const json& l = j.at("lccp");
  ASSERT_TRUE(l.is_object()) << l;
  for (const char* key : {"f1_mean", "f1_std"})
    ASSERT_TRUE(l.contains(key)) << "lccp lacks " << key;
  expectScore(l.at("precision_mean"), l.at("recall_mean"), l.at("f1_mean"), "lccp");
  EXPECT_EQ(l.at("f1_std").get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(l.at("f1_mean").get<double>(), scene.at("lccp").at("f1").get<double>());
}

TEST(EvalSegmentationCli, WritesTheFiguresWithAndWithoutLccp) {
  const nudge::test::TempDir scratch_base("seg-cli-eval");
  const fs::path& base = scratch_base.path();
  const std::string args = "eval segmentation --scenes 1 --seed 1 --pushes 2 --count 4 --json ";
  const CliResult r = nudge(args + (base / "seg.json").string(), base);
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  std::printf("nudge eval segmentation (1 scene, 2 pushes, LCCP): %.1f s\n", r.seconds);
  const std::vector<std::string> out = lines(r.out);
  ASSERT_EQ(out.size(), 1u) << r.out;
  EXPECT_EQ(out[0].rfind("F1 after k pushes", 0), 0u) << out[0];
  EXPECT_NE(out[0].find("wrote " + (base / "seg.json").string()), std::string::npos) << out[0];
  // Progress: what runs, then one line per scene.
  const std::vector<std::string> err = lines(r.err);
  ASSERT_EQ(err.size(), 2u) << r.err;
  EXPECT_TRUE(isProgress(err[0], "eval segmentation")) << err[0];
  EXPECT_NE(err[0].find("1 scenes from seed 1, 2 pushes each"), std::string::npos) << err[0];
  EXPECT_TRUE(isProgress(err[1], "eval segmentation")) << err[1];
  EXPECT_NE(err[1].find("scene 1 of 1 (seed 1)"), std::string::npos) << err[1];
  const json with = readJson(base / "seg.json");
  ASSERT_TRUE(with.is_object()) << "does not parse";
  {
    SCOPED_TRACE("with LCCP");
    expectEvalJson(with, 2, true);
  }

  const CliResult rn = nudge(args + (base / "seg-no-lccp.json").string() + " --no-lccp", base);
  ASSERT_EQ(rn.code, 0) << rn.out << rn.err;
  std::printf("nudge eval segmentation --no-lccp: %.1f s\n", rn.seconds);
  const json without = readJson(base / "seg-no-lccp.json");
  ASSERT_TRUE(without.is_object()) << "does not parse";
  {
    SCOPED_TRACE("--no-lccp");
    expectEvalJson(without, 2, false);
  }
  // LCCP only reads the first frame: the interactive segmentation's figures do not change.
  EXPECT_EQ(with.at("pushes"), without.at("pushes"));
  EXPECT_EQ(with.at("per_scene")[0].at("f1"), without.at("per_scene")[0].at("f1"));
}

// ---------------------------------------------------------------------------------------------
// Bad input

TEST(SegmentCli, MissingOrBrokenObjectSetIsNamedAndNothingIsWritten) {
  const nudge::test::TempDir scratch_base("seg-cli-objects");
  const fs::path& base = scratch_base.path();
  const fs::path out = base / "out";
  struct Case {
    std::string object_json, needle;
  };
  // What sim/object_set.cpp reads: <set>/<id>/object.json with id, name, mass_kg, bbox_min,
  // bbox_max, visual, texture, collision, source, license.
  const Case cases[] = {
      {R"({"id": "broken_obj", "name": )", "broken_obj/object.json"},  // not JSON
      {R"({"id": "broken_obj"})", "'name'"},                           // a field missing
      {R"({"id": "broken_obj", "name": "b", "mass_kg": -1, "bbox_min": [0, 0, 0],
           "bbox_max": [0.1, 0.1, 0.1], "visual": "v.obj", "texture": "t.png",
           "collision": ["c.stl"], "source": "test", "license": "none"})",
       "mass_kg"},  // a value out of range
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.object_json);
    fs::remove_all(base / "set");
    fs::create_directories(base / "set" / "broken_obj");
    std::ofstream(base / "set" / "broken_obj" / "object.json") << c.object_json;
    const CliResult r = nudge(
        "segment --pushes 2 --objects " + (base / "set").string() + " --out " + out.string(), base);
    EXPECT_EQ(r.code, 1);
    expectOneErrorLine(r, "segment", c.needle);
    EXPECT_NE(r.err.find("object.json"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out / "segmentation.json"));
  }

  const CliResult r =
      nudge("segment --pushes 2 --objects /nonexistent/set --out " + out.string(), base);
  EXPECT_EQ(r.code, 1);
  expectOneErrorLine(r, "segment", "/nonexistent/set");
  EXPECT_FALSE(fs::exists(out / "segmentation.json"));

  const CliResult e =
      nudge("eval segmentation --scenes 1 --pushes 2 --objects /nonexistent/set --json " +
                (base / "e.json").string(),
            base);
  EXPECT_EQ(e.code, 1);
  expectOneErrorLine(e, "eval segmentation", "/nonexistent/set");
  EXPECT_FALSE(fs::exists(base / "e.json"));
}

TEST(SegmentCli, UnwritableOutputIsNamed) {
  const nudge::test::TempDir scratch_base("seg-cli-out");
  const fs::path& base = scratch_base.path();
  std::ofstream(base / "file") << "a regular file, not a directory\n";
  // A regular file as parent fails for root too (the tests may run as root, which ignores
  // permission bits); /proc refuses new directories to everyone.
  for (const fs::path& out : {base / "file" / "episode", fs::path("/proc/nudge-forbidden")}) {
    SCOPED_TRACE(out.string());
    const CliResult r = nudge("segment --pushes 2 --out " + out.string(), base);
    EXPECT_EQ(r.code, 1);
    expectOneErrorLine(r, "segment", out.string());
  }
  const CliResult e = nudge(
      "eval segmentation --scenes 1 --pushes 2 --json " + (base / "file" / "seg.json").string(),
      base);
  EXPECT_EQ(e.code, 1);
  expectOneErrorLine(e, "eval segmentation", (base / "file").string());
}

TEST(SegmentCli, UsageErrorsExitWithTwo) {
  const nudge::test::TempDir scratch_base("seg-cli-usage");
  const fs::path& base = scratch_base.path();
  struct Case {
    std::string args, needle;
  };
  const Case cases[] = {
      {"segment --pushes 0 --out " + (base / "o").string(), "--pushes"},
      {"segment --pushes 21 --out " + (base / "o").string(), "--pushes"},
      {"segment --pushes 2", "--out"},
      {"eval segmentation --scenes 1 --pushes 2", "--json"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.args);
    const CliResult r = nudge(c.args, base);
    EXPECT_EQ(r.code, 2);
    expectOneErrorLine(r, "", c.needle);
    EXPECT_FALSE(fs::exists(base / "o"));
  }
}

}  // namespace
