// Smoke run of the collision evaluation (eval/collision_eval.hpp) on one procedural scene with
// one approach and one push: the figures are rates in [0, 1], one displacement trial per distance
// and angle, the JSON holds the keys of the CLI contract.

#include "nudge/eval/collision_eval.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

#include "nudge/core/check.hpp"
#include "nudge/core/json_io.hpp"

namespace nudge::eval {
namespace {

TEST(CollisionEvalTest, OneTrialGivesAllFiguresAndTheJsonKeys) {
  CollisionEvalConfig c;
  c.trials = 1;
  c.seed = 5;
  c.approaches_per_trial = 1;
  const CollisionEvalResult r = evaluateCollision(c);
  ASSERT_EQ(r.displacement_rate.size(), 3u);
  ASSERT_EQ(r.angle_rate.size(), 4u);
  EXPECT_EQ(r.displacement_trials.size(), 7u);
  EXPECT_EQ(r.approaches.size(), 1u);
  EXPECT_EQ(r.pushes, 1);
  for (const auto& t : r.displacement_trials) std::printf("  %s %g: %d %s\n", t.kind.c_str(), t.value, t.detected, t.message.c_str());
  for (const auto& t : r.approaches) std::printf("  approach: %d frames, %d vision\n", t.frames, t.vision_frames);
  for (const auto& t : r.push_trials) std::printf("  push: %s, ft_missed %d caught %d\n", t.message.c_str(), t.ft_missed, t.vision_caught);
  std::printf("  fps %.1f (tracker %.1f, flow %.1f, detect %.1f ms)\n", r.fps, r.mean_ms_tracker, r.mean_ms_flow, r.mean_ms_detect);
  // 10 mm beside the hand is the easiest case (Table 6.3: 96 % in the thesis).
  EXPECT_EQ(r.displacement_rate[2].second, 1.0);
  EXPECT_GE(r.false_positive_rate, 0.0);
  EXPECT_LE(r.false_positive_rate, 1.0);
  // Confirmed detections are a subset of the detections.
  EXPECT_LE(r.false_positive_rate_confirmed, r.false_positive_rate);
  EXPECT_LE(r.approaches_with_contact, 1);
  EXPECT_GT(r.fps, 0.0);
  const std::filesystem::path file = std::filesystem::temp_directory_path() / "nudge_collision_eval_test.json";
  writeCollisionEvalJson(r, c, file);
  const Json j = readJsonFile(file);
  for (const char* key : {"displacement", "angle", "false_positive_rate", "ft_missed",
                          "ft_missed_caught_by_vision", "fps", "trials", "per_trial",
                          "false_positive_rate_confirmed", "approaches_with_contact"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_TRUE(j["displacement"].contains("2"));
  EXPECT_TRUE(j["angle"].contains("90"));
  std::filesystem::remove(file);
}

TEST(CollisionEvalTest, InvalidConfigNamesTheField) {
  CollisionEvalConfig c;
  EXPECT_TRUE(c.validate().empty());
  c.contact_moved_m = 0;
  EXPECT_NE(c.validate().find("contact_moved_m"), std::string::npos);
  c = {};
  c.confirm_frames = 0;
  EXPECT_NE(c.validate().find("confirm_frames"), std::string::npos);
  EXPECT_THROW(evaluateCollision(c), Error);
}

}  // namespace
}  // namespace nudge::eval
