// Grasp planning for the parallel gripper (thesis §4.3) on sampled boxes and cylinders whose
// grasps are known in closed form: a box is grasped across a pair of faces at its centre, a
// cylinder across its axis; a neighbour forces the free closing axis; walls and an oversized cube
// leave no grasp; the gripper's collision model against points just inside and outside its parts.

#include "nudge/grasp/grasp_planner.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "nudge/core/check.hpp"
#include "nudge/core/rng.hpp"

namespace nudge::grasp {
namespace {

constexpr double kTableZ = 0.75;

Plane table() {
  Plane p;
  p.normal = Eigen::Vector3d::UnitZ();
  p.d = -kTableZ;
  return p;
}

/// Appends the surface of a box (centre c, yaw about z, full sizes) sampled every `spacing` on
/// each face, with outward normals.
void addBox(PointCloud& cloud, const Eigen::Vector3d& c, double yaw, const Eigen::Vector3d& size,
            double spacing, bool with_normals = true) {
  const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  for (int axis = 0; axis < 3; ++axis)
    for (const double s : {-1.0, 1.0}) {
      const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
      const int n1 = static_cast<int>(std::round(size[a1] / spacing));
      const int n2 = static_cast<int>(std::round(size[a2] / spacing));
      for (int i = 0; i <= n1; ++i)
        for (int j = 0; j <= n2; ++j) {
          Eigen::Vector3d q;
          q[axis] = 0.5 * s * size[axis];
          q[a1] = -0.5 * size[a1] + size[a1] * i / n1;
          q[a2] = -0.5 * size[a2] + size[a2] * j / n2;
          Eigen::Vector3d n = Eigen::Vector3d::Zero();
          n[axis] = s;
          const Eigen::Vector3f p = (c + R * q).cast<float>();
          if (with_normals)
            cloud.push_back(p, (R * n).cast<float>(), Rgb8::Zero(), PointCloud::noPixel());
          else
            cloud.push_back(p);
        }
    }
}

/// A vertical cylinder standing on z = base_z: side and both caps, with outward normals.
PointCloud cylinder(const Eigen::Vector2d& xy, double base_z, double r, double h, double spacing) {
  PointCloud cloud;
  const int na = static_cast<int>(std::round(2 * M_PI * r / spacing));
  const int nh = static_cast<int>(std::round(h / spacing));
  for (int i = 0; i < na; ++i) {
    const double t = 2 * M_PI * i / na;
    const Eigen::Vector3d n(std::cos(t), std::sin(t), 0.0);
    for (int j = 0; j <= nh; ++j)
      cloud.push_back(Eigen::Vector3d(xy.x() + r * n.x(), xy.y() + r * n.y(), base_z + h * j / nh)
                          .cast<float>(),
                      n.cast<float>(), Rgb8::Zero(), PointCloud::noPixel());
  }
  for (double x = -r; x <= r; x += spacing)
    for (double y = -r; y <= r; y += spacing) {
      if (x * x + y * y > r * r) continue;
      for (const double s : {0.0, 1.0})
        cloud.push_back(Eigen::Vector3d(xy.x() + x, xy.y() + y, base_z + s * h).cast<float>(),
                        Eigen::Vector3f(0, 0, s > 0 ? 1.0f : -1.0f), Rgb8::Zero(),
                        PointCloud::noPixel());
    }
  return cloud;
}

/// Table points around (cx, cy), every 5 mm over a square of half-size `half`.
void addTable(PointCloud& scene, double cx, double cy, double half) {
  for (double x = -half; x <= half; x += 0.005)
    for (double y = -half; y <= half; y += 0.005)
      scene.push_back(Eigen::Vector3f(static_cast<float>(cx + x), static_cast<float>(cy + y),
                                      static_cast<float>(kTableZ)));
}

Eigen::Vector3d horizontal(const Eigen::Vector3d& v) { return {v.x(), v.y(), 0.0}; }

/// No candidate's gripper, at its open width, touches `points` anywhere on its straight approach
/// from the pregrasp pose (checked at 21 poses along it and by the swept test).
void expectCollisionFree(const GraspPlan& plan, const std::vector<Eigen::Vector3f>& points,
                         const GraspPlannerConfig& config) {
  const GripperModel gripper;
  for (const GraspCandidate& c : plan.candidates) {
    for (int s = 0; s <= 20; ++s) {
      const Eigen::Isometry3d X =
          c.X_WG * Eigen::Translation3d(0, 0, -config.pregrasp_distance_m * s / 20.0);
      ASSERT_FALSE(gripperCollides(gripper, X, c.width_m, points, config.collision_margin_m))
          << "candidate at " << c.X_WG.translation().transpose() << " step " << s;
    }
    EXPECT_FALSE(gripperSweepCollides(gripper, c.X_WG, c.width_m, config.pregrasp_distance_m,
                                      points, config.collision_margin_m));
  }
}

/// Box checks of test 1: centred on the box's vertical axis, closing across a pair of faces,
/// contact width the face distance, opening within the aperture, nothing below the table.
void expectBoxGrasp(const GraspPlan& plan, const Eigen::Vector3d& c, double yaw,
                    const Eigen::Vector3d& size) {
  ASSERT_EQ(plan.status, GraspPlanStatus::kPlanned) << plan.message;
  const GraspCandidate& best = plan.best();
  const GripperModel gripper;
  EXPECT_LE(horizontal(best.X_WG.translation() - c).norm(), 0.005);
  const Eigen::Vector3d y = best.X_WG.linear().col(1);
  const Eigen::Vector3d f1(std::cos(yaw), std::sin(yaw), 0.0), f2(-std::sin(yaw), std::cos(yaw), 0);
  const double along1 = std::abs(y.dot(f1)), along2 = std::abs(y.dot(f2));
  ASSERT_TRUE(along1 > 0.98 || along2 > 0.98) << "y_G = " << y.transpose();
  const double face_distance = along1 > 0.98 ? size.x() : size.y();
  EXPECT_NEAR(best.contact_width_m, face_distance, 0.003);
  EXPECT_NEAR(best.width_m, best.contact_width_m + 2 * GraspPlannerConfig{}.clearance_m, 1e-9);
  EXPECT_LE(best.width_m, gripper.max_width_m);
  EXPECT_GE(gripperPlaneDistance(gripper, best.X_WG, best.width_m, 0.0, table()), 0.0);
  EXPECT_GE(gripperPlaneDistance(gripper, best.X_WG_pregrasp, best.width_m, 0.0, table()), 0.0);
  EXPECT_GT(best.antipodal, 0.9);
  EXPECT_GE(best.score, 0.0);
  EXPECT_LE(best.score, 1.0);
  // The contacts lie on the two faces, on either side of the centre.
  EXPECT_NEAR((best.contact_finger_W - best.contact_thumb_W).dot(y), face_distance, 0.003);
  // The pregrasp pose is the grasp pose backed off along -z_G.
  EXPECT_NEAR(
      (best.X_WG.translation() - best.X_WG_pregrasp.translation()).dot(best.X_WG.linear().col(2)),
      GraspPlannerConfig{}.pregrasp_distance_m, 1e-9);
  // Best first, those on an edge after the others (min_pad_inset_m).
  const double min_inset = GraspPlannerConfig{}.min_pad_inset_m;
  for (std::size_t i = 1; i < plan.candidates.size(); ++i) {
    const GraspCandidate &a = plan.candidates[i - 1], &b = plan.candidates[i];
    if ((a.pad_inset_m < min_inset) == (b.pad_inset_m < min_inset)) {
      EXPECT_LE(b.score, a.score);
    }
    EXPECT_FALSE(a.pad_inset_m < min_inset && b.pad_inset_m >= min_inset);
  }
}

// 1. A 6 x 4 x 12 cm box standing on the table, turned 25 deg about z.
TEST(GraspPlanner, BoxIsGraspedAcrossFacesAtItsCentre) {
  const Eigen::Vector3d size(0.06, 0.04, 0.12);
  const double yaw = 25.0 * M_PI / 180.0;
  const Eigen::Vector3d c(0.55, 0.02, kTableZ + 0.06);
  GraspInput in;
  addBox(in.object_W, c, yaw, size, 0.003);
  addTable(in.scene_W, 0.55, 0.02, 0.25);
  in.support_W = table();
  const GraspPlan plan = planGrasps(in);
  expectBoxGrasp(plan, c, yaw, size);
  EXPECT_GT(plan.num_evaluated, 1000);
  EXPECT_GT(plan.num_too_wide, 0);  // the 12 cm height and the diagonals
  EXPECT_LE(static_cast<int>(plan.candidates.size()), GraspPlannerConfig{}.max_candidates);
  // The same with normals estimated by the planner.
  GraspInput bare = in;
  bare.object_W.clear();
  addBox(bare.object_W, c, yaw, size, 0.003, /*with_normals=*/false);
  expectBoxGrasp(planGrasps(bare), c, yaw, size);
}

// 1b. The same box with 1 mm Gaussian noise on every point and the normals estimated: the
// contact width stays within 3 mm and the grasp centred.
TEST(GraspPlanner, NoisyBoxWithEstimatedNormals) {
  const Eigen::Vector3d size(0.06, 0.04, 0.12);
  const double yaw = -40.0 * M_PI / 180.0;
  const Eigen::Vector3d c(0.6, -0.1, kTableZ + 0.06);
  GraspInput in;
  addBox(in.object_W, c, yaw, size, 0.003, /*with_normals=*/false);
  Rng rng(11);
  for (auto& p : in.object_W.points_W)
    p += Eigen::Vector3d(rng.normal(0, 0.001), rng.normal(0, 0.001), rng.normal(0, 0.001))
             .cast<float>();
  in.support_W = table();
  const GraspPlan plan = planGrasps(in);
  ASSERT_EQ(plan.status, GraspPlanStatus::kPlanned) << plan.message;
  const GraspCandidate& best = plan.best();
  EXPECT_LE(horizontal(best.X_WG.translation() - c).norm(), 0.005);
  const Eigen::Vector3d y = best.X_WG.linear().col(1);
  const Eigen::Vector3d f1(std::cos(yaw), std::sin(yaw), 0.0), f2(-std::sin(yaw), std::cos(yaw), 0);
  const bool along1 = std::abs(y.dot(f1)) > 0.98;
  ASSERT_TRUE(along1 || std::abs(y.dot(f2)) > 0.98) << "y_G = " << y.transpose();
  // The extremes of noisy faces lie ~2 sigma outside them.
  EXPECT_NEAR(best.contact_width_m, along1 ? size.x() : size.y(), 0.006);
}

// 2. A cylinder r = 3.5 cm, h = 10 cm: closed across its axis, 7 cm wide.
TEST(GraspPlanner, CylinderIsGraspedAcrossItsAxis) {
  const double r = 0.035, h = 0.10;
  const Eigen::Vector2d xy(0.5, -0.05);
  GraspInput in;
  in.object_W = cylinder(xy, kTableZ, r, h, 0.003);
  addTable(in.scene_W, xy.x(), xy.y(), 0.25);
  in.support_W = table();
  const GraspPlan plan = planGrasps(in);
  ASSERT_EQ(plan.status, GraspPlanStatus::kPlanned) << plan.message;
  const GraspCandidate& best = plan.best();
  const Eigen::Vector3d p = best.X_WG.translation();
  const Eigen::Vector3d axis_point(xy.x(), xy.y(), kTableZ);
  // The grasp centre on the axis, the closing line through it and across it.
  EXPECT_LE(horizontal(p - axis_point).norm(), 0.005);
  const Eigen::Vector3d y = best.X_WG.linear().col(1), z = best.X_WG.linear().col(2);
  EXPECT_LT(std::abs(y.z()), 0.02);
  EXPECT_NEAR(best.contact_width_m, 2 * r, 0.003);
  // Top-down (along the axis) or from the side (perpendicular to it).
  EXPECT_TRUE(z.z() < -0.999 || std::abs(z.z()) < 0.001) << "z_G = " << z.transpose();
  EXPECT_NEAR(p.z(), kTableZ + 0.5 * h, 0.011);  // mid-height (the 1 cm position grid)
  EXPECT_GT(best.antipodal, 0.9);
}

// 3a. A neighbour 2 cm beside the box's 4 cm side: no candidate touches it and the box is closed
// along its 6 cm side, the axis that keeps the jaws away from the neighbour.
TEST(GraspPlanner, NeighbourForcesTheFreeClosingAxis) {
  const Eigen::Vector3d size(0.06, 0.04, 0.12);
  const Eigen::Vector3d c(0.55, 0.0, kTableZ + 0.06);
  GraspInput in;
  addBox(in.object_W, c, 0.0, size, 0.003);
  PointCloud neighbour;
  addBox(neighbour, {0.55, 0.02 + 0.02 + 0.03, kTableZ + 0.06}, 0.0, {0.08, 0.06, 0.12}, 0.004,
         false);
  addTable(in.scene_W, 0.55, 0.0, 0.25);
  for (const auto& q : neighbour.points_W) in.scene_W.push_back(q);
  in.support_W = table();
  const GraspPlannerConfig config;
  const GraspPlan plan = planGrasps(in, {}, config);
  ASSERT_EQ(plan.status, GraspPlanStatus::kPlanned) << plan.message;
  EXPECT_GT(plan.num_colliding, 0);
  expectCollisionFree(plan, neighbour.points_W, config);
  const GraspCandidate& best = plan.best();
  EXPECT_GT(std::abs(best.X_WG.linear().col(1).x()), 0.98) << best.X_WG.linear();
  EXPECT_NEAR(best.contact_width_m, 0.06, 0.003);
  EXPECT_LE(horizontal(best.X_WG.translation() - c).norm(), 0.005);
}

// 3b. Walls 1 cm from every side of the box, taller than it: no gripper fits.
TEST(GraspPlanner, BoxedInObjectHasNoGrasp) {
  const Eigen::Vector3d size(0.06, 0.04, 0.12);
  const Eigen::Vector3d c(0.55, 0.0, kTableZ + 0.06);
  GraspInput in;
  addBox(in.object_W, c, 0.0, size, 0.003);
  const double gap = 0.01, t = 0.02, hw = kTableZ + 0.07;
  addBox(in.scene_W, {0.55 + 0.03 + gap + t / 2, 0, hw}, 0, {t, 0.12, 0.14}, 0.004, false);
  addBox(in.scene_W, {0.55 - 0.03 - gap - t / 2, 0, hw}, 0, {t, 0.12, 0.14}, 0.004, false);
  addBox(in.scene_W, {0.55, 0.02 + gap + t / 2, hw}, 0, {0.12, t, 0.14}, 0.004, false);
  addBox(in.scene_W, {0.55, -0.02 - gap - t / 2, hw}, 0, {0.12, t, 0.14}, 0.004, false);
  in.support_W = table();
  const GraspPlan plan = planGrasps(in);
  EXPECT_EQ(plan.status, GraspPlanStatus::kNoCandidate);
  EXPECT_TRUE(plan.candidates.empty());
  EXPECT_NE(plan.message.find("collide"), std::string::npos) << plan.message;
  EXPECT_GT(plan.num_colliding, 0);
  EXPECT_THROW(plan.best(), Error);
}

// 4. A 15 cm cube: wider than the 10 cm aperture in every direction.
TEST(GraspPlanner, CubeWiderThanTheApertureHasNoGrasp) {
  GraspInput in;
  addBox(in.object_W, {0.55, 0.0, kTableZ + 0.075}, 0.3, {0.15, 0.15, 0.15}, 0.004);
  in.support_W = table();
  const GraspPlan plan = planGrasps(in);
  EXPECT_EQ(plan.status, GraspPlanStatus::kNoCandidate);
  EXPECT_NE(plan.message.find("wider than the aperture"), std::string::npos) << plan.message;
  EXPECT_GT(plan.num_too_wide, 0);
  EXPECT_EQ(plan.num_colliding, 0);
}

// 4b. A lying pudding box, 11 x 8.8 x 3.5 cm: across its 8.8 cm the 10-cm hand has 6 mm of
// room on each side, less than clearance_m. It is grasped across those faces with the jaws fully
// open; with at least clearance_m of room required it has no grasp at all.
TEST(GraspPlanner, AnObjectNearlyAsWideAsTheHandIsGraspedWithTheJawsFullyOpen) {
  const Eigen::Vector3d size(0.11, 0.088, 0.035);
  const Eigen::Vector3d c(0.55, 0.0, kTableZ + 0.0175);
  GraspInput in;
  addBox(in.object_W, c, 0.0, size, 0.003);
  addTable(in.scene_W, 0.55, 0.0, 0.25);
  in.support_W = table();
  const GraspPlan plan = planGrasps(in);
  ASSERT_EQ(plan.status, GraspPlanStatus::kPlanned) << plan.message;
  const GraspCandidate& best = plan.best();
  EXPECT_GT(std::abs(best.X_WG.linear().col(1).y()), 0.98);  // closing across the 8.8 cm
  EXPECT_NEAR(best.contact_width_m, 0.088, 0.003);
  EXPECT_DOUBLE_EQ(best.width_m, GripperModel{}.max_width_m);
  EXPECT_LE(horizontal(best.X_WG.translation() - c).norm(), 0.005);
  EXPECT_GE(gripperPlaneDistance(GripperModel{}, best.X_WG, best.width_m, 0.0, table()),
            GraspPlannerConfig{}.collision_margin_m);
  // The tight grasps come last: a box 5 cm wide the other way is closed across the 5 cm, though
  // a neighbour 2.6 cm beyond those pads scores that grasp's clearance lower.
  GraspInput two_ways;
  addBox(two_ways.object_W, {0.55, 0.0, kTableZ + 0.042}, 0.0, {0.088, 0.05, 0.084}, 0.003);
  addBox(two_ways.scene_W, {0.55, 0.085, kTableZ + 0.05}, 0.0, {0.10, 0.02, 0.10}, 0.004);
  two_ways.support_W = table();
  const GraspPlan across = planGrasps(two_ways);
  ASSERT_EQ(across.status, GraspPlanStatus::kPlanned) << across.message;
  EXPECT_NEAR(across.best().contact_width_m, 0.05, 0.003);
  GraspPlannerConfig roomy;
  roomy.min_clearance_m = roomy.clearance_m;
  const GraspPlan none = planGrasps(in, {}, roomy);
  EXPECT_EQ(none.status, GraspPlanStatus::kNoCandidate) << none.message;
  EXPECT_GT(none.num_too_wide, 0);
}

// 4d. The pad's inset, in closed form for a top-down grasp of a standing box whose closing axis
// is along a face normal: the least of the pad centre's distances to the top, to the bottom and,
// along x_G, to the box's side. Grasps with less than min_pad_inset_m come after every other; a
// box lower than the pads (a lying gelatin box, 2.8 cm) has only such top-down grasps and still
// gets them.
TEST(GraspPlanner, GraspsOnAnEdgeComeAfterTheOthers) {
  const Eigen::Vector3d size(0.06, 0.05, 0.085);  // a standing potted meat can, as a box
  const Eigen::Vector3d c(0.55, 0.0, kTableZ + 0.0425);
  GraspInput in;
  addBox(in.object_W, c, 0.0, size, 0.003);
  addTable(in.scene_W, 0.55, 0.0, 0.25);
  in.support_W = table();
  GraspPlannerConfig all;
  all.max_candidates = 100000;
  all.duplicate_distance_m = 0.0;
  const auto topDownAlongFaces = [](const GraspCandidate& g) {
    const Eigen::Vector3d x = g.X_WG.linear().col(0);
    return g.tilt_deg == 0.0 && (std::abs(x.x()) > 0.999 || std::abs(x.y()) > 0.999);
  };
  // In closed form, for such a grasp of a box centred at `centre`.
  const auto inset = [](const GraspCandidate& g, const Eigen::Vector3d& centre,
                        const Eigen::Vector3d& box) {
    const Eigen::Vector3d x = g.X_WG.linear().col(0), p = g.X_WG.translation() - centre;
    const double half_x = std::abs(x.x()) > 0.999 ? 0.5 * box.x() : 0.5 * box.y();
    return std::min({0.5 * box.z() - p.z(), p.z() + 0.5 * box.z(), half_x - std::abs(p.dot(x))});
  };
  GraspPlannerConfig by_score = all;
  by_score.min_pad_inset_m = 0.0;
  const GraspPlan scored = planGrasps(in, {}, by_score), tiered = planGrasps(in, {}, all);
  ASSERT_EQ(tiered.status, GraspPlanStatus::kPlanned) << tiered.message;
  ASSERT_EQ(tiered.candidates.size(), scored.candidates.size());
  int checked = 0, on_edge = 0;
  bool seen_edge = false, reordered = false;
  for (std::size_t i = 0; i < tiered.candidates.size(); ++i) {
    const GraspCandidate& g = tiered.candidates[i];
    if (topDownAlongFaces(g)) {
      ++checked;
      EXPECT_NEAR(g.pad_inset_m, inset(g, c, size), 0.002) << g.X_WG.translation().transpose();
    }
    const bool is_edge = g.pad_inset_m < all.min_pad_inset_m;
    on_edge += is_edge;
    EXPECT_FALSE(seen_edge && !is_edge) << "a grasp inside the outline after one on an edge: " << i;
    seen_edge |= is_edge;
    reordered |= (scored.candidates[i].pad_inset_m < all.min_pad_inset_m) != is_edge;
  }
  EXPECT_GT(checked, 10);
  EXPECT_GT(on_edge, 0);
  EXPECT_TRUE(reordered);  // by score alone, some grasp on an edge beats one inside
  EXPECT_GE(tiered.best().pad_inset_m, all.min_pad_inset_m);

  const Eigen::Vector3d flat_size(0.089, 0.073, 0.028), flat_c(0.55, 0.0, kTableZ + 0.014);
  GraspInput low;
  addBox(low.object_W, flat_c, 0.0, flat_size, 0.003);
  addTable(low.scene_W, 0.55, 0.0, 0.25);
  low.support_W = table();
  const GraspPlan flat = planGrasps(low, {}, all);
  ASSERT_EQ(flat.status, GraspPlanStatus::kPlanned) << flat.message;
  int flat_checked = 0;
  for (const GraspCandidate& g : flat.candidates) {
    if (g.tilt_deg == 0.0) {
      EXPECT_LT(g.pad_inset_m, all.min_pad_inset_m);
    }
    if (!topDownAlongFaces(g)) continue;
    ++flat_checked;
    EXPECT_NEAR(g.pad_inset_m, inset(g, flat_c, flat_size), 0.002);
  }
  EXPECT_GT(flat_checked, 0);
}

// 4c. A standing square prism (5 x 5 x 12 cm) closed across its diagonal: each pad meets a
// vertical edge, where the two faces' normals (+-45 deg to y_G) average to y_G exactly while no
// point of either face is inside the 26.6 deg cone. Without the per-point share the planner takes
// such edge grasps (a YCB cracker box turned in the jaws and dropped this way); with it every
// grasp closes across a pair of faces.
TEST(GraspPlanner, PadsOnEdgesAreNotAntipodal) {
  const double yaw = 0.3;
  GraspInput in;
  addBox(in.object_W, {0.55, 0.0, kTableZ + 0.06}, yaw, {0.05, 0.05, 0.12}, 0.003);
  in.support_W = table();
  const Eigen::Vector3d face1(std::cos(yaw), std::sin(yaw), 0.0), face2(-face1.y(), face1.x(), 0);
  const double cos_cone = std::cos(std::atan(GraspPlannerConfig{}.friction_coefficient));
  const auto onEdges = [&](const GraspCandidate& c) {
    const Eigen::Vector3d y = c.X_WG.linear().col(1);
    return std::max(std::abs(y.dot(face1)), std::abs(y.dot(face2))) < cos_cone;
  };
  GraspPlannerConfig all;  // every accepted candidate, not the best 20
  all.max_candidates = 100000;
  all.duplicate_distance_m = 0.0;
  const GraspPlan plan = planGrasps(in, GripperModel{}, all);
  ASSERT_EQ(plan.status, GraspPlanStatus::kPlanned) << plan.message;
  for (const GraspCandidate& c : plan.candidates)
    EXPECT_FALSE(onEdges(c)) << "y_G = " << c.X_WG.linear().col(1).transpose();
  GraspPlannerConfig mean_normal_only = all;
  mean_normal_only.min_patch_share_in_cone = 0.0;
  const GraspPlan lenient = planGrasps(in, GripperModel{}, mean_normal_only);
  ASSERT_EQ(lenient.status, GraspPlanStatus::kPlanned) << lenient.message;
  int edge_grasps = 0;
  for (const GraspCandidate& c : lenient.candidates) edge_grasps += onEdges(c);
  EXPECT_GT(edge_grasps, 0) << lenient.message;
  EXPECT_GT(plan.num_not_antipodal, lenient.num_not_antipodal);
}

// 4d. The hold rule's volume and centre of mass in closed form: a box (grid along its faces and
// turned 30 deg against them), a cylinder lying on its side, and an L of two boxes.
TEST(GraspPlanner, MassEstimateOfBoxesAndALyingCylinder) {
  const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d c(0.55, 0.02, kTableZ + 0.06);
  PointCloud box;
  addBox(box, c, 0.0, {0.06, 0.04, 0.12}, 0.003);
  for (const double turn : {0.0, M_PI / 6}) {
    const Eigen::Vector3d e1(std::cos(turn), std::sin(turn), 0.0), e2 = up.cross(e1);
    const MassEstimate m = estimateMass(box.points_W, c, e1, e2, up, 0.01);
    EXPECT_NEAR(m.volume_m3, 0.06 * 0.04 * 0.12, 0.1 * 0.06 * 0.04 * 0.12) << "turn " << turn;
    EXPECT_LE((m.centroid_W - c).norm(), 0.003) << "turn " << turn;
  }
  // A 25-cm cylinder of radius 3.4 cm (a bleach bottle's size) lying along x.
  const double r = 0.034, len = 0.25;
  PointCloud standing = cylinder({0.0, 0.0}, -0.5 * len, r, len, 0.003);
  std::vector<Eigen::Vector3f> lying;
  const Eigen::Vector3d axis_centre(0.5, -0.1, kTableZ + r);
  for (const auto& p : standing.points_W)
    lying.push_back((axis_centre + Eigen::Vector3d(p.z(), p.y(), p.x())).cast<float>());
  const MassEstimate mc = estimateMass(lying, axis_centre, Eigen::Vector3d::UnitX(),
                                       Eigen::Vector3d::UnitY(), up, 0.01);
  EXPECT_NEAR(mc.volume_m3, M_PI * r * r * len, 0.1 * M_PI * r * r * len);
  EXPECT_LE((mc.centroid_W - axis_centre).norm(), 0.003);
  // An L: the 6 x 4 x 12 box and a 10 x 4 x 4 bar beside its foot; the centre of mass moves
  // towards the bar by its share of the volume.
  PointCloud l = box;
  const Eigen::Vector3d bar_c = c + Eigen::Vector3d(0.08, 0.0, -0.04);
  addBox(l, bar_c, 0.0, {0.10, 0.04, 0.04}, 0.003);
  const double v_box = 0.06 * 0.04 * 0.12, v_bar = 0.10 * 0.04 * 0.04;
  const Eigen::Vector3d com = (v_box * c + v_bar * bar_c) / (v_box + v_bar);
  const MassEstimate ml = estimateMass(l.points_W, c, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), up, 0.01);
  EXPECT_NEAR(ml.volume_m3, v_box + v_bar, 0.1 * (v_box + v_bar));
  EXPECT_LE((ml.centroid_W - com).norm(), 0.005) << ml.centroid_W.transpose() << " vs " << com.transpose();
  EXPECT_THROW(estimateMass(box.points_W, c, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), up, 0.0), Error);
}

