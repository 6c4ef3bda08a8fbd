// Relocalization of a pushed object (thesis §3.3.3) and its verification (§3.3.4, §3.4.1):
// a synthetic top-down scene with a textured box, and simulated YCB scenes where one object is
// moved by a known rigid motion (World::setObjectPose), the truth being X_WO_new * X_WO_old^-1.

#include "nudge/segmentation/relocalizer.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "nudge/core/check.hpp"
#include "nudge/segmentation/change_detector.hpp"
#include "nudge/segmentation/verification.hpp"
#include "nudge/sim/world.hpp"
#include "support/shared_paths.hpp"

namespace nudge {
namespace {

constexpr double kDegToRad = M_PI / 180.0;
constexpr double kRadToDeg = 180.0 / M_PI;

Eigen::Vector3d centroidOf(const PointCloud& c) {
  Eigen::Vector3d s = Eigen::Vector3d::Zero();
  for (const auto& p : c.points_W) s += p.cast<double>();
  return s / static_cast<double>(c.size());
}

/// Rotation error [deg] and centroid displacement error [m] of `X` against `truth`.
void poseError(const Eigen::Isometry3d& X, const Eigen::Isometry3d& truth, const Eigen::Vector3d& c,
               double* rot_deg, double* trans_m) {
  *rot_deg = Eigen::AngleAxisd(X.linear().transpose() * truth.linear()).angle() * kRadToDeg;
  *trans_m = (X * c - truth * c).norm();
}

/// Records an accuracy figure in the test's XML output (--gtest_output=xml).
void record(const std::string& what, double trans_m, double rot_deg) {
  ::testing::Test::RecordProperty(what + "_trans_mm", std::to_string(trans_m * 1e3));
  ::testing::Test::RecordProperty(what + "_rot_deg", std::to_string(rot_deg));
}

Eigen::Isometry3d rotZAbout(const Eigen::Vector3d& pivot, const Eigen::Vector3d& to, double a) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  X.translation() = to - X.linear() * pivot;
  return X;
}

// ---- synthetic: a textured box top seen straight down ----------------------------------------

/// Camera 0.7 m above the table plane z = 0, looking down (C z = -W z, C y = -W y).
Eigen::Isometry3d topDownCamera() {
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
  X_WC.linear() << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  X_WC.translation() = Eigen::Vector3d(0, 0, 0.7);
  return X_WC;
}

/// Ray-cast frame: a green-grey table at z = 0 and a 10 x 6 cm box top at z = 0.05 with pose
/// X_WB (about z), coloured red / blue / yellow by thirds along its long side. 1 mm depth noise.
RgbdFrame boxFrame(const Eigen::Isometry3d& X_WB, Rng& rng) {
  RgbdFrame f;
  f.X_WC = topDownCamera();
  f.color.create(480, 640, CV_8UC3);
  f.depth_m.create(480, 640, CV_32FC1);
  const Eigen::Isometry3d X_BW = X_WB.inverse();
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) {
      const Eigen::Vector3d ray_W = f.X_WC.linear() * f.camera.backProject(u, v, 1.0);
      const Eigen::Vector3d o = f.X_WC.translation();
      const Eigen::Vector3d top = o + ray_W * ((0.05 - o.z()) / ray_W.z());
      const Eigen::Vector3d b = X_BW * top;
      cv::Vec3b bgr(90, 130, 110);
      double z_C = o.z();
      if (std::abs(b.x()) < 0.05 && std::abs(b.y()) < 0.03) {
        bgr = b.x() < -0.0167 ? cv::Vec3b(30, 30, 200)
                              : (b.x() < 0.0167 ? cv::Vec3b(200, 40, 30) : cv::Vec3b(30, 210, 220));
        z_C = o.z() - 0.05;
      }
      for (int k = 0; k < 3; ++k)
        bgr[k] = cv::saturate_cast<unsigned char>(std::lround(bgr[k] + 2.0 * rng.normal()));
      f.color.at<cv::Vec3b>(v, u) = bgr;
      f.depth_m.at<float>(v, u) = static_cast<float>(z_C + 0.001 * rng.normal());
    }
  return f;
}

