// `nudge learn`, `nudge recognize` and `nudge eval recognition` through the binary (thesis §3.5,
// §6.1.3). recognize: a model of a YCB cracker box (ground-truth mask of a simulated frame, so
// that the test does not depend on the segmentation) is found in a frame directory after the box
// was moved and turned, where the simulator says it is (within 1 cm), and not found in a frame
// without it; broken input exits 1 with one `error:` line naming the file. learn: an episode of
// 2 pushes writes a model directory that reads back and has views with points. eval recognition
// on one object with one scene of each kind writes the JSON keys of eval/recognition_eval.hpp.
//
// Run time: the recognize cases ~10 s, learn ~20 s (an episode of 2 pushes), the evaluation
// ~30 s (an episode and 2 scenes).

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>

#include "nudge/core/frame_io.hpp"
#include "nudge/core/pose.hpp"
#include "nudge/recognition/object_model.hpp"
#include "nudge/sim/world.hpp"
#include "support/cli_runner.hpp"
#include "support/temp_dir.hpp"

namespace nudge {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const fs::path kYcb = fs::path(NUDGE_SHARED_DIR) / "assets" / "ycb";

json readJson(const fs::path& f) {
  std::ifstream in(f);
  return json::parse(in);
}

/// A model of the cracker box from the ground truth of scene seed 7, a frame after it moved (with
/// its true centroid there) and a frame of a scene without it.
struct Data {
  nudge::test::TempDir scratch_dir{"recognition-cli-data"};
  fs::path dir = scratch_dir.path();
  Eigen::Vector3d centroid_new_W = Eigen::Vector3d::Zero();
  Data() {
    sim::SceneConfig c;
    c.seed = 7;
    c.objects_dir = kYcb;
    c.layout = sim::Layout::kSpread;
    c.object_ids = {"003_cracker_box", "005_tomato_soup_can", "021_bleach_cleanser"};
    auto world = sim::World::create(c);
    const RgbdFrame learn = world->captureFrame();
    const cv::Mat inst = world->renderInstances();
    CloudConfig cc;
    cc.pixel_stride = 2;
    const OrganizedCloud oc = makeOrganizedCloud(learn, cc);
    std::vector<int> idx;
    for (int i = 0; i < static_cast<int>(oc.cloud.size()); ++i)
      if (inst.at<std::uint16_t>(oc.cloud.pixels[i].y(), oc.cloud.pixels[i].x()) == 1)
        idx.push_back(i);
    ObjectModel m;
    m.name = "cracker box from the ground truth";
    ObjectView v;
    v.points_W = oc.cloud.subset(idx);
    v.camera = learn.camera;
    v.X_WC = learn.X_WC;
    m.views.push_back(v);
    writeObjectModel(dir / "model", m);
    // Moved 10 cm along x (towards the heap centre) and turned by 40 deg about the vertical.
    const Eigen::Isometry3d X_WO = world->objects()[0].X_WO;
    const Eigen::Vector3d p = X_WO.translation();
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.linear() = Eigen::AngleAxisd(40.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).matrix();
    X.translation() = p + Eigen::Vector3d(p.x() > 0.5 ? -0.1 : 0.1, 0, 0) - X.linear() * p;
    world->setObjectPose(1, X * X_WO);
    world->settle(2.0);
    const Eigen::Isometry3d X_true = world->objects()[0].X_WO * X_WO.inverse();
    for (const auto& q : v.points_W.points_W) centroid_new_W += X_true * q.cast<double>();
    centroid_new_W /= static_cast<double>(v.points_W.size());
    saveFrame(world->captureFrame(), dir / "with");
    sim::SceneConfig n = c;
    n.seed = 8;
    n.object_ids = {"005_tomato_soup_can", "021_bleach_cleanser", "006_mustard_bottle"};
    saveFrame(sim::World::create(n)->captureFrame(), dir / "without");
  }
};

TEST(RecognitionCli, RecognizeFindsTheMovedObjectAndNotTheAbsentOne) {
  const Data d;
  const fs::path out = d.dir / "out";
  const test::CliRun r =
      test::runNudge("recognize --model " + (d.dir / "model").string() + " --frame " +
                     (d.dir / "with").string() + " --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(test::lastLine(r.out).rfind("found: error ", 0), 0u) << r.out;
  const json j = readJson(out / "recognition.json");
  EXPECT_TRUE(j.at("found").get<bool>());
  EXPECT_LT(j.at("error_m").get<double>(), j.at("threshold_m").get<double>());
  EXPECT_TRUE(fs::is_regular_file(out / "overlay.png"));
  // The view's centroid, mapped by the found pose, lies where the simulator put the box.
  const auto m = j.at("X_W_V").get<std::array<double, 16>>();
  const Eigen::Isometry3d X = fromRowMajor(m);
  const ObjectModel model = readObjectModel(d.dir / "model");
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& q : model.views[0].points_W.points_W) c += X * q.cast<double>();
  c /= static_cast<double>(model.views[0].points_W.size());
  EXPECT_LT((c - d.centroid_new_W).norm(), 0.01);

  const test::CliRun n = test::runNudge("recognize --model " + (d.dir / "model").string() +
                                        " --frame " + (d.dir / "without").string());
  ASSERT_EQ(n.code, 0) << n.out;
  EXPECT_EQ(test::lastLine(n.out).rfind("not found: error ", 0), 0u) << n.out;

  // Broken input: one error line naming the culprit.
  fs::remove(d.dir / "model" / "view_00.ply");
  const test::CliRun b = test::runNudge("recognize --model " + (d.dir / "model").string() +
                                        " --frame " + (d.dir / "with").string());
  EXPECT_EQ(b.code, 1) << b.out;
  EXPECT_EQ(test::errorLines(b.out), 1) << b.out;
  EXPECT_NE(b.out.find("view_00.ply"), std::string::npos) << b.out;
  const test::CliRun f = test::runNudge("recognize --model " + (d.dir / "model").string() +
                                        " --frame " + (d.dir / "nothing").string());
  EXPECT_EQ(f.code, 1) << f.out;
  EXPECT_EQ(test::errorLines(f.out), 1) << f.out;
}

TEST(RecognitionCli, LearnWritesAModelThatReadsBack) {
  const nudge::test::TempDir scratch_dir("recognition-cli-learn");
  const fs::path& dir = scratch_dir.path();
  const test::CliRun r = test::runNudge("learn --seed 3 --objects " + kYcb.string() +
                                        " --pushes 2 --out " + (dir / "m").string());
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(test::lastLine(r.out).find("views"), std::string::npos) << r.out;
  const ObjectModel m = readObjectModel(dir / "m");
  ASSERT_GE(m.views.size(), 1u);
  ASSERT_LE(m.views.size(), 2u);
  for (const ObjectView& v : m.views) {
    EXPECT_GE(v.points_W.size(), 30u);
    EXPECT_GE(v.push, 1);
    EXPECT_LE(v.push, 2);
  }
  fs::remove_all(dir);
}

TEST(RecognitionCli, EvalRecognitionWritesTheCurves) {
  const nudge::test::TempDir scratch_dir("recognition-cli-eval");
  const fs::path& dir = scratch_dir.path();
  const test::CliRun r = test::runNudge(
      "eval recognition --objects " + kYcb.string() +
      " --ids 003_cracker_box --pushes 2 --positives 1 --negatives 1 --clutter 2 --json " +
      (dir / "r.json").string());
  ASSERT_EQ(r.code, 0) << r.out;
  const json j = readJson(dir / "r.json");
  for (const char* key : {"views", "pushes"}) {
    ASSERT_EQ(j.at(key).size(), 2u) << key;
    for (std::size_t n = 0; n < 2; ++n) {
      const json& c = j.at(key)[n];
      EXPECT_EQ(c.at("n").get<int>(), static_cast<int>(n) + 1);
      const double f1 = c.at("f1_best").get<double>();
      EXPECT_GE(f1, 0.0);
      EXPECT_LE(f1, 1.0);
      EXPECT_GT(c.at("threshold").get<double>(), -1e-12);
    }
  }
  ASSERT_EQ(j.at("objects").size(), 1u);
  EXPECT_EQ(j.at("objects")[0].at("id").get<std::string>(), "003_cracker_box");
  EXPECT_EQ(j.at("objects")[0].at("scenes").size(), 2u);
  // Without --objects there is no fixed set to learn from: a one-line error.
  const test::CliRun e = test::runNudge("eval recognition --json " + (dir / "x.json").string());
  EXPECT_EQ(e.code, 1) << e.out;
  EXPECT_EQ(test::errorLines(e.out), 1) << e.out;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace nudge
