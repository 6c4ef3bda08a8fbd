// Symmetry-based shape completion (thesis ch. 4) on ray-cast scenes whose true shapes are known:
// a box and a cylinder seen from one side complete to their true dimensions, the rating prefers
// the true symmetry plane, and no bottom appears under a mug's handle.

#include "nudge/shape/symmetry_completion.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "geometry/synthetic_scene.hpp"
#include "nudge/core/check.hpp"

namespace nudge {
namespace {

using testing::Shape;

CameraModel camera640() {
  CameraModel c;
  c.width = 640;
  c.height = 480;
  c.fx = c.fy = 570.0;
  c.cx = 319.5;
  c.cy = 239.5;
  return c;
}

/// A table (z = 0) with `objects` on it, seen from about 70 cm, 40 deg down, from -y; the
/// completion input for object `target` (index into `objects`), from every second pixel.
struct Scene {
  CompletionInput input;
  testing::Rendered rendered;
};

Scene makeScene(const std::vector<Shape>& objects, int target, double noise_m = 0.0,
                const Eigen::Vector3d& eye = {0.05, -0.55, 0.47}) {
  std::vector<Shape> shapes = {Shape::plane(Eigen::Vector3d::UnitZ(), 0.0)};
  shapes.insert(shapes.end(), objects.begin(), objects.end());
  Rng rng(7);
  Scene scene;
  const Eigen::Isometry3d X_WC = testing::lookAt(eye, {0.0, 0.0, 0.05});
  scene.rendered = testing::render(shapes, camera640(), X_WC, noise_m, rng);
  const RgbdFrame& frame = scene.rendered.frame;
  CompletionView view;
  view.camera = frame.camera;
  view.X_WC = X_WC;
  view.depth_m = frame.depth_m;
  for (int v = 0; v < frame.camera.height; v += 2)
    for (int u = 0; u < frame.camera.width; u += 2) {
      const float z = frame.depth_m.at<float>(v, u);
      if (!(z > 0.0f)) continue;
      const Eigen::Vector3f p = (X_WC * frame.camera.backProject(u, v, z)).cast<float>();
      const int id = scene.rendered.shape_id[static_cast<std::size_t>(v) * frame.camera.width + u];
      if (id == target + 1) view.object_W.push_back(p, Rgb8(200, 60, 40), {u, v});
      scene.input.scene_R.push_back(p);
    }
  scene.input.views.push_back(view);
  return scene;
}

/// Robust extent [2 %, 98 %] of the points along axis k.
double extent(const std::vector<Eigen::Vector3f>& points, int k) {
  std::vector<float> v;
  for (const auto& p : points) v.push_back(p[k]);
  std::sort(v.begin(), v.end());
  return v[v.size() * 98 / 100] - v[v.size() * 2 / 100];
}

/// Share of `samples` with a point of `points` within `radius`.
double coverage(const std::vector<Eigen::Vector3f>& points,
                const std::vector<Eigen::Vector3d>& samples, double radius) {
  int covered = 0;
  for (const auto& s : samples) {
    for (const auto& p : points)
      if ((p.cast<double>() - s).squaredNorm() < radius * radius) {
        ++covered;
        break;
      }
  }
  return static_cast<double>(covered) / static_cast<double>(samples.size());
}

std::vector<Eigen::Vector3d> boxSurface(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                                        double step) {
  std::vector<Eigen::Vector3d> out;
  for (double x = lo.x(); x <= hi.x() + 1e-9; x += step)
    for (double y = lo.y(); y <= hi.y() + 1e-9; y += step)
      for (double z = lo.z(); z <= hi.z() + 1e-9; z += step) {
        const bool on = std::abs(x - lo.x()) < 1e-9 || std::abs(x - hi.x()) < step * 0.5 ||
                        std::abs(y - lo.y()) < 1e-9 || std::abs(y - hi.y()) < step * 0.5 ||
                        std::abs(z - lo.z()) < 1e-9 || std::abs(z - hi.z()) < step * 0.5;
        if (on) out.emplace_back(x, y, z);
      }
  return out;
}

TEST(MirrorPoint, ClosedForm) {
  // Plane x = 1 (c = (1, 5, 0), n = (2, 0, 0), not unit): (3, 2, 1) -> (-1, 2, 1).
  const Eigen::Vector3d m = mirrorPoint({3, 2, 1}, {1, 5, 0}, {2, 0, 0});
  EXPECT_NEAR((m - Eigen::Vector3d(-1, 2, 1)).norm(), 0.0, 1e-12);
  // A point on the plane is its own image; mirroring twice is the identity.
  const Eigen::Vector3d c(0.1, -0.2, 0.3), n = Eigen::Vector3d(1, 2, -1).normalized();
  const Eigen::Vector3d on = c + n.unitOrthogonal() * 0.5;
  EXPECT_NEAR((mirrorPoint(on, c, n) - on).norm(), 0.0, 1e-12);
  const Eigen::Vector3d p(0.7, 0.4, -1.1);
  EXPECT_NEAR((mirrorPoint(mirrorPoint(p, c, n), c, n) - p).norm(), 0.0, 1e-12);
  // The plane is the perpendicular bisector of p and its image.
  const Eigen::Vector3d q = mirrorPoint(p, c, n);
  EXPECT_NEAR((p - q).normalized().cross(n).norm(), 0.0, 1e-12);
  EXPECT_NEAR((0.5 * (p + q) - c).dot(n), 0.0, 1e-12);
}

TEST(SymmetryCompletion, BoxSeenFromOneSideCompletesToItsDimensions) {
  const Eigen::Vector3d lo(0.01, -0.03, 0.0), hi(0.09, 0.03, 0.12);  // 8 x 6 x 12 cm
  const Scene scene = makeScene({Shape::box(lo, hi)}, 0, 0.001);
  const CompletionResult r = completeShape(scene.input);
  ASSERT_EQ(r.status, CompletionStatus::kCompleted) << r.message;
  ASSERT_FALSE(r.support.planes.empty());
  EXPECT_LT(r.support.planes[r.symmetry.support_index].tilt_deg, 1.0);
  EXPECT_NEAR(r.support.planes[r.symmetry.support_index].plane.d, 0.0, 0.003);
  EXPECT_GT(r.num_mirrored, r.num_original / 2);
  EXPECT_GT(r.num_bottom, 50);
  // Dimensions within 1 cm (the box's back face is only inferred).
  EXPECT_NEAR(extent(r.points_R, 0), hi.x() - lo.x(), 0.010);
  EXPECT_NEAR(extent(r.points_R, 1), hi.y() - lo.y(), 0.010);
  EXPECT_NEAR(extent(r.points_R, 2), hi.z() - lo.z(), 0.010);
  // Nearly every point on the true surface, and the true surface covered, back face included.
  int near_surface = 0;
  for (const auto& p : r.points_R) {
    const Eigen::Vector3d q = p.cast<double>();
    const Eigen::Vector3d inside = q.cwiseMax(lo).cwiseMin(hi);
    double d = (q - inside).norm();
    if (d == 0.0) d = std::min({(q - lo).minCoeff(), (hi - q).minCoeff()});
    if (d < 0.008) ++near_surface;
  }
  EXPECT_GT(static_cast<double>(near_surface) / r.points_R.size(), 0.95);
  EXPECT_GT(coverage(r.points_R, boxSurface(lo, hi, 0.01), 0.01), 0.9);
  std::vector<Eigen::Vector3d> back;
  for (const auto& s : boxSurface(lo, hi, 0.01))
    if (std::abs(s.y() - hi.y()) < 1e-9 && s.z() > 0.005 && s.z() < hi.z() - 0.005)
      back.push_back(s);
  ASSERT_FALSE(back.empty());
  EXPECT_GT(coverage(r.points_R, back, 0.01), 0.85);
}

TEST(SymmetryCompletion, CylinderSeenFromOneSideCompletesItsBack) {
  const Eigen::Vector3d bottom(-0.03, 0.02, 0.0);
  const double radius = 0.035, height = 0.10;
  const Scene scene = makeScene({Shape::cylinder(bottom, radius, height)}, 0, 0.001);
  const CompletionResult r = completeShape(scene.input);
  ASSERT_EQ(r.status, CompletionStatus::kCompleted) << r.message;
  // The back half (y beyond the axis) did not exist in the input; after completion the true
  // surface there is covered, and the points keep the true radius.
  std::vector<Eigen::Vector3d> back;
  for (int i = 0; i < 36; ++i)
    for (double z = 0.01; z < height - 0.005; z += 0.01) {
      const double a = 2.0 * M_PI * i / 36.0;
      const Eigen::Vector3d s = bottom + Eigen::Vector3d(radius * std::cos(a), radius * std::sin(a), z);
      if (s.y() > bottom.y() + 0.01) back.push_back(s);
    }
  int input_back = 0;
  for (const auto& p : scene.input.views[0].object_W.points_W)
    if (p.y() > bottom.y() + 0.01 && p.z() < height - 0.003) ++input_back;
  EXPECT_EQ(input_back, 0) << "the back half of the side must be invisible in the input";
  EXPECT_GT(coverage(r.points_R, back, 0.01), 0.85);
  std::vector<double> radii;
  for (const auto& p : r.points_R)
    if (p.z() > 0.01 && p.z() < height - 0.01)
      radii.push_back((p.cast<double>() - bottom).head<2>().norm());
  std::sort(radii.begin(), radii.end());
  EXPECT_NEAR(radii[radii.size() / 2], radius, 0.005);
  EXPECT_NEAR(extent(r.points_R, 0), 2 * radius, 0.010);
  EXPECT_NEAR(extent(r.points_R, 1), 2 * radius, 0.010);
  EXPECT_NEAR(extent(r.points_R, 2), height, 0.010);
}

TEST(SymmetryCompletion, RatingPrefersTheTrueSymmetryPlane) {
  const Eigen::Vector3d lo(0.01, -0.03, 0.0), hi(0.09, 0.03, 0.12);
  const Scene scene = makeScene({Shape::box(lo, hi)}, 0, 0.001);
  const Plane table{Eigen::Vector3d::UnitZ(), 0.0};
  const Eigen::Vector3d c = 0.5 * (lo + hi);
  const double truth = rateSymmetryPlane(scene.input, table, c, Eigen::Vector3d::UnitY());
  EXPECT_GT(truth, 0.8);  // nearly every mirrored point coincides with or lies behind the box
  for (double shift : {-0.02, 0.02, 0.035}) {
    const double r = rateSymmetryPlane(scene.input, table, c + Eigen::Vector3d(0, shift, 0),
                                       Eigen::Vector3d::UnitY());
    EXPECT_LT(r, truth) << "shift " << shift;
  }
  for (double deg : {-20.0, 20.0, 40.0}) {
    const Eigen::Vector3d n = Eigen::AngleAxisd(deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()) *
                              Eigen::Vector3d::UnitY();
    EXPECT_LT(rateSymmetryPlane(scene.input, table, c, n), truth) << "rotation " << deg;
  }
  // completeShape's choice lies close to the truth.
  const CompletionResult result = completeShape(scene.input);
  ASSERT_EQ(result.status, CompletionStatus::kCompleted);
  EXPECT_LT(std::acos(std::min(1.0, std::abs(result.symmetry.normal_R.dot(Eigen::Vector3d::UnitY())))) *
                180.0 / M_PI,
            12.0);
  EXPECT_NEAR((result.symmetry.point_R - c).dot(result.symmetry.normal_R), 0.0, 0.008);
}

TEST(SymmetryCompletion, NoBottomUnderAMugsHandle) {
  const Eigen::Vector3d bottom(-0.02, 0.03, 0.0);
  const double radius = 0.04;
  // The handle sticks out sideways (+x) between 2.5 and 7 cm height.
  const Shape body = Shape::cylinder(bottom, radius, 0.09);
  const Shape handle = Shape::box(bottom + Eigen::Vector3d(radius - 0.002, -0.006, 0.025),
                                  bottom + Eigen::Vector3d(radius + 0.028, 0.006, 0.07));
  Scene scene = makeScene({body, handle}, 0, 0.001);
  // The object is body and handle together.
  const RgbdFrame& frame = scene.rendered.frame;
  CompletionView& view = scene.input.views[0];
  view.object_W.clear();
  for (int v = 0; v < frame.camera.height; v += 2)
    for (int u = 0; u < frame.camera.width; u += 2) {
      const int id = scene.rendered.shape_id[static_cast<std::size_t>(v) * frame.camera.width + u];
      const float z = frame.depth_m.at<float>(v, u);
      if ((id == 1 || id == 2) && z > 0.0f)
        view.object_W.push_back((frame.X_WC * frame.camera.backProject(u, v, z)).cast<float>(),
                                Rgb8(200, 200, 40), {u, v});
    }
  int handle_points = 0;
  for (const auto& p : view.object_W.points_W)
    if ((p.cast<double>() - bottom).head<2>().norm() > radius + 0.01) ++handle_points;
  ASSERT_GT(handle_points, 30) << "the handle must be visible";
  const CompletionResult r = completeShape(scene.input);
  ASSERT_EQ(r.status, CompletionStatus::kCompleted) << r.message;
  ASSERT_GT(r.num_bottom, 50);
  double farthest = 0.0;
  for (std::size_t i = 0; i < r.points_R.size(); ++i)
    if (r.categories[i] == PointCategory::kBottom)
      farthest = std::max(farthest, (r.points_R[i].cast<double>() - bottom).head<2>().norm());
  EXPECT_LT(farthest, radius + 0.006);
}

TEST(SymmetryCompletion, AGivenSupportPlaneReplacesTheSearch) {
  // The 8 x 6 x 12 cm box on the table z = 0, with a decoy: a 3-cm slab beside it whose top is a
  // larger plane than the visible table around the box.
  const Eigen::Vector3d lo(0.01, -0.03, 0.0), hi(0.09, 0.03, 0.12);
  const Scene scene = makeScene({Shape::box(lo, hi), Shape::box({-0.20, -0.15, 0.0}, {-0.01, 0.15, 0.03})}, 0, 0.001);
  // The table given with its normal pointing down: one plane, turned up, and the box completes
  // to its dimensions on it whatever the search would have preferred.
  CompletionInput on_table = scene.input;
  on_table.support_R = Plane{-Eigen::Vector3d::UnitZ(), 0.0};
  CompletionResult r = completeShape(on_table);
  ASSERT_EQ(r.status, CompletionStatus::kCompleted) << r.message;
  ASSERT_EQ(r.support.planes.size(), 1u);
  EXPECT_EQ(r.symmetry.support_index, 0);
  EXPECT_NEAR(r.support.planes[0].plane.normal.z(), 1.0, 1e-12);
  EXPECT_NEAR(r.support.planes[0].plane.d, 0.0, 1e-12);
  EXPECT_NEAR(r.support.planes[0].tilt_deg, 0.0, 1e-6);
  EXPECT_LT(r.support.planes[0].below_fraction, 0.01);
  EXPECT_GT(r.num_bottom, 50);
  EXPECT_NEAR(extent(r.points_R, 0), hi.x() - lo.x(), 0.010);
  EXPECT_NEAR(extent(r.points_R, 1), hi.y() - lo.y(), 0.010);
  EXPECT_NEAR(extent(r.points_R, 2), hi.z() - lo.z(), 0.010);
  // A plane 3 cm under the box (it stands on something the camera cannot see): the unseen gap
  // is closed down to it and the bottom lies on it, 3 cm lower than on the table.
  CompletionInput lower = scene.input;
  lower.support_R = Plane{Eigen::Vector3d::UnitZ(), 0.03};
  r = completeShape(lower);
  ASSERT_EQ(r.status, CompletionStatus::kCompleted) << r.message;
  ASSERT_EQ(r.support.planes.size(), 1u);
  EXPECT_GT(r.support.planes[0].gap_m, 0.029);  // the lowest seen points are a few mm up
  EXPECT_LT(r.support.planes[0].gap_m, 0.04);
  float lowest = std::numeric_limits<float>::max();
  for (const auto& p : r.points_R) lowest = std::min(lowest, p.z());
  EXPECT_NEAR(lowest, -0.03, 0.004);
  EXPECT_NEAR(extent(r.points_R, 2), hi.z() - lo.z() + 0.03, 0.010);
  // A plane without a normal is an error.
  CompletionInput broken = scene.input;
  broken.support_R = Plane{Eigen::Vector3d::Zero(), 0.0};
  EXPECT_THROW(completeShape(broken), Error);
}

TEST(SymmetryCompletion, BadInputGivesAStatusOrAnError) {
  const Eigen::Vector3d lo(0.01, -0.03, 0.0), hi(0.09, 0.03, 0.12);
  const Scene scene = makeScene({Shape::box(lo, hi)}, 0);
  // Fewer than 30 points.
  CompletionInput few = scene.input;
  PointCloud& cloud = few.views[0].object_W;
  cloud = cloud.subset(std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9});
  // A result no completion filled in says so (the demo's report once drew a pipeline attempt that
  // ended in the segmentation as a completed shape, reading a stage that never ran).
  EXPECT_EQ(CompletionResult{}.status, CompletionStatus::kNotRun);
  EXPECT_STREQ(toString(CompletionStatus::kNotRun), "not_run");
  CompletionResult r = completeShape(few);
  EXPECT_EQ(r.status, CompletionStatus::kTooFewPoints);
  EXPECT_NE(r.message.find("fewer than"), std::string::npos) << r.message;
  // No scene around the object: no support plane.
  CompletionInput alone = scene.input;
  alone.scene_R.clear();
  r = completeShape(alone);
  EXPECT_EQ(r.status, CompletionStatus::kNoSupportPlane);
  EXPECT_FALSE(r.message.empty());
  // Collinear points.
  CompletionInput line = scene.input;
  line.views[0].object_W.clear();
  for (int i = 0; i < 100; ++i) line.views[0].object_W.push_back({0.05f, -0.03f, 0.001f * i});
  r = completeShape(line);
  EXPECT_EQ(r.status, CompletionStatus::kDegenerate);
  // NaN points are skipped: the result equals the one without them.
  CompletionInput nans = scene.input;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int i = 0; i < 50; ++i) nans.views[0].object_W.push_back({nan, 0.0f, nan});
  r = completeShape(nans);
  ASSERT_EQ(r.status, CompletionStatus::kCompleted) << r.message;
  EXPECT_EQ(r.num_original, static_cast<int>(scene.input.views[0].object_W.size()));
  // API misuse throws with one line.
  CompletionInput no_views;
  EXPECT_THROW(completeShape(no_views), Error);
  CompletionInput bad_depth = scene.input;
  bad_depth.views[0].depth_m = cv::Mat(10, 10, CV_32FC1, cv::Scalar(1));
  EXPECT_THROW(completeShape(bad_depth), Error);
  SymmetryCompletionConfig bad;
  bad.num_positions = 0;
  try {
    completeShape(scene.input, bad);
    ADD_FAILURE() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("num_positions = 0"), std::string::npos) << e.what();
  }
}

