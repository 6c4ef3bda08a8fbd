// Segmentation by pushing over several pushes (thesis §3.3-3.4), in simulated YCB scenes where one
// object is moved by a known rigid motion (World::setObjectPose), as in relocalizer_test: the
// correction of a hypothesis spanning two objects, the extension of a partial one over pushes, a
// push that moved nothing, an object that left the view, and the usage errors.
// Ground truth is the instance image rendered after each move; the recall of §6.1.1 is measured
// with eval::pointDensityImage / binarize / scoreMask.

#include "nudge/segmentation/interactive_segmenter.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <memory>
#include <string>

#include "nudge/core/check.hpp"
#include "nudge/eval/segmentation_metrics.hpp"
#include "nudge/sim/world.hpp"
#include "support/shared_paths.hpp"

namespace nudge {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

/// The segmenter's options for the tests: one thread (the results do not depend on it, and the
/// tests share the machine).
SegmenterConfig testConfig() {
  SegmenterConfig c;
  c.num_threads = 1;
  return c;
}

/// Stride-2 clouds, as the segmenter's and the hypotheses' (§3.1.5).
CloudConfig stride2() {
  CloudConfig c;
  c.pixel_stride = 2;
  return c;
}

/// A 3-object spread scene of the YCB set.
std::unique_ptr<sim::World> makeWorld(std::uint64_t seed) {
  sim::SceneConfig cfg;
  cfg.seed = seed;
  cfg.objects_dir = test::ycbDir();
  cfg.layout = sim::Layout::kSpread;
  cfg.count = 3;
  return sim::World::create(cfg);
}

/// Records the n = 5 frames before a push (§3.3.1) into each of `segmenters` (the same frames);
/// returns the first.
RgbdFrame recordBackground(sim::World& world,
                           std::initializer_list<InteractiveSegmenter*> segmenters) {
  RgbdFrame first;
  for (int i = 0; i < 5; ++i) {
    RgbdFrame f = world.captureFrame();
    for (InteractiveSegmenter* s : segmenters) s->addBackground(f);
    if (i == 0) first = std::move(f);
  }
  return first;
}
RgbdFrame recordBackground(sim::World& world, InteractiveSegmenter& segmenter) {
  return recordBackground(world, {&segmenter});
}

/// Points of `instance` in `oc` according to the instance image.
std::vector<int> instancePoints(const OrganizedCloud& oc, const cv::Mat& inst, int instance) {
  std::vector<int> idx;
  for (int i = 0; i < static_cast<int>(oc.cloud.size()); ++i) {
    const Eigen::Vector2i px = oc.cloud.pixels[i];
    if (inst.at<std::uint16_t>(px.y(), px.x()) == instance) idx.push_back(i);
  }
  return idx;
}

/// Points of `c` whose (own) pixel shows `instance`.
int pointsOn(const PointCloud& c, const cv::Mat& inst, int instance) {
  int n = 0;
  for (const Eigen::Vector2i& px : c.pixels) {
    if (px.x() < 0 || px.y() < 0 || px.x() >= inst.cols || px.y() >= inst.rows) continue;
    n += inst.at<std::uint16_t>(px.y(), px.x()) == instance ? 1 : 0;
  }
  return n;
}

/// The object with the most points in `oc`.
int mostVisible(const sim::World& world, const OrganizedCloud& oc, const cv::Mat& inst) {
  int best = 0;
  std::size_t most = 0;
  for (const auto& o : world.objects()) {
    const std::size_t n = instancePoints(oc, inst, o.instance).size();
    if (n > most) {
      most = n;
      best = o.instance;
    }
  }
  return best;
}

Eigen::Vector3d centroidOf(const PointCloud& c) {
  Eigen::Vector3d s = Eigen::Vector3d::Zero();
  for (const auto& p : c.points_W) s += p.cast<double>();
  return s / static_cast<double>(c.size());
}

/// As relocalizer_test's simulatePush: of 16 horizontal directions, the one with the most
/// clearance from the other objects for which `instance` moved by `distance_m` stays on the table
/// (10 cm inside its edge) and in view (60 px margin); zero if there is none.
Eigen::Vector3d freeDirection(const sim::World& world, int instance, double distance_m) {
  const auto objects = world.objects();
  const Eigen::Vector3d p_old = objects[instance - 1].X_WO.translation();
  const CameraModel cam = world.cameraModel();
  const Eigen::Isometry3d X_CW = world.cameraPose().inverse();
  const auto& env = world.environment();
  double best = -1.0;
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();
  for (int k = 0; k < 16; ++k) {
    const Eigen::Vector3d dir(std::cos(k * M_PI / 8), std::sin(k * M_PI / 8), 0.0);
    const Eigen::Vector3d p = p_old + distance_m * dir;
    if (std::abs(p.x() - env.table_center_W.x()) > env.table_half_size_m.x() - 0.1 ||
        std::abs(p.y() - env.table_center_W.y()) > env.table_half_size_m.y() - 0.1)
      continue;
    const auto uv = cam.project(X_CW * p);
    if (!uv || uv->x() < 60 || uv->y() < 60 || uv->x() > cam.width - 60 ||
        uv->y() > cam.height - 60)
      continue;
    double clearance = 1e9;
    for (const auto& o : objects)
      if (o.instance != instance)
        clearance = std::min(clearance, (o.X_WO.translation() - p).head<2>().norm());
    if (clearance > best) {
      best = clearance;
      direction = dir;
    }
  }
  return direction;
}

/// Moves `instance` by `distance_m` along `direction_W` and turns it by `angle_deg` about z
/// (2 mm up: no start in penetration), then lets it settle.
void moveObject(sim::World& world, int instance, const Eigen::Vector3d& direction_W,
                double distance_m, double angle_deg) {
  Eigen::Isometry3d X = world.objects()[instance - 1].X_WO;
  X.linear() = Eigen::AngleAxisd(angle_deg * kDegToRad, Eigen::Vector3d::UnitZ()) * X.linear();
  X.translation() += distance_m * direction_W + Eigen::Vector3d(0, 0, 0.002);
  world.setObjectPose(instance, X);
  world.settle(2.0);
}

/// An initial hypothesis (§3.1.5) of the given points.
ObjectHypothesis hypothesisOf(const PointCloud& points, int id = 0) {
  ObjectHypothesis h;
  h.id = id;
  h.cue = ObjectHypothesis::Cue::kColorRegion;
  h.points = points;
  updateHypothesisSummary(h);
  return h;
}

/// One hypothesis per visible object (its points by the instance image), id = its instance.
std::vector<ObjectHypothesis> perObjectHypotheses(const sim::World& world,
                                                  const OrganizedCloud& cloud,
                                                  const cv::Mat& inst) {
  std::vector<ObjectHypothesis> out;
  for (const auto& o : world.objects()) {
    const std::vector<int> idx = instancePoints(cloud, inst, o.instance);
    if (!idx.empty()) out.push_back(hypothesisOf(cloud.cloud.subset(idx), o.instance));
  }
  return out;
}

/// The update of hypothesis `id` in `u`, nullptr if none.
const HypothesisUpdate* updateOf(const PushUpdate& u, int id) {
  for (const HypothesisUpdate& h : u.updates)
    if (h.id == id) return &h;
  return nullptr;
}

/// All updates of a push, one line each (for failure messages).
std::string describe(const PushUpdate& u) {
  std::string s = u.message;
  for (const HypothesisUpdate& h : u.updates)
    s += "\n  hypothesis " + std::to_string(h.id) + ": " + toString(h.status) + " -- " + h.reason;
  return s;
}

/// §6.1.1: the confirmed points projected, filtered, binarized at 0.5, against the object's mask.
eval::MaskScore scoreConfirmed(const TrackedHypothesis& t, const RgbdFrame& frame,
                               const cv::Mat& inst, int instance) {
  const cv::Mat density = eval::pointDensityImage(t.confirmed(), frame.camera, frame.X_WC, 2);
  return eval::scoreMask(eval::binarize(density, 0.5), eval::instanceMask(inst, instance));
}

/// The `fraction` of the points of `instance` in `oc` at one end of its major image axis (the
/// smallest coordinate along it).
std::vector<int> oneEndOf(const OrganizedCloud& oc, const cv::Mat& inst, int instance,
                          double fraction) {
  std::vector<int> idx = instancePoints(oc, inst, instance);
  if (idx.empty()) return idx;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (int i : idx) mean += oc.cloud.pixels[i].cast<double>();
  mean /= static_cast<double>(idx.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (int i : idx) {
    const Eigen::Vector2d d = oc.cloud.pixels[i].cast<double>() - mean;
    cov += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
  const Eigen::Vector2d axis = eig.eigenvectors().col(1);  // largest eigenvalue last
  std::sort(idx.begin(), idx.end(), [&](int a, int b) {
    return oc.cloud.pixels[a].cast<double>().dot(axis) <
           oc.cloud.pixels[b].cast<double>().dot(axis);
  });
  idx.resize(static_cast<std::size_t>(fraction * static_cast<double>(idx.size())));
  return idx;
}

void record(const std::string& key, double value) {
  ::testing::Test::RecordProperty(key, std::to_string(value));
}

// ---- correction (§3.4.1) -----------------------------------------------------------------------

TEST(InteractiveSegmenter, HypothesisSpanningTwoObjectsIsCorrectedToTheMovedOne) {
  auto world = makeWorld(11);
  InteractiveSegmenter segmenter(testConfig());
  const RgbdFrame first = recordBackground(*world, segmenter);
  const OrganizedCloud before = makeOrganizedCloud(first, stride2());
  const cv::Mat inst_before = world->renderInstances();
  const int moved = mostVisible(*world, before, inst_before);
  ASSERT_GT(moved, 0);

  // The moved object's points plus 30 % as many of its nearest neighbour's, those nearest to it.
  std::vector<int> idx_a = instancePoints(before, inst_before, moved);
  ASSERT_GT(idx_a.size(), 300u);
  const Eigen::Vector3d c_a = centroidOf(before.cloud.subset(idx_a));
  int other = 0;
  double nearest = 1e9;
  for (const auto& o : world->objects()) {
    if (o.instance == moved) continue;
    const double d = (o.X_WO.translation() - world->objects()[moved - 1].X_WO.translation()).norm();
    if (d < nearest) {
      nearest = d;
      other = o.instance;
    }
  }
  std::vector<int> idx_b = instancePoints(before, inst_before, other);
  ASSERT_GT(idx_b.size(), idx_a.size() * 3 / 10) << "the neighbour is too small to lend 30 %";
  std::sort(idx_b.begin(), idx_b.end(), [&](int a, int b) {
    return (before.cloud.points_W[a].cast<double>() - c_a).squaredNorm() <
           (before.cloud.points_W[b].cast<double>() - c_a).squaredNorm();
  });
  idx_b.resize(idx_a.size() * 3 / 10);
  std::vector<int> both = idx_a;
  both.insert(both.end(), idx_b.begin(), idx_b.end());
  segmenter.setInitialHypotheses({hypothesisOf(before.cloud.subset(both))});
  ASSERT_EQ(segmenter.hypotheses().size(), 1u);
  const int id = segmenter.hypotheses()[0].id;

  // One push: 8 cm and 20 deg in a free direction.
  const Eigen::Vector3d dir = freeDirection(*world, moved, 0.08);
  ASSERT_GT(dir.norm(), 0.5) << "no free direction";
  moveObject(*world, moved, dir, 0.08, 20.0);
  const RgbdFrame after = world->captureFrame();
  const cv::Mat inst_after = world->renderInstances();
  const PushUpdate u = segmenter.update(after, dir);
  ASSERT_TRUE(u.scene_changed) << describe(u);
  const HypothesisUpdate* hu = updateOf(u, id);
  ASSERT_NE(hu, nullptr) << describe(u);
  EXPECT_EQ(hu->status, HypothesisUpdate::Status::kMoved) << describe(u);

  const TrackedHypothesis* sel = segmenter.selected();
  ASSERT_NE(sel, nullptr) << describe(u);
  EXPECT_EQ(sel->id, id) << describe(u);
  EXPECT_EQ(u.selected_id, sel->id);
  ASSERT_GT(sel->num_confirmed, 0);
  // >= 95 % of the confirmed points on the moved object (their pixels are the new frame's).
  const PointCloud confirmed = sel->confirmed();
  const double confirmed_on_moved = static_cast<double>(pointsOn(confirmed, inst_after, moved)) /
                                    static_cast<double>(confirmed.size());
  EXPECT_GE(confirmed_on_moved, 0.95) << describe(u);
  // ... and it holds >= 50 % of the moved object's visible points (confirmed or candidates).
  const OrganizedCloud after_cloud = makeOrganizedCloud(after, stride2());
  const auto visible = static_cast<double>(instancePoints(after_cloud, inst_after, moved).size());
  const double held = static_cast<double>(pointsOn(sel->points, inst_after, moved)) / visible;
  EXPECT_GE(held, 0.5) << describe(u);
  // The neighbour's points are gone from the confirmed ones (at most a stray few).
  EXPECT_LE(pointsOn(confirmed, inst_after, other), static_cast<int>(0.05 * confirmed.size()));
  record("confirmed_on_moved", confirmed_on_moved);
  record("held_of_visible", held);
  record("num_confirmed", sel->num_confirmed);
  record("num_candidates", sel->numCandidates());
  record("update_ms", u.ms.total_ms);
  EXPECT_EQ(world->warningCount(), 0);
}

// ---- extension (§3.4.1) over several pushes ----------------------------------------------------

TEST(InteractiveSegmenter, PartialHypothesisGrowsOverPushesToTheWholeObject) {
  auto world = makeWorld(11);
  InteractiveSegmenter segmenter(testConfig());
  RgbdFrame frame = recordBackground(*world, segmenter);
  const OrganizedCloud before = makeOrganizedCloud(frame, stride2());
  const cv::Mat inst_before = world->renderInstances();
  const int moved = mostVisible(*world, before, inst_before);
  ASSERT_GT(moved, 0);

  // The 25 % of the object's points at one end of its major image axis.
  const std::size_t num_object = instancePoints(before, inst_before, moved).size();
  ASSERT_GT(num_object, 300u);
  const std::vector<int> idx = oneEndOf(before, inst_before, moved, 0.25);
  segmenter.setInitialHypotheses({hypothesisOf(before.cloud.subset(idx))});
  ::testing::Test::RecordProperty("object", world->objects()[moved - 1].asset.id);
  record("object_points", static_cast<double>(num_object));
  record("initial_points", static_cast<double>(idx.size()));

  eval::MaskScore score;
  int pushes = 0;
  std::string log;
  for (int push = 0; push < 3; ++push) {
    if (push > 0) frame = recordBackground(*world, segmenter);
    const Eigen::Vector3d dir = freeDirection(*world, moved, 0.07);
    ASSERT_GT(dir.norm(), 0.5) << "no free direction at push " << push;
    moveObject(*world, moved, dir, 0.07, 10.0);
    const RgbdFrame after = world->captureFrame();
    const cv::Mat inst_after = world->renderInstances();
    const PushUpdate u = segmenter.update(after, dir);
    ++pushes;
    log += "\n" + describe(u);
    ASSERT_TRUE(u.scene_changed) << log;
    const TrackedHypothesis* sel = segmenter.selected();
    ASSERT_NE(sel, nullptr) << log;
    score = scoreConfirmed(*sel, after, inst_after, moved);
    const std::string key = "push" + std::to_string(push + 1);
    record(key + "_recall", score.recall);
    record(key + "_precision", score.precision);
    record(key + "_confirmed", sel->num_confirmed);
    record(key + "_candidates", sel->numCandidates());
    ::testing::Test::RecordProperty(key + "_selected_origin", sel->origin);
    // Diagnostics: the recall with the candidates too, and the fraction of the object's mask that
    // the change detector flagged (confirmed points must lie in changed pixels, §3.4.1).
    const cv::Mat truth = eval::instanceMask(inst_after, moved);
    const eval::MaskScore with_candidates = eval::scoreMask(
        eval::binarize(eval::pointDensityImage(sel->points, after.camera, after.X_WC, 2), 0.5),
        truth);
    const double object_changed = static_cast<double>(cv::countNonZero(truth & u.change.changed)) /
                                  static_cast<double>(std::max(1, cv::countNonZero(truth)));
    const PointCloud confirmed = sel->confirmed();
    const double confirmed_on_object = static_cast<double>(pointsOn(confirmed, inst_after, moved)) /
                                       static_cast<double>(confirmed.size());
    const double confirmed_on_background = static_cast<double>(pointsOn(confirmed, inst_after, 0)) /
                                           static_cast<double>(confirmed.size());
    record(key + "_confirmed_on_object", confirmed_on_object);
    record(key + "_confirmed_on_background", confirmed_on_background);
    record(key + "_recall_with_candidates", with_candidates.recall);
    record(key + "_object_changed_fraction", object_changed);
    log += "\n  selected " + std::to_string(sel->id) + " (" + sel->origin + "): recall " +
           std::to_string(score.recall) + ", precision " + std::to_string(score.precision) +
           "; with candidates " + std::to_string(with_candidates.recall) + "; " +
           std::to_string(object_changed) + " of the object's pixels changed; confirmed points " +
           std::to_string(confirmed_on_object) + " on it, " +
           std::to_string(confirmed_on_background) + " on the background";
    if (score.recall >= 0.90) break;
  }
  record("pushes", pushes);
  EXPECT_GE(score.recall, 0.90) << log;
  EXPECT_GE(score.precision, 0.90) << log;
  EXPECT_EQ(world->warningCount(), 0);
}

// A candidate the push itself shows moving with the object -- moved back, it matches the scene
// before the push, and that old place is empty now -- is confirmed by that push
// (SegmenterConfig::backward_verification_rounds); the thesis waits for the next push. One push
// of the hypothesis on one end of an object, with and without.
TEST(InteractiveSegmenter, CandidatesThePushShowsMovingAreConfirmedByIt) {
  double recall[2] = {0.0, 0.0};
  std::string log;
  for (int rounds : {0, 3}) {
    auto world = makeWorld(11);
    SegmenterConfig config = testConfig();
    config.backward_verification_rounds = rounds;
    InteractiveSegmenter segmenter(config);
    const RgbdFrame first = recordBackground(*world, segmenter);
    const OrganizedCloud before = makeOrganizedCloud(first, stride2());
    const cv::Mat inst_before = world->renderInstances();
    const int moved = mostVisible(*world, before, inst_before);
    ASSERT_GT(moved, 0);
    segmenter.setInitialHypotheses(
        {hypothesisOf(before.cloud.subset(oneEndOf(before, inst_before, moved, 0.25)))});
    const Eigen::Vector3d dir = freeDirection(*world, moved, 0.07);
    ASSERT_GT(dir.norm(), 0.5) << "no free direction";
    moveObject(*world, moved, dir, 0.07, 10.0);
    const RgbdFrame after = world->captureFrame();
    const cv::Mat inst_after = world->renderInstances();
    const PushUpdate u = segmenter.update(after, dir);
    log += "\n" + std::to_string(rounds) + " rounds: " + describe(u);
    const TrackedHypothesis* sel = segmenter.selected();
    ASSERT_NE(sel, nullptr) << log;
    const eval::MaskScore score = scoreConfirmed(*sel, after, inst_after, moved);
    const HypothesisUpdate* hu = updateOf(u, sel->id);
    ASSERT_NE(hu, nullptr) << log;
    recall[rounds > 0 ? 1 : 0] = score.recall;
    const std::string key = "rounds" + std::to_string(rounds);
    record(key + "_recall", score.recall);
    record(key + "_precision", score.precision);
    record(key + "_confirmed_backward", hu->num_confirmed_backward);
    EXPECT_GE(score.precision, 0.95) << log;
    if (rounds == 0) {
      EXPECT_EQ(hu->num_confirmed_backward, 0) << log;
    } else {
      EXPECT_GT(hu->num_confirmed_backward, 0) << log;
    }
  }
  EXPECT_GE(recall[1], 0.70) << log;  // measured 0.74 (0.22 without)
  EXPECT_GE(recall[1], recall[0] + 0.4) << log;
}

// ---- pushes that moved nothing (§3.3.1) --------------------------------------------------------

/// Expects `a` and `b` to hold the same hypotheses, point for point.
void expectSameHypotheses(const std::vector<TrackedHypothesis>& a,
                          const std::vector<TrackedHypothesis>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].id, b[k].id);
    EXPECT_EQ(a[k].num_confirmed, b[k].num_confirmed);
    EXPECT_EQ(a[k].times_moved, b[k].times_moved);
    ASSERT_EQ(a[k].points.size(), b[k].points.size());
    EXPECT_TRUE(a[k].points.points_W == b[k].points.points_W);
    EXPECT_TRUE(a[k].points.pixels == b[k].points.pixels);
  }
}

