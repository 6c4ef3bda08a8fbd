// Tests of the hypothesis evaluation: objectRecall() on hand-made instance images with known
// answers, and a 2-scene smoke run of evaluateHypotheses() and its JSON that gives sane numbers.

#include "nudge/eval/hypotheses_eval.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "nudge/core/check.hpp"
#include "support/shared_paths.hpp"

namespace nudge::eval {
namespace {

/// A hypothesis whose points sit at the pixels of `rect` (every pixel).
ObjectHypothesis hypothesisAt(const cv::Rect& rect, int id) {
  ObjectHypothesis h;
  h.id = id;
  for (int v = rect.y; v < rect.y + rect.height; ++v) {
    for (int u = rect.x; u < rect.x + rect.width; ++u)
      h.points.push_back(Eigen::Vector3f::Zero(), Rgb8::Zero(), Eigen::Vector2i(u, v));
  }
  return h;
}

TEST(HypothesesEval, ObjectRecallCountsObjectsWithAHypothesisLyingOnThem) {
  cv::Mat inst(100, 200, CV_16UC1, cv::Scalar(0));
  inst(cv::Rect(10, 10, 40, 40)).setTo(1);   // 1600 px: counted
  inst(cv::Rect(100, 10, 40, 40)).setTo(2);  // 1600 px: counted
  inst(cv::Rect(160, 60, 20, 20)).setTo(3);  // 400 px: too small to count
  const std::vector<ObjectHypothesis> hyps = {
      hypothesisAt({15, 15, 20, 20}, 0),   // wholly on object 1
      hypothesisAt({90, 10, 40, 40}, 1),   // 75 % on object 2: not enough
      hypothesisAt({160, 60, 20, 20}, 2),  // on object 3, which does not count
  };
  const FrameRecall r = objectRecall(hyps, inst);
  EXPECT_EQ(r.objects_visible, 2);
  EXPECT_EQ(r.objects_found, 1);
  EXPECT_DOUBLE_EQ(r.recall, 0.5);
  EXPECT_EQ(r.lies_on, (std::vector<int>{1, -1, 3}));
  EXPECT_NEAR(r.background_fraction[1], 0.25, 1e-12);
  EXPECT_DOUBLE_EQ(r.background_fraction[0], 0.0);
  // A pixel outside the image is an error, as is an instance image of another type.
  EXPECT_THROW(objectRecall({hypothesisAt({195, 95, 10, 10}, 0)}, inst), Error);
  EXPECT_THROW(objectRecall(hyps, cv::Mat(100, 200, CV_8UC1, cv::Scalar(0))), Error);
  // No visible object: recall 1 by convention.
  EXPECT_DOUBLE_EQ(objectRecall({}, cv::Mat(10, 10, CV_16UC1, cv::Scalar(0))).recall, 1.0);
}

TEST(HypothesesEval, TwoSceneSmokeRunGivesSaneNumbers) {
  HypothesesEvalConfig config;
  config.scenes = 2;
  config.seed = 7;
  config.objects_dir = test::ycbDir();
  config.count = 6;
  int calls = 0;
  const HypothesesEvalResult r =
      evaluateHypotheses(config, [&](int k, int n, const SceneHypothesesResult& s) {
        EXPECT_EQ(k, calls++);
        EXPECT_EQ(n, 2);
        EXPECT_EQ(s.seed, 7u + static_cast<std::uint64_t>(k));
      });
  EXPECT_EQ(calls, 2);
  ASSERT_EQ(r.per_scene.size(), 2u);
  for (const SceneHypothesesResult& s : r.per_scene) {
    EXPECT_GE(s.objects_visible, 3);
    EXPECT_LE(s.objects_visible, 6);
    EXPECT_LE(s.objects_found, s.objects_visible);
    EXPECT_DOUBLE_EQ(s.object_recall, static_cast<double>(s.objects_found) / s.objects_visible);
    EXPECT_GE(s.hypotheses, 1);
    EXPECT_LE(s.hypotheses, 60);
    EXPECT_GT(s.ms, 1.0);
    EXPECT_LT(s.ms, 5000.0);
  }
  EXPECT_GE(r.object_recall_mean, 0.5);
  EXPECT_NEAR(r.hypotheses_mean, (r.per_scene[0].hypotheses + r.per_scene[1].hypotheses) / 2.0,
              1e-12);

  const std::filesystem::path file = std::filesystem::temp_directory_path() /
                                     ("nudge-hyp-eval-" + std::to_string(::getpid()) + ".json");
  writeHypothesesEvalJson(r, config, file);
  std::ifstream in(file);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_DOUBLE_EQ(j.at("object_recall_mean").get<double>(), r.object_recall_mean);
  EXPECT_DOUBLE_EQ(j.at("hypotheses_mean").get<double>(), r.hypotheses_mean);
  EXPECT_DOUBLE_EQ(j.at("ms_mean").get<double>(), r.ms_mean);
  ASSERT_EQ(j.at("per_scene").size(), 2u);
  EXPECT_EQ(j.at("config").at("seed").get<int>(), 7);
  EXPECT_EQ(j.at("config").at("layout").get<std::string>(), "heap");
  for (const char* key :
       {"seed", "object_recall", "hypotheses", "ms", "objects_visible", "objects_found"})
    EXPECT_TRUE(j.at("per_scene")[0].contains(key)) << key;
  std::filesystem::remove(file);
}

TEST(HypothesesEval, InvalidConfigIsRefused) {
  HypothesesEvalConfig config;
  config.scenes = 0;
  try {
    evaluateHypotheses(config);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("scenes = 0"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace nudge::eval