TEST(SymmetryCompletion, SecondViewFromThePushCompletesWithoutContradiction) {
  // The object is pushed 6 cm along +x and turned 30 deg between two views of the same camera:
  // the earlier view, mapped by the object's motion X_RW, adds the box's other side.
  const Eigen::Vector3d lo(-0.04, -0.03, 0.0), hi(0.04, 0.03, 0.12);
  const Scene now = makeScene({Shape::box(lo, hi)}, 0, 0.001);
  const Eigen::Isometry3d X_RW = Eigen::Translation3d(0.06, 0.0, 0.0) *
                                 Eigen::AngleAxisd(30.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ());
  // A camera fixed in W saw the object at its earlier pose X_RW^-1 (box) as the box in R seen
  // from the camera X_RW X_WC.
  const Eigen::Isometry3d X_WC = now.input.views[0].X_WC;
  std::vector<Shape> shapes = {Shape::plane(Eigen::Vector3d::UnitZ(), 0.0), Shape::box(lo, hi)};
  Rng rng(3);
  const testing::Rendered earlier = testing::render(shapes, camera640(), X_RW * X_WC, 0.001, rng);
  CompletionView view_then;
  view_then.camera = earlier.frame.camera;
  view_then.depth_m = earlier.frame.depth_m;
  view_then.X_WC = X_WC;
  view_then.X_RW = X_RW;
  // The earlier view's points in its own world frame (where the object then was).
  for (int v = 0; v < 480; v += 2)
    for (int u = 0; u < 640; u += 2) {
      if (earlier.shape_id[static_cast<std::size_t>(v) * 640 + u] != 1) continue;
      const float z = earlier.frame.depth_m.at<float>(v, u);
      view_then.object_W.push_back(
          (X_WC * earlier.frame.camera.backProject(u, v, z)).cast<float>(), Rgb8(90, 90, 200), {u, v});
    }
  CompletionInput input = now.input;
  input.views.push_back(view_then);
  const CompletionResult single = completeShape(now.input);
  const CompletionResult fused = completeShape(input);
  ASSERT_EQ(single.status, CompletionStatus::kCompleted) << single.message;
  ASSERT_EQ(fused.status, CompletionStatus::kCompleted) << fused.message;
  // The fused original points cover more of the true surface than one view's.
  const auto surface = boxSurface(lo, hi, 0.01);
  std::vector<Eigen::Vector3f> single_original, fused_original;
  for (std::size_t i = 0; i < single.points_R.size(); ++i)
    if (single.categories[i] == PointCategory::kOriginal) single_original.push_back(single.points_R[i]);
  for (std::size_t i = 0; i < fused.points_R.size(); ++i)
    if (fused.categories[i] == PointCategory::kOriginal) fused_original.push_back(fused.points_R[i]);
  EXPECT_GT(coverage(fused_original, surface, 0.008), coverage(single_original, surface, 0.008) + 0.05);
  // Every fused original point lies on the true box (the views were mapped correctly).
  for (const auto& p : fused_original) {
    const Eigen::Vector3d q = p.cast<double>();
    const Eigen::Vector3d inside = q.cwiseMax(lo).cwiseMin(hi);
    double d = (q - inside).norm();
    if (d == 0.0) d = std::min({(q - lo).minCoeff(), (hi - q).minCoeff()});
    ASSERT_LT(d, 0.006);
  }
  EXPECT_GT(coverage(fused.points_R, surface, 0.01), 0.9);
}

}  // namespace
}  // namespace nudge