TEST(InteractiveSegmenter, NothingMovedLeavesTheHypothesesAsTheyWere) {
  auto world = makeWorld(12);
  InteractiveSegmenter segmenter(testConfig());
  const RgbdFrame first = recordBackground(*world, segmenter);
  const OrganizedCloud before = makeOrganizedCloud(first, stride2());
  const cv::Mat inst = world->renderInstances();
  const std::vector<ObjectHypothesis> initial = perObjectHypotheses(*world, before, inst);
  ASSERT_EQ(initial.size(), 3u);
  segmenter.setInitialHypotheses(initial);

  // Initial hypotheses, nothing moves: all kept, none confirmed.
  const std::vector<TrackedHypothesis> initial_tracks = segmenter.hypotheses();
  world->settle(0.5);
  const PushUpdate u0 = segmenter.update(world->captureFrame(), Eigen::Vector3d::UnitX());
  EXPECT_FALSE(u0.scene_changed) << u0.message;
  EXPECT_TRUE(u0.updates.empty());
  EXPECT_EQ(u0.selected_id, -1);
  EXPECT_EQ(segmenter.selected(), nullptr);
  expectSameHypotheses(segmenter.hypotheses(), initial_tracks);
  record("static_changed_fraction_0", u0.change.changed_fraction);

  // One real push gives a confirmed hypothesis ...
  recordBackground(*world, segmenter);
  const int moved = mostVisible(*world, before, inst);
  const Eigen::Vector3d dir = freeDirection(*world, moved, 0.06);
  ASSERT_GT(dir.norm(), 0.5) << "no free direction";
  moveObject(*world, moved, dir, 0.06, 10.0);
  const PushUpdate u1 = segmenter.update(world->captureFrame(), dir);
  ASSERT_TRUE(u1.scene_changed) << describe(u1);
  const TrackedHypothesis* sel = segmenter.selected();
  ASSERT_NE(sel, nullptr) << describe(u1);
  const int sel_id = sel->id;
  const std::vector<TrackedHypothesis> tracked = segmenter.hypotheses();

  // ... which two pushes that move nothing leave as it is.
  for (int k = 0; k < 2; ++k) {
    recordBackground(*world, segmenter);
    world->settle(0.5);
    const PushUpdate u = segmenter.update(world->captureFrame(), dir);
    EXPECT_FALSE(u.scene_changed) << describe(u);
    EXPECT_TRUE(u.updates.empty());
    EXPECT_EQ(u.num_new_hypotheses, 0);
    EXPECT_EQ(u.selected_id, sel_id);
    EXPECT_FALSE(u.message.empty());
    ASSERT_NE(segmenter.selected(), nullptr);
    EXPECT_EQ(segmenter.selected()->id, sel_id);
    expectSameHypotheses(segmenter.hypotheses(), tracked);
    record("static_changed_fraction_" + std::to_string(k + 1), u.change.changed_fraction);
  }
  EXPECT_EQ(segmenter.pushesAnalysed(), 4);
  EXPECT_EQ(world->warningCount(), 0);
}

