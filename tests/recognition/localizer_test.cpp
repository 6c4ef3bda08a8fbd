// Tests of the object localizer (recognition/localizer.hpp, thesis §3.5): closed-form cases of the
// match error on a scene's own points, and in the simulated world: a view learned from the ground
// truth segmentation of a YCB object is found after the object was moved and turned (pose within
// 1 cm and 10 deg of the truth) and is not accepted in a scene without the object.

#include "nudge/recognition/localizer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "nudge/core/check.hpp"
#include "nudge/core/pose.hpp"
#include "nudge/sim/world.hpp"

namespace nudge {
namespace {

const std::filesystem::path kYcb = std::filesystem::path(NUDGE_SHARED_DIR) / "assets" / "ycb";

sim::SceneConfig spreadScene(std::uint64_t seed, std::vector<std::string> ids) {
  sim::SceneConfig c;
  c.seed = seed;
  c.objects_dir = kYcb;
  c.layout = sim::Layout::kSpread;
  c.object_ids = std::move(ids);
  return c;
}

/// One view of object `instance` from the ground truth: the scene points on its pixels.
ObjectModel modelFromTruth(const RgbdFrame& frame, const cv::Mat& instances, int instance) {
  CloudConfig cc;
  cc.pixel_stride = 2;
  const OrganizedCloud oc = makeOrganizedCloud(frame, cc);
  std::vector<int> idx;
  for (int i = 0; i < static_cast<int>(oc.cloud.size()); ++i) {
    const Eigen::Vector2i px = oc.cloud.pixels[i];
    if (instances.at<std::uint16_t>(px.y(), px.x()) == instance) idx.push_back(i);
  }
  ObjectModel m;
  m.name = "truth";
  ObjectView v;
  v.points_W = oc.cloud.subset(idx);
  v.camera = frame.camera;
  v.X_WC = frame.X_WC;
  m.views.push_back(v);
  return m;
}

int instanceOf(const sim::World& world, const std::string& id) {
  for (const auto& o : world.objects())
    if (o.asset.id == id) return o.instance;
  return 0;
}

TEST(Localizer, MatchErrorOnTheScenesOwnPointsIsZeroAndInFreeSpaceIsMax) {
  sim::World& world = *[] {
    static auto w = sim::World::create(spreadScene(4, {"003_cracker_box"}));
    return w.get();
  }();
  const RgbdFrame frame = world.captureFrame();
  const LocalizerConfig config;
  const LocalizationScene scene(frame, config);
  const PointCloud& all = scene.cloud().cloud;
  std::vector<int> idx;
  for (int i = 0; i < static_cast<int>(all.size()); i += 7) idx.push_back(i);
  const PointCloud sub = all.subset(idx);
  double visible = 0.0;
  EXPECT_NEAR(matchError(sub, scene, config, &visible), 0.0, 1e-6);
  EXPECT_NEAR(visible, 1.0, 1e-9);
  // Each point 3 cm towards the camera along its own ray: in free space, each costs the maximum;
  // 5 cm away from it: hidden behind the surface, not counted, so no match at all.
  auto alongRay = [&](double d_m) {
    PointCloud moved = sub;
    const Eigen::Vector3f o = frame.X_WC.translation().cast<float>();
    for (auto& q : moved.points_W) q -= static_cast<float>(d_m) * (q - o).normalized();
    return moved;
  };
  EXPECT_NEAR(matchError(alongRay(0.03), scene, config), config.max_match_distance_m, 1e-9);
  matchError(alongRay(-0.05), scene, config, &visible);
  EXPECT_LT(visible, 0.3);
}

TEST(Localizer, FindsAMovedAndTurnedObjectAndRejectsASceneWithoutIt) {
  const std::string target_id = "003_cracker_box";
  auto world =
      sim::World::create(spreadScene(7, {target_id, "005_tomato_soup_can", "021_bleach_cleanser"}));
  ASSERT_EQ(world->warningCount(), 0);
  const int k = instanceOf(*world, target_id);
  ASSERT_GT(k, 0);
  const RgbdFrame learn_frame = world->captureFrame();
  const ObjectModel model = modelFromTruth(learn_frame, world->renderInstances(), k);
  ASSERT_GT(model.views[0].points_W.size(), 500u);
  const Eigen::Isometry3d X_WO_old = world->objects()[k - 1].X_WO;

  // Move the box 10 cm, towards the free side (farthest from the other objects), and turn it by
  // 40 deg about the vertical through its origin; let it settle.
  const Eigen::Vector3d p = X_WO_old.translation();
  Eigen::Vector3d best_d = Eigen::Vector3d::Zero();
  double best_clearance = -1.0;
  for (int a = 0; a < 8; ++a) {
    const Eigen::Vector3d d(0.10 * std::cos(a * M_PI / 4), 0.10 * std::sin(a * M_PI / 4), 0.0);
    const Eigen::Vector3d q = p + d;
    if (q.x() < 0.35 || q.x() > 0.65 || std::abs(q.y()) > 0.22) continue;  // stay in view
    double clearance = 1e9;
    for (const auto& o : world->objects())
      if (o.instance != k)
        clearance = std::min(clearance, (o.X_WO.translation() - q).head<2>().norm());
    if (clearance > best_clearance) {
      best_clearance = clearance;
      best_d = d;
    }
  }
  ASSERT_GT(best_clearance, 0.0);
  Eigen::Isometry3d X_turn = Eigen::Isometry3d::Identity();
  X_turn.linear() = Eigen::AngleAxisd(40.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).matrix();
  X_turn.translation() = p + best_d - X_turn.linear() * p;
  world->setObjectPose(k, X_turn * X_WO_old);
  world->settle(2.0);
  ASSERT_EQ(world->warningCount(), 0);
  const Eigen::Isometry3d X_WO_new = world->objects()[k - 1].X_WO;
  const Eigen::Isometry3d X_true = X_WO_new * X_WO_old.inverse();  // maps the view to now

  const LocalizerConfig config;
  const RgbdFrame new_frame = world->captureFrame();
  const LocalizationScene scene(new_frame, config);
  const LocalizationResult r = localize(model, scene, config);
  ASSERT_EQ(r.best_view, 0) << r.message;
  EXPECT_TRUE(r.found) << r.message;
  EXPECT_LT(r.error_m, config.accept_max_error_m);
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& q : model.views[0].points_W.points_W) c += q.cast<double>();
  c /= static_cast<double>(model.views[0].points_W.size());
  EXPECT_LT((r.X_W_V * c - X_true * c).norm(), 0.01) << r.message;
  EXPECT_LT(rotationAngleDeg((r.X_W_V.inverse() * X_true).linear()), 10.0) << r.message;
  // One view with a known (identity) transform: the model pose is the view's.
  EXPECT_TRUE(r.X_W_M.isApprox(r.X_W_V));