// 4e. The hold rule: a 25 x 6 x 6 cm bar lying on the table with neighbours along both sides of
// its middle 16 cm, so that the jaws fit only at its ends, 10 cm or more from its centre. As
// dense as water (0.9 kg), its weight's torque there (> 0.88 N m) exceeds what the pads resist
// (2 x 0.02 m x 10 N = 0.4 N m), and the grasps the rule leaves near the centre collide: no
// grasp. A tenth as dense, or with the rule off, the ends are grasped.
TEST(GraspPlanner, AHeavyBarIsNotGrippedFarFromItsCentre) {
  const Eigen::Vector3d c(0.55, 0.0, kTableZ + 0.03), size(0.25, 0.06, 0.06);
  GraspInput in;
  addBox(in.object_W, c, 0.0, size, 0.003);
  for (const double side : {-1.0, 1.0})
    addBox(in.scene_W, {c.x(), side * (0.03 + 0.01 + 0.01), kTableZ + 0.05}, 0.0, {0.16, 0.02, 0.10},
           0.004, false);
  in.support_W = table();
  const GripperModel gripper;
  GraspPlannerConfig strict;
  strict.keep_not_holding = false;
  const GraspPlan heavy = planGrasps(in, gripper, strict);
  EXPECT_EQ(heavy.status, GraspPlanStatus::kNoCandidate);
  EXPECT_NE(heavy.message.find("collide"), std::string::npos) << heavy.message;
  EXPECT_GT(heavy.num_not_holding, 0) << heavy.message;
  EXPECT_NEAR(heavy.estimated_mass_kg, 1000.0 * size.prod(), 0.1 * 1000.0 * size.prod());
  EXPECT_LE((heavy.estimated_com_W - c).norm(), 0.006);  // half a 1-cm column: the grid's phase
  // By default the grasps the rule rejects are kept, ranked last: here there are only those, at
  // the bar's free ends, each with more torque than the pads resist.
  const GraspPlan kept = planGrasps(in, gripper);
  ASSERT_EQ(kept.status, GraspPlanStatus::kPlanned) << kept.message;
  EXPECT_NE(kept.message.find("ranked last"), std::string::npos) << kept.message;
  for (const GraspCandidate& g : kept.candidates) {
    EXPECT_FALSE(g.holds);
    EXPECT_GE(std::abs(g.X_WG.translation().x() - c.x()), 0.09) << g.X_WG.translation().transpose();
    EXPECT_GT(g.weight_torque_nm, 2.0 * gripper.pad_torsional_friction_m * gripper.grip_force_n);
  }
  // Without the walls the bar can be gripped at its middle: those grasps hold and come first.
  GraspInput free_bar = in;
  free_bar.scene_W = PointCloud();
  const GraspPlan mixed = planGrasps(free_bar, gripper);
  ASSERT_EQ(mixed.status, GraspPlanStatus::kPlanned) << mixed.message;
  ASSERT_TRUE(mixed.best().holds) << mixed.message;
  EXPECT_LE(std::abs(mixed.best().X_WG.translation().x() - c.x()), 0.03);
  bool seen_not_holding = false;
  for (const GraspCandidate& g : mixed.candidates) {
    EXPECT_FALSE(seen_not_holding && g.holds) << "a holding grasp after one that does not hold";
    seen_not_holding |= !g.holds;
  }

  GraspPlannerConfig light;
  light.assumed_density_kg_m3 = 100.0;
  const GraspPlan ends = planGrasps(in, gripper, light);
  ASSERT_EQ(ends.status, GraspPlanStatus::kPlanned) << ends.message;
  const double max_torque = 2.0 * gripper.pad_torsional_friction_m * gripper.grip_force_n;
  for (const GraspCandidate& g : ends.candidates) {
    EXPECT_GE(std::abs(g.X_WG.translation().x() - c.x()), 0.09) << g.X_WG.translation().transpose();
    EXPECT_LE(g.weight_torque_nm, max_torque);
    EXPECT_GT(g.weight_torque_nm, 0.0);
  }
  GraspPlannerConfig off;
  off.assumed_density_kg_m3 = 0.0;
  const GraspPlan unchecked = planGrasps(in, gripper, off);
  ASSERT_EQ(unchecked.status, GraspPlanStatus::kPlanned) << unchecked.message;
  EXPECT_EQ(unchecked.num_not_holding, 0);
  EXPECT_EQ(unchecked.estimated_mass_kg, 0.0);

  // Too heavy for the pads' friction wherever it is gripped: 2 x 1.2 x 3 N < 0.9 kg x g.
  GripperModel weak;
  weak.grip_force_n = 3.0;
  const GraspPlan slips = planGrasps(in, weak, strict);
  EXPECT_EQ(slips.status, GraspPlanStatus::kNoCandidate);
  EXPECT_NE(slips.message.find("weigh more than"), std::string::npos) << slips.message;
  weak.grip_force_n = 0.0;
  EXPECT_NE(weak.validate().find("grip_force_n"), std::string::npos);
}