TEST(Relocalizer, SyntheticBoxFoundByGlobalSearch) {
  Rng rng(7);
  Eigen::Isometry3d X_old = Eigen::Isometry3d::Identity();
  X_old.translation() = Eigen::Vector3d(-0.05, 0.02, 0.0);
  // 12 cm and 50 deg: far outside ICP's basin from the old pose.
  const Eigen::Isometry3d truth = rotZAbout(
      X_old.translation(), X_old.translation() + Eigen::Vector3d(0.12, -0.02, 0), 50 * kDegToRad);
  const RgbdFrame f_old = boxFrame(X_old, rng), f_new = boxFrame(truth * X_old, rng);
  CloudConfig cc;
  cc.pixel_stride = 2;
  const OrganizedCloud old_cloud = makeOrganizedCloud(f_old, cc);
  const OrganizedCloud new_cloud = makeOrganizedCloud(f_new, cc);
  std::vector<int> idx;
  for (int i = 0; i < static_cast<int>(old_cloud.cloud.size()); ++i)
    if (old_cloud.cloud.points_W[i].z() > 0.025f) idx.push_back(i);
  const PointCloud hyp = old_cloud.cloud.subset(idx);
  // Changed: where either frame sees the box.
  cv::Mat changed = (f_old.depth_m < 0.675f) | (f_new.depth_m < 0.675f);
  const ColoredIcpTarget target(new_cloud.cloud);
  const RelocalizationResult r = relocalize(hyp, new_cloud, target, changed,
                                            Eigen::Vector3d(1, 0, 0), RelocalizerConfig{}, rng);
  ASSERT_TRUE(r.found) << r.message;
  double rot, trans;
  poseError(r.X_new_old, truth, centroidOf(hyp), &rot, &trans);
  // The top face spans 10 cm at a 2.2 mm grid spacing: 2 deg is 1.7 mm at its ends.
  EXPECT_LT(trans, 0.003) << r.message;
  EXPECT_LT(rot, 2.0) << r.message;
  record("synthetic", trans, rot);
  EXPECT_GT(r.starts_tried, 10);
  // Parallel over starts with a fixed-order reduction: the thread count does not matter.
  RelocalizerConfig one_thread;
  one_thread.num_threads = 1;
  RelocalizerConfig three_threads;
  three_threads.num_threads = 3;
  Rng rng1(5), rng3(5);
  const RelocalizationResult r1 =
      relocalize(hyp, new_cloud, target, changed, Eigen::Vector3d(1, 0, 0), one_thread, rng1);
  const RelocalizationResult r3 =
      relocalize(hyp, new_cloud, target, changed, Eigen::Vector3d(1, 0, 0), three_threads, rng3);
  EXPECT_TRUE(r1.X_new_old.isApprox(r3.X_new_old, 0.0));
  EXPECT_EQ(r1.num_inliers, r3.num_inliers);
  // A caller's KD-tree of the scene (the localizer's, built once for many searches) gives the
  // same result as the one built inside; one of another cloud is refused.
  const KdTree3f scene_tree(new_cloud.cloud.points_W);
  Rng rng_tree(5);
  const RelocalizationResult r_tree = relocalize(hyp, new_cloud, target, changed,
                                                 Eigen::Vector3d(1, 0, 0), one_thread, rng_tree,
                                                 &scene_tree);
  EXPECT_TRUE(r1.X_new_old.isApprox(r_tree.X_new_old, 0.0));
  EXPECT_EQ(r1.num_inliers, r_tree.num_inliers);
  const KdTree3f other_tree(hyp.points_W);
  EXPECT_THROW(relocalize(hyp, new_cloud, target, changed, Eigen::Vector3d(1, 0, 0), one_thread,
                          rng_tree, &other_tree),
               Error);
  // Approximate nearest neighbours in the coarse iterations (the localizer's setting) find the
  // same motion.
  RelocalizerConfig approximate;
  approximate.search_coarse_nn_eps = 0.5;
  Rng rng_approximate(5);
  const RelocalizationResult r_approximate = relocalize(
      hyp, new_cloud, target, changed, Eigen::Vector3d(1, 0, 0), approximate, rng_approximate);
  ASSERT_TRUE(r_approximate.found) << r_approximate.message;
  poseError(r_approximate.X_new_old, r.X_new_old, centroidOf(hyp), &rot, &trans);
  EXPECT_LT(trans, 0.001);
  EXPECT_LT(rot, 0.5);
  // Coarse iterations against the whole scene instead of the thinned one: as accurate.
  RelocalizerConfig unthinned = one_thread;
  unthinned.search_coarse_stride = 1;
  Rng rng_unthinned(5);
  const RelocalizationResult r_unthinned = relocalize(
      hyp, new_cloud, target, changed, Eigen::Vector3d(1, 0, 0), unthinned, rng_unthinned);
  ASSERT_TRUE(r_unthinned.found) << r_unthinned.message;
  poseError(r_unthinned.X_new_old, truth, centroidOf(hyp), &rot, &trans);
  EXPECT_LT(trans, 0.003) << r_unthinned.message;
  EXPECT_LT(rot, 2.0) << r_unthinned.message;
  poseError(r1.X_new_old, truth, centroidOf(hyp), &rot, &trans);
  EXPECT_LT(trans, 0.003) << r1.message;
  EXPECT_LT(rot, 2.0) << r1.message;
  // ICP from the old pose alone does not get there.
  const ColoredIcpResult from_old = target.align(hyp, Eigen::Isometry3d::Identity());
  poseError(from_old.X_target_source, truth, centroidOf(hyp), &rot, &trans);
  EXPECT_GT(trans + rot * 0.001, 0.02);
  // A caller that ran that ICP already (the segmenter, to verify its result) passes it in: the
  // same search follows.
  Rng rng_given(5);
  const RelocalizationResult r_given =
      relocalize(hyp, new_cloud, target, changed, Eigen::Vector3d(1, 0, 0), one_thread, rng_given,
                 nullptr, &from_old);
  EXPECT_TRUE(r1.X_new_old.isApprox(r_given.X_new_old, 0.0));
  EXPECT_EQ(r1.num_inliers, r_given.num_inliers);
}