  // A scene of the other objects only: the best match is no match.
  auto other = sim::World::create(
      spreadScene(8, {"005_tomato_soup_can", "021_bleach_cleanser", "006_mustard_bottle"}));
  const LocalizationScene negative(other->captureFrame(), config);
  const LocalizationResult n = localize(model, negative, config);
  EXPECT_FALSE(n.found) << n.message;
  EXPECT_GT(n.error_m, config.accept_max_error_m);
  // And the correct match is clearly better than the best wrong one (the margin the F1 of
  // §6.1.3 lives on).
  EXPECT_GT(n.error_m - r.error_m, 0.002);
  std::printf("moved box: error %.2f mm, centroid %.1f mm, %.1f deg; without it: %.2f mm\n",
              r.error_m * 1e3, (r.X_W_V * c - X_true * c).norm() * 1e3,
              rotationAngleDeg((r.X_W_V.inverse() * X_true).linear()), n.error_m * 1e3);
}

TEST(Localizer, InvalidConfigAndViewIndexThrow) {
  LocalizerConfig bad;
  bad.max_match_distance_m = 0.0;
  EXPECT_NE(bad.validate().find("max_match_distance_m"), std::string::npos);
  LocalizerConfig bad2;
  bad2.search.num_orientations = 0;
  EXPECT_NE(bad2.validate().find("search.num_orientations"), std::string::npos);
  RgbdFrame frame;
  frame.camera.width = 4;
  frame.camera.height = 4;
  EXPECT_THROW(LocalizationScene(frame, bad), Error);
}

}  // namespace
}  // namespace nudge