// 4b. A lying gelatin box (8.9 x 7.3 x 2.8 cm) whose points carry a layer down to 1.5 cm under
// the table, as fused views a centimetre off leave one: those points are dropped, so the box's
// volume, centre of mass and grasps are those of the box alone (closed form); taken at face
// value, the layer adds half the box's mass and pulls its centre down.
TEST(GraspPlanner, ObjectPointsBelowTheSupportAreDropped) {
  const Eigen::Vector3d size(0.089, 0.073, 0.028);
  const Eigen::Vector3d c(0.55, 0.02, kTableZ + 0.5 * size.z());
  GraspInput in;
  addBox(in.object_W, c, 0.3, size, 0.003);
  PointCloud layer;
  addBox(layer, {c.x(), c.y(), kTableZ - 0.011}, 0.3, {size.x(), size.y(), 0.008}, 0.003);
  for (int i = 0; i < static_cast<int>(layer.size()); ++i)
    in.object_W.push_back(layer.points_W[static_cast<std::size_t>(i)],
                          layer.normals_W[static_cast<std::size_t>(i)], Rgb8::Zero(),
                          PointCloud::noPixel());
  addTable(in.scene_W, 0.55, 0.02, 0.25);
  in.support_W = table();
  const GripperModel gripper;
  GraspPlannerConfig drop;
  drop.drop_object_below_support = true;
  const GraspPlan plan = planGrasps(in, gripper, drop);
  ASSERT_EQ(plan.status, GraspPlanStatus::kPlanned) << plan.message;
  EXPECT_GT(plan.num_object_below_support, 300);
  EXPECT_NE(plan.message.find("below the support dropped"), std::string::npos) << plan.message;
  EXPECT_NEAR(plan.estimated_mass_kg, 1000.0 * size.prod(), 0.1 * 1000.0 * size.prod());
  EXPECT_LE((plan.estimated_com_W - c).norm(), 0.006);
  for (const GraspCandidate& g : plan.candidates)
    EXPECT_GE(gripperPlaneDistance(gripper, g.X_WG, g.width_m, 0.1, table()), 0.005);

  // The default keeps every point (opt-in), as does a margin deeper than the layer.
  for (const bool deep_margin : {false, true}) {
    GraspPlannerConfig keep_all;
    if (deep_margin) {
      keep_all.drop_object_below_support = true;
      keep_all.object_below_support_m = 1.0;
    }
    const GraspPlan through = planGrasps(in, gripper, keep_all);
    EXPECT_EQ(through.num_object_below_support, 0);
    EXPECT_GT(through.estimated_mass_kg, 1.4 * 1000.0 * size.prod());
    EXPECT_LT(through.estimated_com_W.z(), c.z() - 0.005);
  }
  GraspPlannerConfig keep_all;
  keep_all.object_below_support_m = -0.01;
  EXPECT_NE(keep_all.validate().find("object_below_support_m"), std::string::npos);
}