// ---- excluded objects (a pipeline's earlier attempt) --------------------------------------------

// Two segmenters see the same push of one object; the second was told where that object was
// (the points of its hypothesis before the push). Both track it to its new place; only the first
// selects it, the second knows it for the excluded one and selects nothing (nothing else moved).
TEST(InteractiveSegmenter, ExcludedObjectIsTrackedButNeverSelected) {
  auto world = makeWorld(12);
  InteractiveSegmenter plain(testConfig()), excluding(testConfig());
  const RgbdFrame first = recordBackground(*world, {&plain, &excluding});
  const OrganizedCloud before = makeOrganizedCloud(first, stride2());
  const cv::Mat inst = world->renderInstances();
  const std::vector<ObjectHypothesis> initial = perObjectHypotheses(*world, before, inst);
  ASSERT_EQ(initial.size(), 3u);
  const int moved = mostVisible(*world, before, inst);
  const ObjectHypothesis* moved_h = nullptr;
  for (const ObjectHypothesis& h : initial)
    if (h.id == moved) moved_h = &h;
  ASSERT_NE(moved_h, nullptr);
  plain.setInitialHypotheses(initial);
  excluding.setInitialHypotheses(initial);
  excluding.setExcluded(moved_h->points.points_W, 0.02, 0.3);

  const Eigen::Vector3d dir = freeDirection(*world, moved, 0.06);
  ASSERT_GT(dir.norm(), 0.5) << "no free direction";
  moveObject(*world, moved, dir, 0.06, 10.0);
  const RgbdFrame after = world->captureFrame();
  const PushUpdate u_plain = plain.update(after, dir);
  const PushUpdate u_excl = excluding.update(after, dir);
  ASSERT_NE(plain.selected(), nullptr) << describe(u_plain);
  const int tracked_id = plain.selected()->id;
  // The same analysis: the object moved and was verified in both.
  const HypothesisUpdate* hu = updateOf(u_excl, tracked_id);
  ASSERT_NE(hu, nullptr) << describe(u_excl);
  EXPECT_EQ(hu->status, HypothesisUpdate::Status::kMoved) << describe(u_excl);
  EXPECT_GT(pointsOn(plain.selected()->confirmed(), world->renderInstances(), moved), 0);
  // Only the plain one selects it.
  EXPECT_FALSE(plain.isExcluded(*plain.selected()));
  EXPECT_EQ(u_excl.selected_id, -1) << describe(u_excl);
  EXPECT_EQ(excluding.selected(), nullptr);
  for (const TrackedHypothesis& t : excluding.hypotheses()) {
    if (t.id == tracked_id) {
      EXPECT_TRUE(excluding.isExcluded(t));
    }
  }
  EXPECT_THROW(excluding.setExcluded({}, 0.0, 0.3), Error);
}