TEST(Relocalizer, InvalidInputsThrow) {
  RelocalizerConfig c;
  c.num_orientations = 0;
  EXPECT_NE(c.validate().find("num_orientations"), std::string::npos);
  c = RelocalizerConfig{};
  c.window_scales.clear();
  EXPECT_NE(c.validate().find("window_scales"), std::string::npos);
  c = RelocalizerConfig{};
  c.search_coarse_nn_eps = -0.5;
  EXPECT_NE(c.validate().find("search_coarse_nn_eps"), std::string::npos);
  Rng rng(1);
  const RgbdFrame f = boxFrame(Eigen::Isometry3d::Identity(), rng);
  const OrganizedCloud oc = makeOrganizedCloud(f);
  const ColoredIcpTarget target(oc.cloud);
  EXPECT_THROW(relocalize(PointCloud{}, oc, target, cv::Mat(480, 640, CV_8UC1, cv::Scalar(0)),
                          Eigen::Vector3d::Zero(), RelocalizerConfig{}, rng),
               Error);
  EXPECT_THROW(relocalize(oc.cloud, oc, target, cv::Mat(10, 10, CV_8UC1, cv::Scalar(0)),
                          Eigen::Vector3d::Zero(), RelocalizerConfig{}, rng),
               Error);
}

// ---- simulated YCB scenes -----------------------------------------------------------------

/// A simulated push: frames before, one object moved by a known motion, the frame after.
struct SimPush {
  std::unique_ptr<sim::World> world;
  int instance = 0;              ///< the moved object (1..K)
  cv::Mat instances_before;      ///< ground-truth instance image before the move
  OrganizedCloud before, after;  ///< stride-2 clouds of the first before-frame and the after
  Eigen::Isometry3d truth = Eigen::Isometry3d::Identity();  ///< X_WO_new * X_WO_old^-1
  Eigen::Vector3d direction_W = Eigen::Vector3d::Zero();    ///< horizontal move direction
  ChangeResult change;
};