// 5. The collision model against points just inside and just outside its parts.
TEST(GraspPlanner, GripperCollisionModelMatchesItsBoxes) {
  const GripperModel g;
  Eigen::Isometry3d X_WG = Eigen::Isometry3d::Identity();
  X_WG.linear() =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  X_WG.translation() = Eigen::Vector3d(0.5, 0.1, 0.9);
  const double w = 0.06;
  const double pad_y = 0.5 * w + g.pad_half_m.y();  // finger pad centre, 0.037
  const auto at = [&](double x, double y, double z) {
    return std::vector<Eigen::Vector3f>{(X_WG * Eigen::Vector3d(x, y, z)).cast<float>()};
  };
  // Inside the finger pad near its corner; 0.5 mm beyond its outer face.
  EXPECT_TRUE(gripperCollides(g, X_WG, w, at(0.012, pad_y + 0.0065, 0.013), 0.0));
  EXPECT_FALSE(gripperCollides(g, X_WG, w, at(0.0, pad_y + 0.0075, 0.0), 0.0));
  EXPECT_TRUE(gripperCollides(g, X_WG, w, at(0.0, pad_y + 0.0075, 0.0), 0.001));
  // The thumb pad, mirrored.
  EXPECT_TRUE(gripperCollides(g, X_WG, w, at(-0.012, -pad_y - 0.0065, -0.013), 0.0));
  // Between the pads: 3 cm from each inner face.
  EXPECT_FALSE(gripperCollides(g, X_WG, w, at(0, 0, 0), 0.029));
  EXPECT_TRUE(gripperCollides(g, X_WG, w, at(0, 0, 0), 0.031));
  // Finger link (centre z = -0.054) and palm (z in [-0.128, -0.096], |y| <= 0.065).
  EXPECT_TRUE(gripperCollides(g, X_WG, w, at(0.0, 0.5 * w + 0.001, -0.05), 0.0));
  EXPECT_TRUE(gripperCollides(g, X_WG, w, at(0.031, 0.064, -0.097), 0.0));
  EXPECT_FALSE(gripperCollides(g, X_WG, w, at(0.0, 0.066, -0.097), 0.0));
  // Forearm: radius 2.8 cm from z = -0.128 back 30 cm.
  EXPECT_TRUE(gripperCollides(g, X_WG, w, at(0.0, 0.0275, -0.25), 0.0));
  EXPECT_FALSE(gripperCollides(g, X_WG, w, at(0.0, 0.0285, -0.25), 0.0));
  EXPECT_FALSE(gripperCollides(g, X_WG, w, at(0.0, 0.0, -0.429), 0.0));
  EXPECT_TRUE(gripperCollides(g, X_WG, w, at(0.0, 0.0, -0.427), 0.0));
  // Hit count.
  std::vector<Eigen::Vector3f> pts = at(0.012, pad_y + 0.0065, 0.013);
  pts.push_back(at(0, 0, -0.2)[0]);
  pts.push_back(at(0, 0, 0)[0]);
  int hits = -1;
  EXPECT_TRUE(gripperCollides(g, X_WG, w, pts, 0.0, &hits));
  EXPECT_EQ(hits, 2);
  // Beside the finger link (|x| > 0.011) behind the pad: free at the pose, hit by the pad's sweep.
  const auto behind_pad = at(0.0125, pad_y, -0.03);
  EXPECT_FALSE(gripperCollides(g, X_WG, w, behind_pad, 0.0));
  EXPECT_TRUE(gripperSweepCollides(g, X_WG, w, 0.10, behind_pad, 0.0));
  EXPECT_FALSE(gripperSweepCollides(g, X_WG, w, 0.10, at(0.0125, pad_y, 0.0145), 0.0));
  // Plane distance: top-down at 5 cm above z = 0, the pads' lower faces are lowest (3.6 cm);
  // from the side, with x_G vertical, the palm's half x (3.2 cm).
  Plane floor;
  Eigen::Isometry3d top = Eigen::Isometry3d::Identity();
  top.linear() << 1, 0, 0, 0, -1, 0, 0, 0, -1;  // x_G = x, y_G = -y, z_G = -z
  top.translation() = Eigen::Vector3d(0, 0, 0.05);
  EXPECT_NEAR(gripperPlaneDistance(g, top, w, 0.0, floor), 0.036, 1e-12);
  EXPECT_NEAR(gripperPlaneDistance(g, top, w, 0.10, floor), 0.036, 1e-12);
  Eigen::Isometry3d side = Eigen::Isometry3d::Identity();
  side.linear().col(2) = Eigen::Vector3d::UnitX();  // approach along +x_W
  side.linear().col(1) = Eigen::Vector3d::UnitY();
  side.linear().col(0) = Eigen::Vector3d::UnitY().cross(Eigen::Vector3d::UnitX());  // -z_W
  side.translation() = Eigen::Vector3d(0, 0, 0.05);
  EXPECT_NEAR(std::abs(side.linear().col(0).z()), 1.0, 1e-12);
  EXPECT_NEAR(gripperPlaneDistance(g, side, w, 0.0, floor), 0.05 - 0.032, 1e-12);
}

