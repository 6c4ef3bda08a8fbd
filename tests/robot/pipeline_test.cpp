// The whole pipeline (robot/pipeline.hpp): how an episode becomes the completion's views and the
// object model, in closed form; the config's checks; and one run in the world, from the first
// push to the lift, scored against the ground truth (eval/pipeline_eval.hpp).

#include "nudge/robot/pipeline.hpp"

#include <gtest/gtest.h>

#include "nudge/core/check.hpp"
#include "nudge/eval/pipeline_eval.hpp"
#include "support/shared_paths.hpp"

namespace nudge {
namespace {

RgbdFrame flatFrame(double z) {
  RgbdFrame f;
  f.camera.width = 64;
  f.camera.height = 48;
  f.camera.fx = f.camera.fy = 60.0;
  f.camera.cx = 31.5;
  f.camera.cy = 23.5;
  f.color = cv::Mat(48, 64, CV_8UC3, cv::Scalar(90, 120, 150));
  f.depth_m = cv::Mat(48, 64, CV_32FC1, cv::Scalar(static_cast<float>(z)));
  return f;
}

TrackedHypothesis hypothesis(int id, int confirmed, int candidates, const Eigen::Isometry3d& X) {
  TrackedHypothesis t;
  t.id = id;
  std::vector<Eigen::Vector3f> points;
  for (int i = 0; i < confirmed + candidates; ++i)
    points.emplace_back(0.01f * static_cast<float>(i % 10), 0.01f * static_cast<float>(i / 10), 0.8f);
  t.points = PointCloud::fromPoints(points);
  t.num_confirmed = confirmed;
  t.X_now_first = X;
  return t;
}

/// Three pushes: hypothesis 7 selected in the first and the last, 9 in the second.
robot::EpisodeResult threePushes(const Eigen::Isometry3d& X1, const Eigen::Isometry3d& X3) {
  robot::EpisodeResult e;
  for (int k = 0; k < 3; ++k) {
    robot::PushRecord r;
    r.index = k;
    r.after = flatFrame(1.0 + 0.1 * k);
    r.after.X_WC.translation() = Eigen::Vector3d(0.1 * k, 0, 0);
    r.selected_id = k == 1 ? 9 : 7;
    r.hypotheses.push_back(hypothesis(7, 40 + 10 * k, 5, k == 0 ? X1 : X3));
    r.hypotheses.push_back(hypothesis(9, 60, 0, Eigen::Isometry3d::Identity()));
    e.pushes.push_back(r);
  }
  e.segmentation = e.pushes.back().hypotheses.front();
  e.segmented = true;
  return e;
}

TEST(CompletionInputFromEpisode, MapsEarlierViewsOfTheSameHypothesisByTheMotionSince) {
  Eigen::Isometry3d X1 = Eigen::Isometry3d::Identity();
  X1.translate(Eigen::Vector3d(0.02, 0, 0));
  Eigen::Isometry3d X3 = Eigen::Isometry3d::Identity();
  X3.translate(Eigen::Vector3d(0.05, 0.03, 0)).rotate(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()));
  const robot::EpisodeResult e = threePushes(X1, X3);
  const CompletionInput in = robot::completionInputFromEpisode(e);
  // The last push (principal, its confirmed points only) and the first; the second selected 9.
  ASSERT_EQ(in.views.size(), 2u);
  EXPECT_EQ(in.views[0].object_W.size(), 60u);
  EXPECT_TRUE(in.views[0].X_RW.isApprox(Eigen::Isometry3d::Identity()));
  EXPECT_TRUE(in.views[0].X_WC.isApprox(e.pushes[2].after.X_WC));
  EXPECT_EQ(in.views[1].object_W.size(), 40u);
  const Eigen::Isometry3d expected = X3 * X1.inverse();
  EXPECT_TRUE(in.views[1].X_RW.isApprox(expected, 1e-12));
  EXPECT_TRUE(in.views[1].X_WC.isApprox(e.pushes[0].after.X_WC));
  // The scene: the last frame's cloud at pixel stride 2.
  EXPECT_EQ(in.scene_R.size(), 32u * 24u);
  EXPECT_EQ(robot::completionInputFromEpisode(e, false).views.size(), 1u);
}

TEST(CompletionInputFromEpisode, NothingSegmentedGivesNoView) {
  robot::EpisodeResult e = threePushes(Eigen::Isometry3d::Identity(), Eigen::Isometry3d::Identity());
  e.segmented = false;
  EXPECT_TRUE(robot::completionInputFromEpisode(e).views.empty());
  EXPECT_TRUE(robot::completionInputFromEpisode(robot::EpisodeResult{}).views.empty());
}

TEST(ObjectModelFromEpisode, OneViewPerPushWithTheSelectedHypothesis) {
  const robot::EpisodeResult e = threePushes(Eigen::Isometry3d::Identity(), Eigen::Isometry3d::Identity());
  const ObjectModel m = robot::objectModelFromEpisode(e, "test");
  ASSERT_EQ(m.views.size(), 3u);
  EXPECT_EQ(m.views[0].points_W.size(), 40u);
  EXPECT_EQ(m.views[1].points_W.size(), 60u);  // hypothesis 9, selected in push 2
  EXPECT_EQ(m.views[2].points_W.size(), 60u);
  EXPECT_EQ(m.views[2].push, 3);
}

TEST(PipelineConfig, ValidateNamesTheField) {
  const robot::PipelineConfig defaults;
  EXPECT_EQ(defaults.validate(), "");
  // One invalid field per config, each on a fresh object.
  auto invalid = [](auto&& change) {
    robot::PipelineConfig c;
    change(c);
    return c.validate();
  };
  EXPECT_NE(invalid([](auto& c) { c.object_clearance_m = -0.1; }).find("object_clearance_m"),
            std::string::npos);
  EXPECT_NE(invalid([](auto& c) { c.episode.num_pushes = 0; }).find("episode."), std::string::npos);
  EXPECT_NE(invalid([](auto& c) { c.executor.max_corrections = -1; }).find("executor."),
            std::string::npos);
  EXPECT_NE(invalid([](auto& c) { c.grasp_table.max_planes = 0; }).find("grasp_table."),
            std::string::npos);
  EXPECT_NE(invalid([](auto& c) { c.grasp_standing.max_tilt_deg = 0; }).find("grasp_standing."),
            std::string::npos);
  EXPECT_NE(invalid([](auto& c) { c.max_objects = 0; }).find("max_objects"), std::string::npos);
  EXPECT_NE(invalid([](auto& c) { c.standing_reach_m = -0.01; }).find("standing_reach_m"),
            std::string::npos);
  EXPECT_NE(invalid([](auto& c) { c.standing_max_outside_m = NAN; }).find("standing_max_outside_m"),
            std::string::npos);
  EXPECT_NE(invalid([](auto& c) { c.mesh_vertex_max_distance_m = 0; }).find("mesh_vertex_max_distance_m"),
            std::string::npos);
  EXPECT_NE(invalid([](auto& c) { c.max_grasp_candidates = 0; }).find("max_grasp_candidates"),
            std::string::npos);
}

TEST(DistinctGrasps, ApproachClosingAxisOrCentreApart) {
  grasp::GraspCandidate a;
  a.X_WG.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();  // top-down
  a.X_WG.translation() = Eigen::Vector3d(0.5, 0.0, 0.8);
  auto turned = [&](const Eigen::Vector3d& axis, double deg) {
    grasp::GraspCandidate b = a;
    b.X_WG.linear() = a.X_WG.linear() * Eigen::AngleAxisd(deg * M_PI / 180.0, axis).toRotationMatrix();
    return b;
  };
  EXPECT_FALSE(robot::distinctGrasps(a, a, 30.0, 0.03));
  // About z_G (the approach): the closing axis turns.
  EXPECT_FALSE(robot::distinctGrasps(a, turned(Eigen::Vector3d::UnitZ(), 25.0), 30.0, 0.03));
  EXPECT_TRUE(robot::distinctGrasps(a, turned(Eigen::Vector3d::UnitZ(), 35.0), 30.0, 0.03));
  // 180 deg about z_G is the same grasp with the jaws swapped.
  EXPECT_FALSE(robot::distinctGrasps(a, turned(Eigen::Vector3d::UnitZ(), 180.0), 30.0, 0.03));
  // About y_G (the closing axis): the approach tilts.
  EXPECT_FALSE(robot::distinctGrasps(a, turned(Eigen::Vector3d::UnitY(), 25.0), 30.0, 0.03));
  EXPECT_TRUE(robot::distinctGrasps(a, turned(Eigen::Vector3d::UnitY(), 35.0), 30.0, 0.03));
  grasp::GraspCandidate moved = a;
  moved.X_WG.translation().x() += 0.025;
  EXPECT_FALSE(robot::distinctGrasps(a, moved, 30.0, 0.03));
  moved.X_WG.translation().x() += 0.01;
  EXPECT_TRUE(robot::distinctGrasps(a, moved, 30.0, 0.03));
}

// A heap of 8 YCB objects: pushed, segmented, completed, planned on, grasped and lifted by the
// robot; the truth confirms each stage of the attempt that lifted.
// The overview the head turns back to before each further object: on the optical axis at the
// median depth around the principal point, in W.
TEST(LookPoint, OnTheOpticalAxisAtTheMedianDepthAroundTheCentre) {
  RgbdFrame f = flatFrame(0.9);
  f.X_WC.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  f.X_WC.translation() = Eigen::Vector3d(-0.4, 0.1, 1.3);
  f.depth_m.at<float>(24, 32) = 5.0f;  // one outlier the median ignores
  f.depth_m.at<float>(23, 31) = 0.0f;  // and an invalid pixel
  const std::optional<Eigen::Vector3d> p = robot::lookPoint(f, 3);
  ASSERT_TRUE(p.has_value());
  EXPECT_TRUE(p->isApprox(f.X_WC * Eigen::Vector3d(0, 0, 0.9), 1e-6)) << p->transpose();
  RgbdFrame no_depth = flatFrame(0.0);
  EXPECT_FALSE(robot::lookPoint(no_depth).has_value());
  EXPECT_FALSE(robot::lookPoint(RgbdFrame{}).has_value());
}

TEST(RunPipeline, SegmentsCompletesGraspsAndLiftsAnObjectFromAYcbHeap) {
  sim::SceneConfig scene;
  scene.seed = 1;
  scene.objects_dir = test::ycbDir();
  const robot::PipelineConfig config;
  const eval::SimPipelineRun run = eval::runSimPipeline(scene, config);
  ASSERT_FALSE(run.result.attempts.empty());
  const robot::ObjectAttempt& r = run.result.final();
  ASSERT_EQ(r.stages.size(), 6u) << run.result.message;
  for (const robot::StageReport& s : r.stages) EXPECT_TRUE(s.ok) << toString(s.stage) << ": " << s.message;
  EXPECT_EQ(r.model.views.size(), r.episode.pushes.size());
  EXPECT_GT(r.mesh.mesh.faces.size(), 100u);
  // The planner kept the hand above the table the frame shows, not another plane of the heap.
  ASSERT_TRUE(r.grasp_input.support_W.has_value());
  const Plane& table = *r.grasp_input.support_W;
  EXPECT_GT(table.normal.z(), std::cos(2.0 * M_PI / 180.0));
  const Eigen::Vector3d under_object = r.plan.best().X_WG.translation();
  const Eigen::Vector3d true_table(under_object.x(), under_object.y(), sim::Environment{}.table_center_W.z());
  EXPECT_NEAR(table.signedDistance(true_table), 0.0, 0.008);
  const eval::PipelineSceneResult& s = run.score;
  EXPECT_FALSE(s.object_id.empty());
  EXPECT_GE(s.f1, 0.8);
  ASSERT_TRUE(s.shape.has_value());
  EXPECT_LE(s.completion_mm, 15.0);
  EXPECT_TRUE(run.result.lifted) << run.result.message;
  EXPECT_TRUE(s.lifted);
  EXPECT_GE(s.object_rise_m, 0.05);
  EXPECT_EQ(s.attempts, static_cast<int>(run.result.attempts.size()));
  EXPECT_GT(run.result.seconds(), 0.0);
}

}  // namespace
}  // namespace nudge