/// Points of `instance` in `oc` according to the instance image.
std::vector<int> instancePoints(const OrganizedCloud& oc, const cv::Mat& inst, int instance) {
  std::vector<int> idx;
  for (int i = 0; i < static_cast<int>(oc.cloud.size()); ++i) {
    const Eigen::Vector2i px = oc.cloud.pixels[i];
    if (inst.at<std::uint16_t>(px.y(), px.x()) == instance) idx.push_back(i);
  }
  return idx;
}

/// Builds a 3-object spread scene, records 5 frames, moves its most visible object by
/// `distance_m` and `angle_deg` about z (in the free direction that keeps it on the table and in
/// view), lets it settle and records the frame after. distance 0 = nothing moves.
SimPush simulatePush(std::uint64_t seed, double distance_m, double angle_deg) {
  SimPush s;
  sim::SceneConfig cfg;
  cfg.seed = seed;
  cfg.objects_dir = test::ycbDir();
  cfg.layout = sim::Layout::kSpread;
  cfg.count = 3;
  s.world = sim::World::create(cfg);
  ChangeDetector detector;
  std::vector<RgbdFrame> frames;
  for (int i = 0; i < 5; ++i) {
    frames.push_back(s.world->captureFrame());
    detector.addBackground(frames.back());
  }
  CloudConfig cc;
  cc.pixel_stride = 2;
  s.before = makeOrganizedCloud(frames[0], cc);
  s.instances_before = s.world->renderInstances();
  const auto objects = s.world->objects();
  std::size_t most = 0;
  for (const auto& o : objects) {
    const std::size_t n = instancePoints(s.before, s.instances_before, o.instance).size();
    if (n > most) {
      most = n;
      s.instance = o.instance;
    }
  }
  const Eigen::Isometry3d X_old = objects[s.instance - 1].X_WO;
  if (distance_m > 0.0) {
    // The direction with the most clearance from the other objects that stays on the table and
    // in view (60 px margin).
    const CameraModel cam = s.world->cameraModel();
    const Eigen::Isometry3d X_CW = s.world->cameraPose().inverse();
    const auto& env = s.world->environment();
    double best = -1.0;
    for (int k = 0; k < 16; ++k) {
      const Eigen::Vector3d dir(std::cos(k * M_PI / 8), std::sin(k * M_PI / 8), 0.0);
      const Eigen::Vector3d p = X_old.translation() + distance_m * dir;
      if (std::abs(p.x() - env.table_center_W.x()) > env.table_half_size_m.x() - 0.1 ||
          std::abs(p.y() - env.table_center_W.y()) > env.table_half_size_m.y() - 0.1)
        continue;
      const auto uv = cam.project(X_CW * p);
      if (!uv || uv->x() < 60 || uv->y() < 60 || uv->x() > cam.width - 60 ||
          uv->y() > cam.height - 60)
        continue;
      double clearance = 1e9;
      for (const auto& o : objects)
        if (o.instance != s.instance)
          clearance = std::min(clearance, (o.X_WO.translation() - p).head<2>().norm());
      if (clearance > best) {
        best = clearance;
        s.direction_W = dir;
      }
    }
    EXPECT_GT(best, 0.0) << "no free direction";
    Eigen::Isometry3d X_new = X_old;
    X_new.linear() =
        Eigen::AngleAxisd(angle_deg * kDegToRad, Eigen::Vector3d::UnitZ()) * X_old.linear();
    X_new.translation() = X_old.translation() + distance_m * s.direction_W +
                          Eigen::Vector3d(0, 0, 0.002);  // 2 mm up: no start in penetration
    s.world->setObjectPose(s.instance, X_new);
  }
  s.world->settle(2.0);
  s.truth = s.world->objects()[s.instance - 1].X_WO * X_old.inverse();
  const RgbdFrame after = s.world->captureFrame();
  s.after = makeOrganizedCloud(after, cc);
  s.change = detector.detect(after);
  EXPECT_EQ(s.world->warningCount(), 0);
  return s;
}

