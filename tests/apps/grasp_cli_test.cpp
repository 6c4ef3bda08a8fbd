// `nudge eval grasp` through the binary: one trial with the soup can (forced calibration error,
// translate strategy) writes the JSON keys with figures consistent with the per-trial
// record (set-aside attempts met no collision, the counted one did, success after k corrections
// grows with k), and the can is lifted; bad options give one `error:` line.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <unistd.h>

#include "support/cli_runner.hpp"
#include "support/temp_dir.hpp"

namespace {
namespace fs = std::filesystem;
using nlohmann::json;
using nudge::test::errorLines;
using nudge::test::runNudge;

const std::string kYcb = std::string(NUDGE_SHARED_DIR) + "/assets/ycb";

TEST(EvalGraspCli, OneForcedTrialWritesConsistentFiguresAndLiftsTheCan) {
  const nudge::test::TempDir scratch_d("grasp-cli-forced");
  const fs::path& d = scratch_d.path();
  const fs::path file = d / "grasp.json";
  const auto r = runNudge("eval grasp --objects " + kYcb +
                          " --strategy translate --trials 1 --json " + file.string());
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("eval grasp: trial 1 of 1"), std::string::npos) << r.out;
  std::ifstream in(file);
  const json j = json::parse(in);
  EXPECT_EQ(j["strategy"], "translate");
  EXPECT_EQ(j["mode"], "forced");
  ASSERT_EQ(j["per_trial"].size(), 1u);
  const json& trial = j["per_trial"][0];
  EXPECT_EQ(trial["object"], "005_tomato_soup_can");
  const json& attempts = trial["attempts"];
  ASSERT_GE(attempts.size(), 1u);
  for (std::size_t k = 0; k + 1 < attempts.size(); ++k) {
    EXPECT_EQ(attempts[k]["collisions"], 0);  // set aside: no collision
    EXPECT_TRUE(attempts[k]["planned"].get<bool>());
  }
  EXPECT_EQ(j["set_aside"], static_cast<int>(attempts.size()) - 1);
  ASSERT_TRUE(trial["counted"].get<bool>()) << r.out;
  const json& last = attempts.back();
  EXPECT_GE(last["collisions"].get<int>(), 1);
  EXPECT_EQ(last["collision_records"].size(), last["collisions"].get<std::size_t>());
  EXPECT_LE(last["corrections"].get<int>(), last["collisions"].get<int>());
  EXPECT_EQ(j["trials"], 1);
  // The soup can (6.7 cm, 87 mm opening) is grasped within the five corrections.
  EXPECT_TRUE(last["lifted"].get<bool>()) << last["message"];
  EXPECT_GT(last["object_rise_m"].get<double>(), 0.05);
  double previous = 0;
  for (int k = 1; k <= 5; ++k) {
    const double s = j["success_after"][std::to_string(k)].get<double>();
    EXPECT_GE(s, previous);
    previous = s;
  }
  EXPECT_DOUBLE_EQ(j["final_success"].get<double>(), previous);
  EXPECT_DOUBLE_EQ(j["success_after"][std::to_string(last["corrections"].get<int>())].get<double>(),
                   1.0);
  for (const char* key : {"first_try_success", "never_collided", "not_planned", "seconds"})
    EXPECT_TRUE(j.contains(key)) << key;
}

TEST(EvalGraspCli, BadOptionsGiveOneErrorLine) {
  const nudge::test::TempDir scratch_d("grasp-cli-bad");
  const fs::path& d = scratch_d.path();
  std::ofstream(d / "plain-file") << "x";  // a file where the JSON's folder should be
  for (const std::string& args :
       {"eval grasp --strategy wiggle --json " + (d / "a.json").string(),
        "eval grasp --objects /nonexistent/set --trials 1 --json " + (d / "b.json").string(),
        "eval grasp --trials 0 --json " + (d / "c.json").string(),
        "eval grasp --trials 1 --json " + (d / "plain-file" / "x.json").string()}) {
    SCOPED_TRACE(args);
    const auto r = runNudge(args);
    EXPECT_NE(r.code, 0);
    EXPECT_EQ(errorLines(r.out), 1) << r.out;
  }
}

}  // namespace