// 6. Bad input: kBadInput with a message for data, nudge::Error for config and gripper.
TEST(GraspPlanner, BadInputIsReported) {
  GraspInput empty;
  GraspPlan plan = planGrasps(empty);
  EXPECT_EQ(plan.status, GraspPlanStatus::kBadInput);
  EXPECT_NE(plan.message.find("empty"), std::string::npos) << plan.message;
  EXPECT_THROW(plan.best(), Error);

  GraspInput nan;
  addBox(nan.object_W, {0.55, 0, kTableZ + 0.06}, 0, {0.06, 0.04, 0.12}, 0.005);
  nan.object_W.points_W[7].y() = std::numeric_limits<float>::quiet_NaN();
  plan = planGrasps(nan);
  EXPECT_EQ(plan.status, GraspPlanStatus::kBadInput);
  EXPECT_NE(plan.message.find("object_W point 7 is not finite"), std::string::npos) << plan.message;

  GraspInput scene_nan;
  addBox(scene_nan.object_W, {0.55, 0, kTableZ + 0.06}, 0, {0.06, 0.04, 0.12}, 0.005);
  scene_nan.scene_W.push_back(Eigen::Vector3f(0, std::numeric_limits<float>::infinity(), 0));
  EXPECT_EQ(planGrasps(scene_nan).status, GraspPlanStatus::kBadInput);

  GraspInput bad_plane = scene_nan;
  bad_plane.scene_W.clear();
  bad_plane.support_W = Plane{Eigen::Vector3d(0, 0, 2), -1.5};
  plan = planGrasps(bad_plane);
  EXPECT_EQ(plan.status, GraspPlanStatus::kBadInput);
  EXPECT_NE(plan.message.find("support_W"), std::string::npos) << plan.message;

  bad_plane.support_W = Plane{Eigen::Vector3d(0, 0, -1), 0.75};
  plan = planGrasps(bad_plane);
  EXPECT_EQ(plan.status, GraspPlanStatus::kBadInput);
  EXPECT_NE(plan.message.find("point up"), std::string::npos) << plan.message;

  GraspInput few;
  few.object_W.push_back(Eigen::Vector3f(0.5f, 0.0f, 0.8f));
  EXPECT_EQ(planGrasps(few).status, GraspPlanStatus::kBadInput);

  GraspPlannerConfig config;
  config.friction_coefficient = -1.0;
  EXPECT_NE(config.validate().find("friction_coefficient"), std::string::npos);
  try {
    planGrasps(bad_plane, {}, config);
    ADD_FAILURE() << "no throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("friction_coefficient = -1"), std::string::npos)
        << e.what();
  }
  GripperModel gripper;
  gripper.max_width_m = 0.0;
  EXPECT_THROW(planGrasps(bad_plane, gripper), Error);
  EXPECT_THROW(gripperCollides(gripper, Eigen::Isometry3d::Identity(), 0.05, {}, 0.0), Error);
  EXPECT_THROW(gripperCollides(GripperModel{}, Eigen::Isometry3d::Identity(), -0.01, {}, 0.0),
               Error);
  EXPECT_TRUE(GripperModel{}.validate().empty());
  EXPECT_TRUE(GraspPlannerConfig{}.validate().empty());
  config = {};
  config.min_clearance_m = 0.02;  // more than clearance_m
  EXPECT_NE(config.validate().find("min_clearance_m"), std::string::npos);
  config.min_clearance_m = config.object_margin_m;
  EXPECT_NE(config.validate().find("min_clearance_m"), std::string::npos);
  config = GraspPlannerConfig{};
  config.min_pad_inset_m = -0.01;
  EXPECT_NE(config.validate().find("min_pad_inset_m"), std::string::npos);
}

}  // namespace
}  // namespace nudge::grasp
