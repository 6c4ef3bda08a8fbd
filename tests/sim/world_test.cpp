// The simulated world: determinism, sensors against closed-form geometry, ground truth against
// the meshes, physics of the hand, calibration error. Every world must raise zero MuJoCo warnings.

#include "nudge/sim/world.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <unistd.h>
#include <opencv2/core.hpp>

#include "nudge/core/check.hpp"
#include "nudge/core/triangle_mesh.hpp"
#include "nudge/core/pose.hpp"
#include "nudge/sim/object_set.hpp"
#include "nudge/sim/sensor_noise.hpp"
#include "nudge/sim/sim_robot.hpp"
#include "support/shared_paths.hpp"

namespace nudge::sim {
namespace {

SceneConfig ycbScene(std::uint64_t seed, int count) {
  SceneConfig c;
  c.seed = seed;
  c.objects_dir = test::ycbDir();
  c.count = count;
  return c;
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

TEST(World, SameSeedGivesIdenticalSceneAndFrames) {
  auto a = World::create(ycbScene(3, 4));
  auto b = World::create(ycbScene(3, 4));
  ASSERT_EQ(a->objects().size(), b->objects().size());
  for (size_t k = 0; k < a->objects().size(); ++k) {
    EXPECT_EQ(a->objects()[k].asset.id, b->objects()[k].asset.id);
    EXPECT_TRUE(a->objects()[k].X_WO.isApprox(b->objects()[k].X_WO, 0.0));
  }
  const RgbdFrame fa = a->captureFrame(), fb = b->captureFrame();
  EXPECT_EQ(cv::norm(fa.color, fb.color, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(fa.depth_m, fb.depth_m, cv::NORM_INF), 0.0);
  // Two captures of the static scene differ (sensor noise), as with a real camera.
  const RgbdFrame fa2 = a->captureFrame();
  EXPECT_GT(cv::norm(fa.color, fa2.color, cv::NORM_L1), 0.0);
  EXPECT_EQ(a->warningCount(), 0);
}

TEST(World, DifferentSeedsGiveDifferentScenes) {
  auto a = World::create(ycbScene(1, 3));
  auto b = World::create(ycbScene(2, 3));
  const auto oa = a->objects(), ob = b->objects();
  bool differ = oa[0].asset.id != ob[0].asset.id ||
                (oa[0].X_WO.translation() - ob[0].X_WO.translation()).norm() > 1e-3;
  EXPECT_TRUE(differ);
  EXPECT_NE(a->environment().light_dir_W, b->environment().light_dir_W);
}

// The table top is the plane z = table height: ideal depth must hit it exactly, the rgbd sensor
// model must scatter around it with its stated axial noise.
TEST(World, DepthOfTheTablePlaneMatchesGeometryAndNoiseModel) {
  auto world = World::create(ycbScene(5, 2));
  const CameraModel cam = world->cameraModel();
  const Eigen::Isometry3d X_WC = world->cameraPose();
  cv::Mat color, ideal;
  world->renderIdeal(0, &color, &ideal);
  const cv::Mat inst = world->renderInstances();
  const double table_z = world->environment().table_center_W.z();
  const Eigen::Vector3d table_c = world->environment().table_center_W;
  const Eigen::Vector2d half = world->environment().table_half_size_m;
  std::vector<double> ideal_err, noisy_err;
  std::vector<RgbdFrame> frames;
  for (int i = 0; i < 3; ++i) frames.push_back(world->captureFrame());
  int invalid = 0, table_pixels = 0;
  for (int v = 10; v < cam.height - 10; v += 3)
    for (int u = 10; u < cam.width - 10; u += 3) {
      if (inst.at<uint16_t>(v, u) != 0) continue;
      // Ray through the pixel intersected with the table plane, in closed form.
      const Eigen::Vector3d ray_W = X_WC.linear() * cam.backProject(u, v, 1.0);
      const double s = (table_z - X_WC.translation().z()) / ray_W.z();
      if (s <= 0) continue;
      const Eigen::Vector3d hit = X_WC.translation() + s * ray_W;
      if (std::abs(hit.x() - table_c.x()) > half.x() - 0.03 ||
          std::abs(hit.y() - table_c.y()) > half.y() - 0.03)
        continue;
      const double z_true = s;  // depth along the optical axis: ray has z_C = 1
      const float z_ideal = ideal.at<float>(v, u);
      if (std::abs(z_ideal - z_true) > 0.02) continue;  // an object's shadow edge or the hand
      ++table_pixels;
      ideal_err.push_back(std::abs(z_ideal - z_true));
      for (const RgbdFrame& f : frames) {
        const float z = f.depth_m.at<float>(v, u);
        if (z <= 0) {
          ++invalid;
          continue;
        }
        noisy_err.push_back(z - z_true);
      }
    }
  ASSERT_GT(table_pixels, 3000);
  // Rendering: 24-bit depth buffer over [0.1, 6] m resolves far below a millimetre here.
  EXPECT_LT(median(ideal_err), 2e-4);
  // Sensor: unbiased, with the axial sigma of the model at this range (quantization included).
  double mean = 0, sq = 0;
  for (double e : noisy_err) mean += e, sq += e * e;
  mean /= noisy_err.size();
  const double sd = std::sqrt(sq / noisy_err.size() - mean * mean);
  RgbdDepthConfig model;
  const double sigma = axialSigma(model, 0.75, 0.0);
  EXPECT_LT(std::abs(mean), 1.5e-3);
  EXPECT_GT(sd, 0.5 * sigma);
  EXPECT_LT(sd, 3.0 * sigma + 1e-3);
  EXPECT_LT(static_cast<double>(invalid) / (3.0 * table_pixels), 0.03);
}

// Ground-truth instances against the object meshes: a visible vertex projects onto its object.
TEST(World, InstanceMaskAgreesWithProjectedMeshes) {
  auto world = World::create(ycbScene(7, 5));
  const CameraModel cam = world->cameraModel();
  const Eigen::Isometry3d X_CW = world->cameraPose().inverse();
  cv::Mat color, depth;
  world->renderIdeal(0, &color, &depth);
  const cv::Mat inst = world->renderInstances();
  for (const GroundTruthObject& o : world->objects()) {
    const TriangleMesh mesh = readObj(o.asset.visual);
    int visible = 0, agree = 0;
    for (size_t i = 0; i < mesh.vertices.size(); i += 7) {
      const Eigen::Vector3d p_C = X_CW * (o.X_WO * mesh.vertices[i]);
      const auto uv = cam.project(p_C);
      if (!uv || !cam.contains(*uv)) continue;
      const int u = static_cast<int>(std::lround(uv->x())), v = static_cast<int>(std::lround(uv->y()));
      if (u < 1 || v < 1 || u >= cam.width - 1 || v >= cam.height - 1) continue;
      // Visible: the rendered depth at its pixel is the vertex's own depth.
      if (std::abs(depth.at<float>(v, u) - p_C.z()) > 0.002) continue;
      ++visible;
      if (inst.at<uint16_t>(v, u) == o.instance) ++agree;
    }
    if (visible < 50) continue;  // hidden under others
    EXPECT_GT(static_cast<double>(agree) / visible, 0.95) << o.asset.id;
  }
}

TEST(World, EveryYcbObjectLoadsWithoutWarningsAndSettles) {
  const auto set = loadObjectSet(test::ycbDir());
  ASSERT_EQ(set.size(), 20u);
  for (const ObjectAsset& a : set) {
    SceneConfig c = ycbScene(11, 1);
    c.object_ids = {a.id};
    c.layout = Layout::kSpread;
    auto world = World::create(c);
    EXPECT_EQ(world->warningCount(), 0) << a.id;
    EXPECT_TRUE(world->settleReport().removed.empty()) << a.id;
    ASSERT_EQ(world->objects().size(), 1u);
    EXPECT_TRUE(world->objects()[0].on_table) << a.id;
    const Eigen::Isometry3d before = world->objects()[0].X_WO;
    world->step(500);  // 1 s more: a settled object stays where it is
    const Eigen::Isometry3d after = world->objects()[0].X_WO;
    EXPECT_LT((after.translation() - before.translation()).norm(), 0.002) << a.id;
  }
}

TEST(World, HeapObjectsTouchAndStayOnTheTable) {
  auto world = World::create(ycbScene(2, 8));
  const auto objects = world->objects();
  ASSERT_EQ(objects.size(), 8u);
  int on_table = 0;
  for (const auto& o : objects) on_table += o.on_table;
  EXPECT_GE(on_table, 7);
  // A heap: object centres are close together (within a 35 cm disc around the heap centre).
  const Eigen::Vector3d c = world->environment().heap_center_W;
  int near = 0;
  for (const auto& o : objects)
    if (o.on_table && (o.X_WO * (0.5 * (o.asset.bbox_min + o.asset.bbox_max)) - c).head<2>().norm() < 0.35)
      ++near;
  EXPECT_GE(near, 6);
  EXPECT_EQ(world->warningCount(), 0);
}

// GroundTruthObject::lowest_z_W, by which the evaluations measure a lift: an object resting on
// the table has it at the table top; put elsewhere, it is the lowest vertex of its visual mesh at
// that pose (the collision pieces approximate the same surface).
TEST(World, LowestPointIsOnTheTableAndFollowsThePose) {
  SceneConfig c = ycbScene(3, 3);
  c.layout = Layout::kSpread;
  auto world = World::create(c);
  const double table_z = world->environment().table_center_W.z();
  for (const GroundTruthObject& o : world->objects()) {
    ASSERT_TRUE(o.on_table) << o.asset.id;
    EXPECT_NEAR(o.lowest_z_W, table_z, 0.004) << o.asset.id;
  }
  const GroundTruthObject o = world->objects().front();
  const TriangleMesh visual = readObj(o.asset.visual);
  Eigen::Isometry3d X = o.X_WO;
  X.translation().z() += 0.10;
  X.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix() * X.linear();
  world->setObjectPose(o.instance, X);
  double lowest = 1e9;
  for (const Eigen::Vector3d& v : visual.vertices) lowest = std::min(lowest, (X * v).z());
  EXPECT_NEAR(world->objects().front().lowest_z_W, lowest, 0.003) << o.asset.id;
  EXPECT_EQ(world->warningCount(), 0);
}

TEST(World, BelievedAndTrueHandPoseDifferByTheConfiguredError) {
  SceneConfig c = ycbScene(4, 1);
  c.calibration_error_m = 0.012;
  c.calibration_error_deg = 2.5;
  auto world = World::create(c);
  SimRobot robot(*world);
  const Eigen::Isometry3d believed = robot.sense().X_WG;
  const Eigen::Isometry3d truth = world->trueHandPose();
  EXPECT_NEAR((believed.translation() - truth.translation()).norm(), 0.012, 1e-9);
  EXPECT_NEAR(rotationAngleDeg(truth.linear().transpose() * believed.linear()), 2.5, 1e-6);
  // Zero error is allowed and gives identical poses.
  c.calibration_error_m = 0;
  c.calibration_error_deg = 0;
  auto exact = World::create(c);
  SimRobot exact_robot(*exact);
  EXPECT_TRUE(exact_robot.sense().X_WG.isApprox(exact->trueHandPose(), 1e-12));
}

// A calibration seed changes the error's direction, not its size, and nothing else of the scene.
TEST(World, CalibrationSeedChangesOnlyTheErrorDirection) {
  SceneConfig c = ycbScene(4, 2);
  c.layout = Layout::kSpread;
  auto a = World::create(c);
  c.calibration_seed = 77;
  auto b = World::create(c);
  ASSERT_EQ(a->objects().size(), b->objects().size());
  for (size_t k = 0; k < a->objects().size(); ++k)
    EXPECT_TRUE(a->objects()[k].X_WO.isApprox(b->objects()[k].X_WO, 0.0));
  EXPECT_NEAR(b->calibrationError().translation().norm(), c.calibration_error_m, 1e-12);
  EXPECT_GT((a->calibrationError().translation() - b->calibrationError().translation()).norm(),
            1e-3);
}

// A straight push of the hand against a light box moves it and the wrist sensor feels it.
TEST(World, PushingALightBoxMovesItAndRegistersAForce) {
  SceneConfig c = ycbScene(6, 1);
  c.object_ids = {"009_gelatin_box"};
  c.layout = Layout::kSpread;
  c.calibration_error_m = 0;
  c.calibration_error_deg = 0;
  auto world = World::create(c);
  SimRobot robot(*world);
  const GroundTruthObject box = world->objects()[0];
  const Eigen::Vector3d centre = box.X_WO * (0.5 * (box.asset.bbox_min + box.asset.bbox_max));
  // Fingers down, closed; start 10 cm behind the box (-x), 2 cm above the table; push 15 cm.
  Eigen::Isometry3d X = world->environment().hand_park_W;
  robot.setGripper(0.0);
  X.translation() = centre + Eigen::Vector3d(-0.10, 0, 0.10);
  ASSERT_EQ(robot.moveLinear({X, 0.2}, {}, 1.0).status, robot::MoveStatus::kReached);
  X.translation().z() = world->environment().table_center_W.z() + 0.015 + 0.014;
  ASSERT_EQ(robot.moveLinear({X, 0.1}, {}, 1.0).status, robot::MoveStatus::kReached);
  EXPECT_TRUE(world->objectsTouchingHand().empty()) << "the hand is 10 cm from the box";
  X.translation().x() += 0.15;
  int frames = 0, touching = 0, first_touch = -1;
  const robot::MoveResult push = robot.moveLinear(
      {X, 0.08},
      [&](const robot::Proprioception&) {
        const std::vector<int> t = world->objectsTouchingHand();
        if (t == std::vector<int>{box.instance}) {
          ++touching;
          if (first_touch < 0) first_touch = frames;
        }
        ++frames;
        return true;
      },
      1.0 / 30.0);
  EXPECT_EQ(push.status, robot::MoveStatus::kReached);
  EXPECT_GT(push.peak_force_N, 0.3);
  // The fingers reach the box only after a few centimetres, then push it along.
  EXPECT_GT(first_touch, frames / 10) << first_touch << " of " << frames << " frames";
  EXPECT_GT(touching, frames / 6) << touching << " of " << frames << " frames";
  world->settle(2.0);
  const Eigen::Isometry3d moved = world->objects()[0].X_WO;
  EXPECT_GT(moved.translation().x() - box.X_WO.translation().x(), 0.03);
  EXPECT_EQ(world->warningCount(), 0);
}

// An object that falls off the table is parked out of view before it reaches the floor, and the
// others stay where they were. The cracker box of YCB heap seed 9, pushed over the near edge,
// used to hit the floor and the robot's base and end the pipeline with MuJoCo's "Nan, Inf or
// huge value in QACC" a second later.
TEST(World, AnObjectThatFallsOffTheTableIsParkedOutOfView) {
  SceneConfig c = ycbScene(6, 2);
  c.object_ids = {"003_cracker_box", "009_gelatin_box"};
  c.layout = Layout::kSpread;
  auto world = World::create(c);
  ASSERT_TRUE(world->objects()[0].on_table);
  const Eigen::Isometry3d other = world->objects()[1].X_WO;
  // 5 cm beyond the near edge, 5 cm above the table top: it falls to the floor.
  const Environment& env = world->environment();
  Eigen::Isometry3d X = world->objects()[0].X_WO;
  X.translation().x() = env.table_center_W.x() - env.table_half_size_m.x() - 0.15;
  X.translation().z() = env.table_center_W.z() + 0.05;
  world->setObjectPose(1, X);
  const double t0 = world->time();
  world->step(static_cast<int>(0.3 / world->timestep()));  // falls 44 cm in 0.3 s
  const GroundTruthObject box = world->objects()[0];
  EXPECT_FALSE(box.on_table);
  EXPECT_LT(box.X_WO.translation().x(), -2.0) << "parked far behind the robot";
  world->step(static_cast<int>(1.0 / world->timestep()));
  EXPECT_LT((world->objects()[0].X_WO.translation() - box.X_WO.translation()).norm(), 0.1)
      << "and it stays there (dropped from 5 cm onto the floor)";
  EXPECT_LT((world->objects()[1].X_WO.translation() - other.translation()).norm(), 0.005);
  EXPECT_TRUE(world->objects()[1].on_table);
  EXPECT_GT(world->time() - t0, 1.2);
  EXPECT_EQ(world->warningCount(), 0);
  // Put back on the table, it is in play again: falling a second time parks it again.
  Eigen::Isometry3d back = box.X_WO;
  back.translation() = Eigen::Vector3d(env.table_center_W.x() + env.table_half_size_m.x() + 0.15,
                                       0.0, env.table_center_W.z() + 0.05);
  world->setObjectPose(1, back);
  world->step(static_cast<int>(0.3 / world->timestep()));
  EXPECT_LT(world->objects()[0].X_WO.translation().x(), -2.0);
}

TEST(World, ForceThresholdStopsAMoveOnContact) {
  SceneConfig c = ycbScene(6, 1);
  c.object_ids = {"003_cracker_box"};
  c.layout = Layout::kSpread;
  auto world = World::create(c);
  SimRobot robot(*world);
  const GroundTruthObject box = world->objects()[0];
  const Eigen::Vector3d centre = box.X_WO * (0.5 * (box.asset.bbox_min + box.asset.bbox_max));
  Eigen::Isometry3d X = world->environment().hand_park_W;
  X.translation() = centre + Eigen::Vector3d(0, 0, 0.35);
  ASSERT_EQ(robot.moveLinear({X, 0.25}, {}, 1.0).status, robot::MoveStatus::kReached);
  // Straight down onto the box top: the move must stop on contact, not go through.
  robot::LinearMove down{X, 0.05};
  down.X_WG_target.translation().z() = world->environment().table_center_W.z() + 0.02;
  down.max_force_N = 4.0;
  const robot::MoveResult r = robot.moveLinear(down, {}, 1.0);
  EXPECT_EQ(r.status, robot::MoveStatus::kContact) << r.message;
  double zmax = box.X_WO.translation().z() + box.asset.bbox_max.z();
  EXPECT_GT(world->trueHandPose().translation().z() + 0.015, zmax - 0.03);
}

TEST(World, StereoDepthOfTheTexturedTableWithinStatedError) {
  SceneConfig c = ycbScene(8, 2);
  c.depth = DepthMode::kStereo;
  auto world = World::create(c);
  cv::Mat color, ideal;
  world->renderIdeal(0, &color, &ideal);
  const cv::Mat inst = world->renderInstances();
  const RgbdFrame f = world->captureFrame();
  std::vector<double> rel;
  int valid = 0, total = 0;
  for (int v = 40; v < f.depth_m.rows - 40; v += 2)
    for (int u = 120; u < f.depth_m.cols - 40; u += 2) {
      if (inst.at<uint16_t>(v, u) != 0 || ideal.at<float>(v, u) <= 0) continue;
      ++total;
      const float z = f.depth_m.at<float>(v, u);
      if (z <= 0) continue;
      ++valid;
      rel.push_back(std::abs(z - ideal.at<float>(v, u)) / ideal.at<float>(v, u));
    }
  ASSERT_GT(total, 5000);
  EXPECT_GT(static_cast<double>(valid) / total, 0.7);
  // SGBM with subpixel disparities: 1.5 % median relative error at 0.6–1 m on the table texture.
  EXPECT_LT(median(rel), 0.015);
}

TEST(World, BadConfigurationsAreRejectedWithAClearError) {
  SceneConfig c;
  c.count = 0;
  EXPECT_THROW(World::create(c), Error);
  c.count = 1000;
  EXPECT_THROW(World::create(c), Error);
  c = SceneConfig{};
  c.objects_dir = "/nonexistent/objects";
  try {
    World::create(c);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/objects"), std::string::npos);
  }
}

}  // namespace
}  // namespace nudge::sim

namespace nudge::sim {
namespace {

// The embedded default: 100 seeds of procedural objects compile in MuJoCo without a warning,
// and a few of them build a heap that stays on the table.
TEST(World, ProceduralObjectSetsCompileFor100SeedsAndSettle) {
  // 100 sets are ~400 MB of generated meshes: keep them out of the user's cache.
  const std::filesystem::path cache =
      std::filesystem::temp_directory_path() / ("nudge-cache-" + std::to_string(::getpid()));
  const char* old = std::getenv("XDG_CACHE_HOME");
  const std::string saved = old ? old : "";
  ::setenv("XDG_CACHE_HOME", cache.c_str(), 1);
  for (std::uint64_t seed = 1; seed <= 100; ++seed) {
    SceneConfig c;
    c.seed = seed;
    c.count = 6;
    c.build_layout = false;
    auto world = World::create(c);
    EXPECT_EQ(world->warningCount(), 0) << "seed " << seed;
    EXPECT_EQ(world->objects().size(), 6u);
  }
  for (std::uint64_t seed : {1, 2, 3}) {
    SceneConfig c;
    c.seed = seed;
    auto world = World::create(c);
    int on_table = 0;
    for (const auto& o : world->objects()) on_table += o.on_table;
    EXPECT_GE(on_table, 7) << "seed " << seed;
    EXPECT_EQ(world->warningCount(), 0);
  }
  std::filesystem::remove_all(cache);
  if (old) {
    ::setenv("XDG_CACHE_HOME", saved.c_str(), 1);
  } else {
    ::unsetenv("XDG_CACHE_HOME");
  }
}

}  // namespace
}  // namespace nudge::sim

namespace nudge::sim {
namespace {

// The head moves at its own pace and then points the optical axis at the commanded point.
TEST(World, HeadLooksAtACommandedPointAndTheGripperOpensToAWidth) {
  SceneConfig c = ycbScene(9, 1);
  c.layout = Layout::kSpread;
  auto world = World::create(c);
  SimRobot robot(*world);
  SimCamera camera(*world);
  const Eigen::Vector3d target = world->environment().heap_center_W + Eigen::Vector3d(0.1, 0.15, 0);
  const Eigen::Isometry3d before = camera.capture().X_WC;
  robot.lookAt(target);
  robot.wait(0.05);
  const Eigen::Isometry3d moving = camera.capture().X_WC;
  EXPECT_FALSE(moving.isApprox(before, 1e-9));  // it has started to move ...
  robot.wait(2.0);
  const RgbdFrame f = camera.capture();
  const auto uv = f.camera.project(f.X_WC.inverse() * target);
  ASSERT_TRUE(uv.has_value());
  EXPECT_NEAR(uv->x(), f.camera.cx, 0.5);  // ... and arrived
  EXPECT_NEAR(uv->y(), f.camera.cy, 0.5);
  EXPECT_NEAR(robot.setGripper(0.06), 0.06, 0.001);
  EXPECT_NEAR(robot.sense().gripper_width_m, 0.06, 0.001);
  EXPECT_NEAR(robot.setGripper(0.0), 0.0, 0.001);
  EXPECT_NEAR(robot.maxGripperWidth(), 0.10, 1e-12);
}

}  // namespace
}  // namespace nudge::sim