// ---- the support test (SegmenterConfig::support_margin_m) --------------------------------------

// The same push seen by two segmenters. One is told the table is the support: the motion stays
// out of it and is verified. The other is given a "support" standing across the object's path --
// a vertical plane halfway between its old and new place, facing back -- which the true motion
// carries the object's material through: rejected, with the reason.
TEST(InteractiveSegmenter, AMotionIntoTheSupportIsRejected) {
  auto world = makeWorld(11);
  InteractiveSegmenter table(testConfig()), wall(testConfig());
  const RgbdFrame first = recordBackground(*world, {&table, &wall});
  const OrganizedCloud before = makeOrganizedCloud(first, stride2());
  const cv::Mat inst = world->renderInstances();
  const int moved = mostVisible(*world, before, inst);
  const ObjectHypothesis h = hypothesisOf(before.cloud.subset(instancePoints(before, inst, moved)));
  table.setInitialHypotheses({h});
  wall.setInitialHypotheses({h});
  const double table_z = world->environment().table_center_W.z();
  table.setSupportPlane(Eigen::Vector4d(0.0, 0.0, 1.0, -table_z));

  const double distance = 0.12;
  const Eigen::Vector3d dir = freeDirection(*world, moved, distance);
  ASSERT_GT(dir.norm(), 0.5) << "no free direction";
  const Eigen::Vector3d mid = centroidOf(h.points) + 0.5 * distance * dir;
  wall.setSupportPlane(Eigen::Vector4d(-dir.x(), -dir.y(), 0.0, dir.dot(mid)));
  moveObject(*world, moved, dir, distance, 0.0);
  const RgbdFrame after = world->captureFrame();
  const PushUpdate u_table = table.update(after, dir);
  const PushUpdate u_wall = wall.update(after, dir);
  ASSERT_EQ(u_table.updates.size(), 1u);
  ASSERT_EQ(u_wall.updates.size(), 1u);
  EXPECT_EQ(u_table.updates[0].status, HypothesisUpdate::Status::kMoved) << describe(u_table);
  EXPECT_NE(u_wall.updates[0].status, HypothesisUpdate::Status::kMoved) << describe(u_wall);
  EXPECT_NE(u_wall.updates[0].reason.find("into the support"), std::string::npos)
      << describe(u_wall);
  EXPECT_EQ(wall.selected(), nullptr);
}

