// Tests of the object localizer (recognition/localizer.hpp, thesis §3.5): closed-form cases of the
// match error on a scene's own points, and in the simulated world: a view learned from the ground
// truth segmentation of a YCB object is found after the object was moved and turned (pose within
// 1 cm and 10 deg of the truth) and is not accepted in a scene without the object; a view of a
// bottle standing matches it lying (tipped states), and a view of it lying finds it standing in
// the resting state of another view (resting states); a face laid onto the table, turned away
// from the camera or sunk into the table contradicts the support.

#include "nudge/recognition/localizer.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "nudge/core/check.hpp"
#include "nudge/core/pose.hpp"
#include "nudge/geometry/normals.hpp"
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

/// YCB spread seed 7: the mustard bottle standing, the soup can and the bleach bottle.
std::unique_ptr<sim::World> mustardScene() {
  return sim::World::create(
      spreadScene(7, {"006_mustard_bottle", "005_tomato_soup_can", "021_bleach_cleanser"}));
}

/// Lays object `k` (a bottle standing upright) on its side: 90 deg about its own x axis (its y
/// extent becomes the height), its centre 8 cm towards the table centre, resting on the table.
/// Returns its pose after settling.
Eigen::Isometry3d layOnSide(sim::World& world, int k) {
  const sim::GroundTruthObject o = world.objects()[static_cast<std::size_t>(k - 1)];
  const Eigen::Vector3d c_O = 0.5 * (o.asset.bbox_min + o.asset.bbox_max);
  const Eigen::Vector3d half = 0.5 * o.asset.extent();
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(M_PI / 2, o.X_WO.linear().col(0)).toRotationMatrix() * o.X_WO.linear();
  const Eigen::Vector3d c_old = o.X_WO * c_O;
  const Eigen::Vector3d towards = (Eigen::Vector3d(0.5, 0.0, 0.0) - c_old).normalized();
  Eigen::Vector3d c_new = c_old + 0.08 * Eigen::Vector3d(towards.x(), towards.y(), 0.0);
  c_new.z() = world.environment().table_center_W.z() + half.y() + 0.003;
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = R;
  X.translation() = c_new - R * c_O;
  world.setObjectPose(k, X);
  world.settle(2.0);
  EXPECT_EQ(world.warningCount(), 0);
  const Eigen::Isometry3d X_new = world.objects()[static_cast<std::size_t>(k - 1)].X_WO;
  EXPECT_LT(std::abs(X_new.linear().col(2).z()), 0.2) << "lying";
  return X_new;
}

/// Angle between the up directions that two maps of a view give it [deg]: 0 when both leave the
/// object in the same resting state, whatever their turn about the vertical.
double tiltBetweenDeg(const Eigen::Isometry3d& A, const Eigen::Isometry3d& B) {
  const Eigen::Vector3d a = A.linear().transpose() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d b = B.linear().transpose() * Eigen::Vector3d::UnitZ();
  return std::acos(std::clamp(a.dot(b), -1.0, 1.0)) * 180.0 / M_PI;
}

/// Centroid of a view's points.
Eigen::Vector3d centroidOf(const PointCloud& c) {
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  for (const auto& q : c.points_W) m += q.cast<double>();
  return m / static_cast<double>(c.size());
}

