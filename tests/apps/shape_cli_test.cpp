// `nudge eval shape` and `nudge complete` through the binary. The evaluation on two YCB boxes from
// their ground-truth masks must come close to the true meshes (real figures against the scans);
// `nudge complete` on an episode of `nudge segment` writes a consistent set of files; broken input
// gives one `error:` line naming the culprit.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <unistd.h>
#include <cmath>
#include <string>

#include "nudge/core/triangle_mesh.hpp"
#include "nudge/geometry/point_cloud_io.hpp"
#include "support/cli_runner.hpp"
#include "support/temp_dir.hpp"

namespace {
namespace fs = std::filesystem;
using nlohmann::json;
using nudge::test::errorLines;
using nudge::test::runNudge;

const std::string kYcb = std::string(NUDGE_SHARED_DIR) + "/assets/ycb";

TEST(EvalShapeCli, TwoYcbBoxesFromTheirMasksComeCloseToTheTrueMeshes) {
  const nudge::test::TempDir scratch_d("shape-cli-eval");
  const fs::path& d = scratch_d.path();
  const fs::path file = d / "shape.json";
  const auto r = runNudge("eval shape --objects " + kYcb +
                          " --ids 008_pudding_box,009_gelatin_box --json " + file.string());
  ASSERT_EQ(r.code, 0) << r.out;
  std::ifstream in(file);
  const json j = json::parse(in);
  ASSERT_EQ(j["objects"].size(), 2u);
  for (const json& o : j["objects"]) {
    SCOPED_TRACE(o["id"].get<std::string>());
    ASSERT_TRUE(o["completed"].get<bool>()) << o["message"];
    // Small boxes: each within the mean-distance target of 8 mm and a silhouette
    // overlap above 0.7 (measured 1.6 / 2.0 mm, IoU 0.91 for the pudding box; 1.6 / 6.4 mm,
    // 0.75 for the gelatin box lying flat, whose lower back edge no view shows).
    EXPECT_LT(o["completed_to_model_mm"].get<double>(), 8.0);
    EXPECT_LT(o["model_to_completed_mm"].get<double>(), 8.0);
    EXPECT_GT(o["iou"].get<double>(), 0.7);
    EXPECT_LE(o["iou"].get<double>(), 1.0);
    EXPECT_GT(o["zncc"].get<double>(), 0.7);
    for (const char* k : {"support", "symmetry", "sides_bottom", "total"})
      EXPECT_GT(o["ms"][k].get<double>(), 0.0) << k;
    EXPECT_GE(o["ms"]["total"].get<double>(),
              o["ms"]["support"].get<double>() + o["ms"]["symmetry"].get<double>());
    ASSERT_TRUE(o.contains("multi_view"));
    EXPECT_EQ(o["multi_view"]["views"].get<int>(), 2);
  }
  EXPECT_EQ(j["mean"]["objects"].get<int>(), 2);
  const double mean_iou = j["mean"]["iou"].get<double>();
  EXPECT_NEAR(mean_iou, 0.5 * (j["objects"][0]["iou"].get<double>() + j["objects"][1]["iou"].get<double>()),
              1e-9);
  ASSERT_EQ(j["sweep"].size(), 6u);
  EXPECT_EQ(j["sweep"][4]["candidates_per_support_plane"].get<int>(), 200);
  EXPECT_TRUE(j.contains("multi_view_gain"));
  fs::remove_all(d);
}

TEST(CompleteCli, CompletesASegmentedObjectAndWritesConsistentFiles) {
  const nudge::test::TempDir scratch_d("shape-cli-complete");
  const fs::path& d = scratch_d.path();
  const auto seg = runNudge("segment --seed 2 --pushes 2 --out " + (d / "episode").string());
  ASSERT_EQ(seg.code, 0) << seg.out;
  const auto r = runNudge("complete --segmentation " + (d / "episode").string() + " --out " +
                          (d / "shape").string());
  ASSERT_EQ(r.code, 0) << r.out;
  std::ifstream in(d / "shape" / "completion.json");
  const json j = json::parse(in);
  const auto cloud = nudge::readPointCloudPly(d / "shape" / "completed.ply");
  const json& n = j["points"];
  EXPECT_EQ(static_cast<int>(cloud.size()), n["original"].get<int>() + n["mirrored"].get<int>() +
                                                n["side"].get<int>() + n["bottom"].get<int>());
  EXPECT_GT(n["mirrored"].get<int>(), 0);
  // The fused views add at most their points: the confirmed points of every push's view.
  int view_points = 0;
  for (int k = 1; fs::exists(d / "episode" / ("push-" + std::to_string(k))); ++k)
    view_points += static_cast<int>(
        nudge::readPointCloudPly(d / "episode" / ("push-" + std::to_string(k)) / "confirmed.ply")
            .size());
  EXPECT_GT(view_points, 0);
  EXPECT_LE(n["original"].get<int>() + n["outliers_removed"].get<int>(), view_points);
  // The support plane is the table: horizontal, below the object.
  const json& normal = j["support_plane"]["normal"];
  EXPECT_GT(normal[2].get<double>(), std::cos(10.0 * M_PI / 180.0));
  const nudge::TriangleMesh mesh = nudge::readObj(d / "shape" / "mesh.obj");
  EXPECT_EQ(static_cast<int>(mesh.faces.size()), j["mesh"]["faces"].get<int>());
  EXPECT_GT(mesh.faces.size(), 100u);
  for (const char* f : {"steps.png", "views.png", "mesh.ply", "completed-rgb.ply"})
    EXPECT_TRUE(fs::exists(d / "shape" / f)) << f;
  fs::remove_all(d);
}

TEST(CompleteCli, BrokenInputIsNamed) {
  const nudge::test::TempDir scratch_d("shape-cli-broken");
  const fs::path& d = scratch_d.path();
  auto r = runNudge("complete --segmentation " + (d / "missing").string() + " --out " +
                    (d / "out").string());
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_EQ(errorLines(r.out), 1) << r.out;
  EXPECT_NE(r.out.find("segmentation.json"), std::string::npos) << r.out;
  fs::create_directories(d / "bad");
  std::ofstream(d / "bad" / "segmentation.json") << "{\"segmented\": true, \"pushes\": [";
  r = runNudge("complete --segmentation " + (d / "bad").string() + " --out " + (d / "out").string());
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_EQ(errorLines(r.out), 1) << r.out;
  EXPECT_NE(r.out.find("segmentation.json"), std::string::npos) << r.out;
  std::ofstream(d / "bad" / "segmentation.json") << "{\"segmented\": false}";
  r = runNudge("complete --segmentation " + (d / "bad").string() + " --out " + (d / "out").string());
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("segmented no object"), std::string::npos) << r.out;
  r = runNudge("eval shape --input bogus --json " + (d / "x.json").string());
  EXPECT_EQ(r.code, 2) << r.out;
  r = runNudge("eval shape --objects " + kYcb + " --ids no_such_object --json " +
               (d / "x.json").string());
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_EQ(errorLines(r.out), 1) << r.out;
  EXPECT_NE(r.out.find("no_such_object"), std::string::npos) << r.out;
  fs::remove_all(d);
}

}  // namespace