// ---- the object left the view -------------------------------------------------------------------

TEST(InteractiveSegmenter, ObjectThatLeftTheViewIsDroppedWithAReason) {
  auto world = makeWorld(13);
  InteractiveSegmenter segmenter(testConfig());
  const RgbdFrame first = recordBackground(*world, segmenter);
  const OrganizedCloud before = makeOrganizedCloud(first, stride2());
  const cv::Mat inst_before = world->renderInstances();
  const int moved = mostVisible(*world, before, inst_before);
  ASSERT_GT(moved, 0);
  segmenter.setInitialHypotheses(
      {hypothesisOf(before.cloud.subset(instancePoints(before, inst_before, moved)))});
  const int id = segmenter.hypotheses()[0].id;

  // Onto the floor 3 m behind and 2.5 m beside the table, out of the camera's view.
  Eigen::Isometry3d X = world->objects()[moved - 1].X_WO;
  X.translation() = Eigen::Vector3d(-3.0, -2.5, 0.3);
  world->setObjectPose(moved, X);
  world->settle(2.0);
  const RgbdFrame after = world->captureFrame();
  ASSERT_EQ(cv::countNonZero(eval::instanceMask(world->renderInstances(), moved)), 0)
      << "the object is still in view";

  const PushUpdate u = segmenter.update(after, Eigen::Vector3d::Zero());
  ASSERT_TRUE(u.scene_changed) << describe(u);
  const HypothesisUpdate* hu = updateOf(u, id);
  ASSERT_NE(hu, nullptr) << describe(u);
  EXPECT_TRUE(hu->status == HypothesisUpdate::Status::kNotFound ||
              hu->status == HypothesisUpdate::Status::kRejected ||
              hu->status == HypothesisUpdate::Status::kNotInChange)
      << describe(u);
  EXPECT_FALSE(hu->reason.empty());
  ::testing::Test::RecordProperty("drop_status", toString(hu->status));
  ::testing::Test::RecordProperty("drop_reason", hu->reason);
  for (const TrackedHypothesis& t : segmenter.hypotheses()) EXPECT_NE(t.id, id) << describe(u);
  EXPECT_EQ(segmenter.selected(), nullptr) << describe(u);
  EXPECT_EQ(u.selected_id, -1);
  EXPECT_EQ(world->warningCount(), 0);
}