TEST(Localizer, MatchErrorOnTheScenesOwnPointsIsZeroAndInFreeSpaceIsMax) {
  sim::World& world = *[] {
    static auto w = sim::World::create(spreadScene(4, {"003_cracker_box"}));
    return w.get();
  }();
  const RgbdFrame frame = world.captureFrame();
  // The depth tests alone: the scene's own points include the floor below the table, which the
  // support test (next test) counts as inside the table.
  LocalizerConfig config;
  config.below_support_margin_m = -1.0;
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

/// The scene points within 4 cm of the table point nearest the image centre's ray, with normals
/// (k nearest neighbours) facing the camera: a flat face of the table's colour and texture.
PointCloud tablePatch(const LocalizationScene& scene, const RgbdFrame& frame) {
  const PointCloud& all = scene.cloud().cloud;
  const Eigen::Vector4d& plane = scene.supportPlane();
  int centre = -1;
  double best = 1e9;
  for (int i = 0; i < static_cast<int>(all.size()); ++i) {
    const Eigen::Vector3d q = all.points_W[i].cast<double>();
    if (std::abs(plane.head<3>().dot(q) + plane[3]) > 0.003) continue;  // on the table only
    const double d = (all.pixels[i].cast<double>() - Eigen::Vector2d(320, 300)).norm();
    if (d < best) best = d, centre = i;
  }
  std::vector<int> idx;
  for (int i = 0; i < static_cast<int>(all.size()); ++i) {
    const Eigen::Vector3d q = all.points_W[i].cast<double>();
    if ((q - all.points_W[centre].cast<double>()).norm() < 0.04 &&
        std::abs(plane.head<3>().dot(q) + plane[3]) < 0.005)
      idx.push_back(i);
  }
  PointCloud patch = all.subset(idx);
  KnnNormalConfig nc;
  nc.viewpoint_W = frame.X_WC.translation();
  patch.normals_W = estimateKnnNormals(patch, nc).normals_W;
  return patch;
}

// The support tests of the match error, closed form on a flat patch of the table: the patch as
// it lies (its inside below the table: a face cannot lie on the table with its outside up), the
// patch turned upside down (every point faces away from the camera: hidden by the object's own
// body), and the bare points 3 cm below the table (inside it, though the camera cannot see them).
TEST(Localizer, AFaceOnTheTableAndPointsInsideItContradictTheSupport) {
  sim::World& world = *[] {
    static auto w = sim::World::create(spreadScene(4, {"003_cracker_box"}));
    return w.get();
  }();
  const RgbdFrame frame = world.captureFrame();
  const LocalizerConfig config;
  const LocalizationScene scene(frame, config);
  const Eigen::Vector4d& plane = scene.supportPlane();
  ASSERT_GT(plane.head<3>().dot(Eigen::Vector3d::UnitZ()), 0.99) << "a level table, normal up";
  const PointCloud patch = tablePatch(scene, frame);
  ASSERT_GT(patch.size(), 100u);
  double visible = 0.0;
  // Without normals the points are on the table's own surface: a perfect match.
  PointCloud bare = patch;
  bare.normals_W.clear();
  EXPECT_LT(matchError(bare, scene, config, &visible), 0.001);
  EXPECT_GT(visible, 0.99);
  // With the normals facing the camera (up), the inside is 1.5 cm below the table everywhere.
  EXPECT_NEAR(matchError(patch, scene, config, &visible), config.max_match_distance_m, 1e-9);
  EXPECT_GT(visible, 0.99);
  // Upside down: seen from behind, nothing counts, so no match.
  PointCloud flipped = patch;
  for (auto& n : flipped.normals_W) n = -n;
  EXPECT_NEAR(matchError(flipped, scene, config, &visible), config.max_match_distance_m, 1e-9);
  EXPECT_LT(visible, 0.05);
  // Bare points 3 cm below the table: hidden from the camera, but inside the table.
  PointCloud below = bare;
  for (auto& q : below.points_W) q -= 0.03f * plane.head<3>().cast<float>();
  EXPECT_NEAR(matchError(below, scene, config, &visible), config.max_match_distance_m, 1e-9);
  EXPECT_GT(visible, 0.99);
  // The test off: the points below are hidden, not counted.
  LocalizerConfig off = config;
  off.below_support_margin_m = -1.0;
  const LocalizationScene scene_off(frame, off);
  matchError(below, scene_off, off, &visible);
  EXPECT_LT(visible, 0.05);
}

// A flat patch of the table learned as an "object" view is not found on the table it came
// from: every pose that lays it onto the table has its inside below the table or its face
// turned away. With the view's normals off the localizer finds it there, well below the
// acceptance threshold -- the false positive of `nudge eval recognition` that a box's wooden
// side or a can's grey lid gave on a table of their colour.
TEST(Localizer, AFlatFaceIsNotFoundOnATableOfItsColour) {
  auto world = sim::World::create(spreadScene(4, {"003_cracker_box"}));
  const RgbdFrame frame = world->captureFrame();
  LocalizerConfig config;
  const LocalizationScene scene(frame, config);
  ObjectModel model;
  model.name = "table patch";
  ObjectView v;
  v.points_W = tablePatch(scene, frame);
  v.points_W.normals_W.clear();  // the model stores none; the localizer estimates them
  v.camera = frame.camera;
  v.X_WC = frame.X_WC;
  model.views.push_back(v);
  const LocalizationResult r = localize(model, scene, config);
  EXPECT_FALSE(r.found) << r.message;
  EXPECT_GT(r.error_m, config.accept_max_error_m) << r.message;
  LocalizerConfig without = config;
  without.view_normals = false;
  const LocalizationResult w = localize(model, LocalizationScene(frame, without), without);
  EXPECT_TRUE(w.found) << w.message;
  std::printf("table patch of %zu points: error %.2f mm (without the view's normals %.2f mm)\n",
              v.points_W.size(), r.error_m * 1e3, w.error_m * 1e3);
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

// A view of the mustard bottle standing (YCB spread seed 7), and a scene where the bottle lies
// on its side elsewhere: the search turns views about the vertical only, so only the view tipped
// onto a side (LocalizerConfig::try_tipped_states) matches it.
TEST(Localizer, FindsAStandingViewOfABottleNowLyingOnItsSide) {
  auto world = mustardScene();
  const int k = instanceOf(*world, "006_mustard_bottle");
  ASSERT_GT(k, 0);
  const ObjectModel model = modelFromTruth(world->captureFrame(), world->renderInstances(), k);
  ASSERT_GT(model.views[0].points_W.size(), 300u);
  const Eigen::Isometry3d X_WO_old = world->objects()[static_cast<std::size_t>(k - 1)].X_WO;
  const Eigen::Isometry3d X_WO_new = layOnSide(*world, k);
  const Eigen::Isometry3d X_true = X_WO_new * X_WO_old.inverse();
  const Eigen::Vector3d c = centroidOf(model.views[0].points_W);
  LocalizerConfig config;
  const LocalizationScene scene(world->captureFrame(), config);
  const LocalizationResult r = localize(model, scene, config);
  LocalizerConfig upright = config;
  upright.try_tipped_states = false;
  const LocalizationResult u = localize(model, scene, upright);
  std::printf("bottle on its side: tipped %.2f mm (%.1f mm, %.1f deg from the truth, tilt %.1f "
              "deg), upright starts only %.2f mm (%.1f mm, %.1f deg, tilt %.1f deg)\n",
              r.error_m * 1e3, (r.X_W_V * c - X_true * c).norm() * 1e3,
              rotationAngleDeg((r.X_W_V.inverse() * X_true).linear()),
              tiltBetweenDeg(r.X_W_V, X_true), u.error_m * 1e3,
              (u.X_W_V * c - X_true * c).norm() * 1e3,
              rotationAngleDeg((u.X_W_V.inverse() * X_true).linear()), tiltBetweenDeg(u.X_W_V, X_true));
  // Found, on the bottle (the view's centre within 5 cm of where it truly is now) and with a
  // clearly smaller error than the upright starts give. Not asserted: the orientation. The
  // bottle lying is nearly the same shape end over end, and the found pose here is turned by
  // ~173 deg, 4 cm off along the bottle -- recognized, not localized precisely.
  ASSERT_EQ(r.best_view, 0) << r.message;
  EXPECT_TRUE(r.found) << r.message;
  EXPECT_LT((r.X_W_V * c - X_true * c).norm(), 0.05) << r.message;
  EXPECT_GT(u.error_m - r.error_m, 0.002) << u.message << " vs " << r.message;
  EXPECT_FALSE(u.found) << u.message;
}

// Resting states: a model of the mustard bottle with view 0 standing and view 1 lying (the known
// transform between them, as a push that toppled it gives), and a scene with the bottle standing
// elsewhere. View 1 alone, searched in view 0's resting state (LocalizerConfig::
// try_resting_states), finds it standing.
TEST(Localizer, AViewOfTheObjectLyingFindsItStandingInTheStateOfAnotherView) {
  auto world = mustardScene();
  const int k = instanceOf(*world, "006_mustard_bottle");
  ASSERT_GT(k, 0);
  ObjectModel model = modelFromTruth(world->captureFrame(), world->renderInstances(), k);
  const Eigen::Isometry3d X_WO_0 = world->objects()[static_cast<std::size_t>(k - 1)].X_WO;
  const Eigen::Isometry3d X_WO_1 = layOnSide(*world, k);
  const ObjectModel lying = modelFromTruth(world->captureFrame(), world->renderInstances(), k);
  ASSERT_GT(lying.views[0].points_W.size(), 300u);
  ObjectView v1 = lying.views[0];
  v1.X_MV = X_WO_0 * X_WO_1.inverse();  // view 1's points to where they were at view 0
  model.views.push_back(v1);
  ASSERT_EQ(model.validate(), "");
  // Standing again, turned by 60 deg and 6 cm to the side of where view 0 saw it.
  Eigen::Isometry3d X_move = Eigen::Isometry3d::Identity();
  X_move.linear() = Eigen::AngleAxisd(M_PI / 3, Eigen::Vector3d::UnitZ()).matrix();
  const Eigen::Vector3d p0 = X_WO_0.translation();
  X_move.translation() = p0 + Eigen::Vector3d(0.0, p0.y() > 0 ? -0.06 : 0.06, 0.0) -
                         X_move.linear() * p0;
  world->setObjectPose(k, X_move * X_WO_0);
  world->settle(2.0);
  ASSERT_EQ(world->warningCount(), 0);
  const Eigen::Isometry3d X_WO_2 = world->objects()[static_cast<std::size_t>(k - 1)].X_WO;
  ASSERT_GT(X_WO_2.linear().col(2).z(), 0.95) << "standing";
  const Eigen::Isometry3d X_true = X_WO_2 * X_WO_1.inverse();  // view 1's points to now
  const LocalizationScene scene(world->captureFrame(), LocalizerConfig{});

  LocalizerConfig config;
  config.try_tipped_states = false;  // the resting states alone
  const ViewMatch r = localizeView(model, 1, scene, config);
  LocalizerConfig upright = config;
  upright.try_resting_states = false;
  const ViewMatch u = localizeView(model, 1, scene, upright);
  const Eigen::Vector3d c = centroidOf(v1.points_W);
  std::printf("lying view, bottle standing: in view 0's state %.2f mm (%.1f mm, %.1f deg, tilt "
              "%.1f deg), upright only %.2f mm (tilt %.1f deg)\n",
              r.error_m * 1e3, (r.X_W_V * c - X_true * c).norm() * 1e3,
              rotationAngleDeg((r.X_W_V.inverse() * X_true).linear()),
              tiltBetweenDeg(r.X_W_V, X_true), u.error_m * 1e3, tiltBetweenDeg(u.X_W_V, X_true));
  // Accepted, standing (the up direction within 10 deg of the truth's) and on the bottle (the
  // view's centre within 5 cm). Not asserted: the turn about the vertical -- the bottle's front
  // and back labels are alike, and the pose found is turned by ~177 deg, 4 cm off -- nor a gain
  // over the upright search, which here converges to the same pose (colour ICP crosses the 90 deg
  // along the label). In eval recognition the resting states changed F1 by +0.001.
  ASSERT_TRUE(r.aligned) << r.message;
  EXPECT_LT(r.error_m, config.accept_max_error_m);
  EXPECT_LT(tiltBetweenDeg(r.X_W_V, X_true), 10.0);
  EXPECT_LT((r.X_W_V * c - X_true * c).norm(), 0.05);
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
  LocalizerConfig bad3;
  bad3.back_facing_cos = 1.5;
  EXPECT_NE(bad3.validate().find("back_facing_cos"), std::string::npos);
  LocalizerConfig bad4;
  bad4.inside_depth_m = -0.01;
  EXPECT_NE(bad4.validate().find("inside_depth_m"), std::string::npos);
  LocalizerConfig bad6;
  bad6.tipped_windows = 0;
  EXPECT_NE(bad6.validate().find("tipped_windows"), std::string::npos);
  LocalizerConfig bad5;
  bad5.below_support_margin_m = std::nan("");
  EXPECT_NE(bad5.validate().find("below_support_margin_m"), std::string::npos);
}

}  // namespace
}  // namespace nudge