struct Outcome {
  RelocalizationResult reloc;
  double rot_deg = 0.0, trans_m = 0.0;
};

Outcome run(const SimPush& s, const PointCloud& hyp, const RelocalizerConfig& config = {}) {
  const ColoredIcpTarget target(s.after.cloud);
  Rng rng(3);
  Outcome o;
  o.reloc = relocalize(hyp, s.after, target, s.change.changed, s.direction_W, config, rng);
  poseError(o.reloc.X_new_old, s.truth, centroidOf(hyp), &o.rot_deg, &o.trans_m);
  return o;
}

TEST(Relocalizer, SimulatedMoveOf5cmAnd15DegIsRecoveredAndVerified) {
  const SimPush s = simulatePush(11, 0.05, 15.0);
  ASSERT_TRUE(s.change.scene_changed) << s.change.message;
  const PointCloud hyp =
      s.before.cloud.subset(instancePoints(s.before, s.instances_before, s.instance));
  ASSERT_GT(hyp.size(), 300u);
  const Outcome o = run(s, hyp);
  ASSERT_TRUE(o.reloc.found) << o.reloc.message;
  EXPECT_LT(o.trans_m, 0.005) << o.reloc.message;
  EXPECT_LT(o.rot_deg, 2.0) << o.reloc.message;
  record("move5cm15deg", o.trans_m, o.rot_deg);
  const VerificationResult v = verifyMotion(hyp, o.reloc.X_new_old, s.after, s.change.changed);
  EXPECT_TRUE(v.verified) << v.reason;
  EXPECT_GT(v.confirmed.size(), hyp.size() / 2);

  // A hypothesis spanning two objects: the moved one plus the static neighbour's points nearest
  // to it, 30 % as many. Verification confirms (almost) only the moved object's points.
  int other = 0;
  double nearest = 1e9;
  for (const auto& obj : s.world->objects()) {
    if (obj.instance == s.instance) continue;
    const double d = (obj.X_WO.translation() -
                      s.truth.inverse() * s.world->objects()[s.instance - 1].X_WO.translation())
                         .norm();
    if (d < nearest) {
      nearest = d;
      other = obj.instance;
    }
  }
  std::vector<int> idx_b = instancePoints(s.before, s.instances_before, other);
  ASSERT_GT(idx_b.size(), 100u);
  const Eigen::Vector3d c_a = centroidOf(hyp);
  std::sort(idx_b.begin(), idx_b.end(), [&](int a, int b) {
    return (s.before.cloud.points_W[a].cast<double>() - c_a).norm() <
           (s.before.cloud.points_W[b].cast<double>() - c_a).norm();
  });
  idx_b.resize(std::min(idx_b.size(), hyp.size() * 3 / 10));
  std::vector<int> both = instancePoints(s.before, s.instances_before, s.instance);
  const std::size_t num_a = both.size();
  both.insert(both.end(), idx_b.begin(), idx_b.end());
  const PointCloud hyp2 = s.before.cloud.subset(both);
  const Outcome o2 = run(s, hyp2);
  ASSERT_TRUE(o2.reloc.found) << o2.reloc.message;
  EXPECT_LT(o2.trans_m, 0.005) << o2.reloc.message;
  EXPECT_LT(o2.rot_deg, 2.0) << o2.reloc.message;
  record("two_objects", o2.trans_m, o2.rot_deg);
  const VerificationResult v2 = verifyMotion(hyp2, o2.reloc.X_new_old, s.after, s.change.changed);
  EXPECT_TRUE(v2.verified) << v2.reason;
  ASSERT_FALSE(v2.confirmed.empty());
  const auto on_a = std::count_if(v2.confirmed.begin(), v2.confirmed.end(),
                                  [&](int i) { return static_cast<std::size_t>(i) < num_a; });
  EXPECT_GE(static_cast<double>(on_a), 0.9 * static_cast<double>(v2.confirmed.size()));
  ::testing::Test::RecordProperty(
      "two_objects_confirmed_on_moved",
      std::to_string(static_cast<double>(on_a) / static_cast<double>(v2.confirmed.size())));

  // Extension (§3.4.1): candidates lie on the moved object (by the instance image after).
  PointCloud confirmed_new = hyp2.subset(v2.confirmed).transformed(o2.reloc.X_new_old);
  const std::vector<int> cand = candidatePoints(confirmed_new, o2.reloc.X_new_old, s.after,
                                                s.change.changed, s.before.camera, s.before.X_WC);
  const cv::Mat inst_after = s.world->renderInstances();
  int on_object = 0;
  for (int i : cand) {
    const Eigen::Vector2i px = s.after.cloud.pixels[i];
    on_object += inst_after.at<std::uint16_t>(px.y(), px.x()) == s.instance ? 1 : 0;
  }
  ::testing::Test::RecordProperty("candidates", std::to_string(cand.size()));
  ::testing::Test::RecordProperty("candidates_on_moved", std::to_string(on_object));
  if (!cand.empty()) {
    EXPECT_GE(on_object, 0.8 * static_cast<double>(cand.size()));
  }
}

