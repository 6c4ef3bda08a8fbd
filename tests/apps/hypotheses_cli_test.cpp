// `nudge hypotheses`: runs on every real frame directory (and with --all on every frame), writes a
// PNG overlay of the frame's size and a JSON list whose entries are well-formed; a bad frame
// directory exits 1 with one error line naming it and writes nothing.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <string>

#include "support/cli_runner.hpp"
#include "support/shared_paths.hpp"
#include "support/temp_dir.hpp"

namespace {
namespace fs = std::filesystem;

using nudge::test::CliRun;
using nudge::test::errorLines;

CliRun nudge(const std::string& args) { return nudge::test::runNudge(args); }

/// overlay.png has the frame's size and hypotheses.json the documented fields.
void expectValidOutput(const fs::path& out, const std::string& frame_name) {
  const cv::Mat overlay = cv::imread((out / "overlay.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(overlay.empty()) << out;
  EXPECT_EQ(overlay.cols, 640);
  EXPECT_EQ(overlay.rows, 480);
  EXPECT_EQ(overlay.type(), CV_8UC3);
  std::ifstream in(out / "hypotheses.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_NE(j.at("frame").get<std::string>().find(frame_name), std::string::npos);
  EXPECT_GT(j.at("ms").get<double>(), 0.0);
  const auto& hyps = j.at("hypotheses");
  ASSERT_TRUE(hyps.is_array());
  EXPECT_GE(hyps.size(), 1u) << out << ": " << j.at("message");
  EXPECT_LE(hyps.size(), 60u);
  const std::set<std::string> cues = {"color_region", "plane", "sphere", "cylinder", "salient"};
  int id = 0;
  for (const auto& h : hyps) {
    EXPECT_EQ(h.at("id").get<int>(), id++);
    EXPECT_TRUE(cues.count(h.at("cue").get<std::string>())) << h.at("cue");
    EXPECT_GT(h.at("points").get<int>(), 0);
    ASSERT_EQ(h.at("centroid_W").size(), 3u);
    ASSERT_EQ(h.at("extent_m").size(), 3u);
    for (int k = 0; k < 3; ++k) {
      EXPECT_GE(h.at("extent_m")[k].get<double>(), 0.0);
      EXPECT_LT(h.at("extent_m")[k].get<double>(), 1.0);
    }
  }
}

TEST(HypothesesCli, RunsOnEveryRealFrameDirectory) {
  const nudge::test::TempDir scratch_base("hyp-cli-real");
  const fs::path& base = scratch_base.path();
  for (const char* sample : {"ucn_demo", "pcl_milk_cartoon", "pcl_kinect_static"}) {
    const fs::path out = base / sample;
    const CliRun r = nudge("hypotheses --frame " + (nudge::test::realDir() / sample).string() +
                           " --out " + out.string());
    ASSERT_EQ(r.code, 0) << sample << ": " << r.out;
    EXPECT_EQ(errorLines(r.out), 0) << r.out;
    expectValidOutput(out, "000000");  // a sequence defaults to its first frame
  }
}

TEST(HypothesesCli, AllProcessesEveryFrameOfEveryRealSequence) {
  const nudge::test::TempDir scratch_base("hyp-cli-all");
  const fs::path& base = scratch_base.path();
  int frames = 0;
  for (const char* sample : {"ucn_demo", "pcl_milk_cartoon", "pcl_kinect_static"}) {
    const fs::path dir = nudge::test::realDir() / sample;
    const CliRun r =
        nudge("hypotheses --all --frame " + dir.string() + " --out " + (base / sample).string());
    ASSERT_EQ(r.code, 0) << r.out;
    for (const auto& entry : fs::directory_iterator(dir)) {
      const std::string f = entry.path().filename().string();
      if (f.size() == 16 && f.substr(6) == "-color.png") {
        expectValidOutput(base / sample / f.substr(0, 6), f.substr(0, 6));
        ++frames;
      }
    }
  }
  EXPECT_EQ(frames, 13);  // 9 + 1 + 3 frames (../shared/real/README.md)
  const fs::path dir = nudge::test::realDir() / "ucn_demo";
  // --name picks one frame of a sequence.
  const CliRun one = nudge("hypotheses --frame " + dir.string() + " --name 000004 --out " +
                           (base / "one").string());
  ASSERT_EQ(one.code, 0) << one.out;
  expectValidOutput(base / "one", "000004");
}

TEST(HypothesesCli, BadFrameDirectoryExitsWithOneErrorLine) {
  const nudge::test::TempDir scratch_base("hyp-cli-bad");
  const fs::path& base = scratch_base.path();
  fs::create_directories(base / "broken");
  std::ofstream(base / "broken" / "color.png") << "not a png";
  std::ofstream(base / "broken" / "depth.png") << "not a png";
  std::ofstream(base / "broken" / "camera.json") << "{}";
  struct Case {
    std::string args, needle;
  };
  const Case cases[] = {
      {"hypotheses --frame /nonexistent/frames --out " + (base / "out").string(),
       "/nonexistent/frames"},
      {"hypotheses --frame " + (base / "broken").string() + " --out " + (base / "out").string(),
       "broken"},
      {"hypotheses --frame " + (nudge::test::realDir() / "ucn_demo").string() +
           " --name 000099 --out " + (base / "out").string(),
       "000099"},
  };
  for (const Case& c : cases) {
    const CliRun r = nudge(c.args);
    EXPECT_EQ(r.code, 1) << c.args << ": " << r.out;
    EXPECT_EQ(errorLines(r.out), 1) << r.out;
    EXPECT_NE(r.out.find(c.needle), std::string::npos) << r.out;
    EXPECT_FALSE(fs::exists(base / "out" / "hypotheses.json"));
  }
  EXPECT_EQ(nudge("hypotheses --out " + (base / "out").string()).code, 2);  // --frame missing
}

}  // namespace
