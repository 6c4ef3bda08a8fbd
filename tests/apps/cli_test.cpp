// The CLI contract: --help on every subcommand, exit 2 for usage errors, exit 1 with one
// "error: ..." line naming the culprit for runtime errors, and no output that looks complete.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "support/cli_runner.hpp"
#include "support/shared_paths.hpp"
#include "support/temp_dir.hpp"

namespace {
namespace fs = std::filesystem;

using nudge::test::CliRun;
using nudge::test::errorLines;
using nudge::test::lastLine;

CliRun nudge(const std::string& args) { return nudge::test::runNudge(args); }

TEST(Cli, HelpDescribesEveryOptionWithDefaults) {
  CliRun r = nudge("--help");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("scene"), std::string::npos);
  r = nudge("scene --help");
  EXPECT_EQ(r.code, 0);
  for (const char* opt : {"--seed", "--objects", "--count", "--layout", "--depth", "--out"})
    EXPECT_NE(r.out.find(opt), std::string::npos) << opt;
  EXPECT_NE(r.out.find("heap"), std::string::npos);
}

TEST(Cli, UsageErrorsExitWithTwo) {
  for (const char* args : {"", "frobnicate", "scene", "scene --out /tmp/x --layout pile",
                           "scene --out /tmp/x --count many"}) {
    const CliRun r = nudge(args);
    EXPECT_EQ(r.code, 2) << args << ": " << r.out;
    EXPECT_EQ(r.out.rfind("error: ", 0), 0u) << args << ": " << r.out;
  }
}

TEST(Cli, RuntimeErrorsPrintOneLineNamingTheCulprit) {
  const nudge::test::TempDir scratch("cli-errors");
  const fs::path out = scratch.path() / "out";
  struct Case {
    std::string args, needle;
  };
  const Case cases[] = {
      {"scene --count 0 --out " + out.string(), "count 0"},
      {"scene --count 5000 --out " + out.string(), "count 5000"},
      {"scene --objects /nonexistent/set --out " + out.string(), "/nonexistent/set"},
      // A missing object set is the user's error, not ten failed scenes.
      {"eval pipeline --scenes 2 --objects /nonexistent/set --json " + (out / "p.json").string(),
       "/nonexistent/set"},
      {"scene --objects " + nudge::test::ycbDir().string() + " --count 1 --out /proc/forbidden", "/proc/forbidden"},
  };
  for (const Case& c : cases) {
    const CliRun r = nudge(c.args);
    EXPECT_EQ(r.code, 1) << c.args << ": " << r.out;
    EXPECT_EQ(lastLine(r.out).rfind("error: ", 0), 0u) << r.out;
    EXPECT_EQ(errorLines(r.out), 1) << r.out;
    EXPECT_NE(r.out.find(c.needle), std::string::npos) << r.out;
    EXPECT_FALSE(fs::exists(out / "scene.json"));
    EXPECT_FALSE(fs::exists(out / "p.json"));
  }
}

TEST(Cli, BrokenObjectFolderIsNamedAndNothingIsWritten) {
  const fs::path base = fs::temp_directory_path() / ("nudge-cli-set-" + std::to_string(::getpid()));
  fs::remove_all(base);
  fs::create_directories(base / "set");
  fs::copy(nudge::test::ycbDir() / "061_foam_brick", base / "set" / "061_foam_brick", fs::copy_options::recursive);
  std::ofstream(base / "set" / "061_foam_brick" / "object.json") << R"({"id": "061_foam_brick"})";
  const CliRun r = nudge("scene --objects " + (base / "set").string() + " --out " + (base / "out").string());
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("object.json"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(base / "out" / "scene.json"));
  fs::remove_all(base);
}

TEST(Cli, SceneWritesACompleteFrameDirectory) {
  const fs::path out = fs::temp_directory_path() / ("nudge-cli-scene-" + std::to_string(::getpid()));
  fs::remove_all(out);
  const CliRun r = nudge("scene --seed 3 --count 3 --objects " + nudge::test::ycbDir().string() + " --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  for (const char* f : {"color.png", "depth.png", "instances.png", "camera.json", "scene.json"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  EXPECT_FALSE(fs::exists(out / ".staging"));
  fs::remove_all(out);
}

}  // namespace