TEST(Relocalizer, SimulatedMoveOf12cmAnd40DegNeedsTheGlobalSearch) {
  // Seed 18 moves a sugar box, from whose old pose ICP converges 5.5 mm and 16 deg off. This case
  // shows what the global search adds; it is not a robustness figure: at 12 cm / 40 deg the search
  // met the target on 5 of 14 seeds tried (11-24), failing on rotationally symmetric objects and on
  // the pitcher and bleach bottle, where colour ICP drifts even from the true pose. The issue's
  // relocalization target (5 mm, 2 deg) is the 5 cm / 15 deg case above.
  const SimPush s = simulatePush(18, 0.12, 40.0);
  const PointCloud hyp =
      s.before.cloud.subset(instancePoints(s.before, s.instances_before, s.instance));
  ASSERT_GT(hyp.size(), 300u);
  // ICP from the old pose alone fails.
  const ColoredIcpTarget target(s.after.cloud);
  double rot, trans;
  const ColoredIcpResult from_old = target.align(hyp, Eigen::Isometry3d::Identity());
  poseError(from_old.X_target_source, s.truth, centroidOf(hyp), &rot, &trans);
  EXPECT_TRUE(trans > 0.02 || rot > 10.0) << trans << " m, " << rot << " deg";
  record("move12cm40deg_icp_from_old", trans, rot);
  // The global search finds it.
  const Outcome o = run(s, hyp);
  ASSERT_TRUE(o.reloc.found) << o.reloc.message;
  EXPECT_LT(o.trans_m, 0.005) << o.reloc.message;
  EXPECT_LT(o.rot_deg, 2.0) << o.reloc.message;
  record("move12cm40deg", o.trans_m, o.rot_deg);
  const VerificationResult v = verifyMotion(hyp, o.reloc.X_new_old, s.after, s.change.changed);
  EXPECT_TRUE(v.verified) << v.reason;
}

TEST(Relocalizer, StaticSceneIsRejectedByVerification) {
  const SimPush s = simulatePush(11, 0.0, 0.0);
  const PointCloud hyp =
      s.before.cloud.subset(instancePoints(s.before, s.instances_before, s.instance));
  const Outcome o = run(s, hyp);
  ASSERT_TRUE(o.reloc.found) << o.reloc.message;
  EXPECT_LT(o.trans_m, 0.005) << o.reloc.message;  // it stayed where it was
  record("static", o.trans_m, o.rot_deg);
  const VerificationResult v = verifyMotion(hyp, o.reloc.X_new_old, s.after, s.change.changed);
  EXPECT_FALSE(v.verified) << v.reason;
  EXPECT_TRUE(v.reason.find("motion too small") != std::string::npos ||
              v.reason.find("changed region") != std::string::npos)
      << v.reason;
}

}  // namespace
}  // namespace nudge