// ---- usage errors -------------------------------------------------------------------------------

/// A flat grey-blue frame at 1 m, noise-free, with a known pose.
RgbdFrame flatFrame(int width = 640, int height = 480) {
  RgbdFrame f;
  f.camera.width = width;
  f.camera.height = height;
  f.camera.cx = (width - 1) / 2.0;
  f.camera.cy = (height - 1) / 2.0;
  f.color = cv::Mat(height, width, CV_8UC3, cv::Scalar(140, 120, 100));
  f.depth_m = cv::Mat(height, width, CV_32FC1, cv::Scalar(1.0f));
  return f;
}

TEST(InteractiveSegmenter, UsageErrorsThrow) {
  InteractiveSegmenter segmenter(testConfig());
  // No background frames.
  EXPECT_THROW(segmenter.update(flatFrame(), Eigen::Vector3d::Zero()), Error);
  // Frames without a camera pose, before and after the push.
  RgbdFrame no_pose = flatFrame();
  no_pose.pose_known = false;
  EXPECT_THROW(segmenter.addBackground(no_pose), Error);
  EXPECT_EQ(segmenter.numBackgroundFrames(), 0);
  for (int i = 0; i < 5; ++i) segmenter.addBackground(flatFrame());
  EXPECT_THROW(segmenter.update(no_pose, Eigen::Vector3d::Zero()), Error);
  // A frame of another size.
  EXPECT_THROW(segmenter.addBackground(flatFrame(320, 240)), Error);
  EXPECT_THROW(segmenter.update(flatFrame(320, 240), Eigen::Vector3d::Zero()), Error);
  // After the errors the segmenter still works: the same scene again is unchanged.
  const PushUpdate u = segmenter.update(flatFrame(), Eigen::Vector3d::Zero());
  EXPECT_FALSE(u.scene_changed) << u.message;
  ::testing::Test::RecordProperty("push_index_after_failed_updates", std::to_string(u.push_index));

  // Invalid configs name the field.
  SegmenterConfig c = testConfig();
  c.min_changed_fraction = 2.0;
  EXPECT_NE(c.validate().find("min_changed_fraction"), std::string::npos) << c.validate();
  try {
    InteractiveSegmenter bad(c);
    ADD_FAILURE() << "min_changed_fraction = 2 accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("min_changed_fraction"), std::string::npos) << e.what();
  }
  c = testConfig();
  c.extension_reach_m = -1.0;
  EXPECT_NE(c.validate().find("extension_reach_m"), std::string::npos) << c.validate();
  EXPECT_THROW(InteractiveSegmenter{c}, Error);
  c = testConfig();
  c.backward_verification_rounds = -1;
  EXPECT_NE(c.validate().find("backward_verification_rounds"), std::string::npos) << c.validate();
  EXPECT_THROW(InteractiveSegmenter{c}, Error);
  c = testConfig();
  c.verification.min_motion_m = -0.01;
  EXPECT_NE(c.validate().find("verification.min_motion_m"), std::string::npos) << c.validate();
  EXPECT_THROW(InteractiveSegmenter{c}, Error);
  EXPECT_TRUE(testConfig().validate().empty()) << testConfig().validate();
}

}  // namespace
}  // namespace nudge
