// Tests of colored ICP (thesis §3.3.2-3.3.3) against known rigid motions of synthetic, textured
// objects sampled on their surfaces with seeded noise.

#include "nudge/geometry/colored_icp.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>

#include "nudge/core/check.hpp"
#include "nudge/core/pose.hpp"
#include "nudge/core/rng.hpp"

namespace nudge {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

using Texture = std::function<Rgb8(const Eigen::Vector3d& p)>;

/// Gaussian noise of `sigma_m` on every coordinate.
Eigen::Vector3f noisy(const Eigen::Vector3d& p, double sigma_m, Rng& rng) {
  return (p + sigma_m * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal())).cast<float>();
}

/// `n` points on the faces of the axis-aligned box [lo, hi] except its bottom (it stands on a
/// table), area-uniform, coloured by `texture`, mapped by X and with noise.
void sampleBox(PointCloud& cloud, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, int n,
               const Texture& texture, const Eigen::Isometry3d& X, double sigma_m, Rng& rng) {
  const Eigen::Vector3d e = hi - lo;
  // Faces: +z top, -x, +x, -y, +y.
  const double areas[5] = {e.x() * e.y(), e.y() * e.z(), e.y() * e.z(), e.x() * e.z(),
                           e.x() * e.z()};
  const double total = areas[0] + areas[1] + areas[2] + areas[3] + areas[4];
  for (int i = 0; i < n; ++i) {
    double pick = rng.uniform(0.0, total);
    int face = 0;
    while (face < 4 && pick >= areas[face]) pick -= areas[face++];
    Eigen::Vector3d p(rng.uniform(lo.x(), hi.x()), rng.uniform(lo.y(), hi.y()),
                      rng.uniform(lo.z(), hi.z()));
    if (face == 0) p.z() = hi.z();
    if (face == 1) p.x() = lo.x();
    if (face == 2) p.x() = hi.x();
    if (face == 3) p.y() = lo.y();
    if (face == 4) p.y() = hi.y();
    cloud.push_back(noisy(X * p, sigma_m, rng), texture(p));
  }
}

/// `n` points on the lateral surface of the cylinder of radius r about the z axis, z in [0, h].
void sampleCylinder(PointCloud& cloud, double r, double h, int n, const Texture& texture,
                    const Eigen::Isometry3d& X, double sigma_m, Rng& rng) {
  for (int i = 0; i < n; ++i) {
    const double a = rng.uniform(-M_PI, M_PI);
    const Eigen::Vector3d p(r * std::cos(a), r * std::sin(a), rng.uniform(0.0, h));
    cloud.push_back(noisy(X * p, sigma_m, rng), texture(p));
  }
}

/// `n` points on the table z = 0 in [x0, x1] x [y0, y1] outside the circle of radius `hole_m`
/// about the origin (the footprint of the object), a uniform beige.
void sampleTable(PointCloud& cloud, double x0, double x1, double y0, double y1, double hole_m,
                 int n, const Eigen::Isometry3d& X, double sigma_m, Rng& rng) {
  int added = 0;
  while (added < n) {
    const Eigen::Vector3d p(rng.uniform(x0, x1), rng.uniform(y0, y1), 0.0);
    if (p.head<2>().norm() < hole_m) continue;
    cloud.push_back(noisy(X * p, sigma_m, rng), Rgb8(200, 180, 150));
    ++added;
  }
}

/// A box textured like a cereal box: each face its own colour, with a bright 2 cm checker.
Rgb8 boxTexture(const Eigen::Vector3d& p) {
  const bool checker = (static_cast<int>(std::floor(p.x() / 0.02) + std::floor(p.y() / 0.02) +
                                         std::floor(p.z() / 0.02)) &
                        1) != 0;
  if (p.z() > 0.0999) return checker ? Rgb8(250, 220, 30) : Rgb8(200, 30, 30);  // top
  if (std::abs(p.x()) > 0.0399) return checker ? Rgb8(30, 160, 40) : Rgb8(240, 240, 240);
  return checker ? Rgb8(30, 60, 200) : Rgb8(240, 120, 20);
}

double rotationErrorDeg(const Eigen::Isometry3d& A, const Eigen::Isometry3d& B) {
  return rotationAngleDeg(A.linear().transpose() * B.linear());
}

/// The §3.3.3 situation: an object hypothesis (box plus a ring of table points it grew into)
/// moved by a push of 3 cm and 10 deg, found in a scene with the table and a second box.
struct PushScene {
  PointCloud source, target;
  Eigen::Isometry3d X_true;
};

PushScene makePushScene(std::uint64_t seed, int source_points, int target_object_points) {
  Rng rng(seed);
  PushScene s;
  // Push: rotation of 10 deg about a nearly vertical axis through the object, 3 cm sideways.
  const Eigen::Vector3d axis = Eigen::Vector3d(0.05, 0.1, 1.0).normalized();
  s.X_true = Eigen::Translation3d(0.024, 0.018, 0.0) * Eigen::AngleAxisd(10.0 * kDegToRad, axis);
  const Eigen::Vector3d lo(-0.04, -0.03, 0.0), hi(0.04, 0.03, 0.10);
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  sampleBox(s.source, lo, hi, source_points * 9 / 10, boxTexture, I, 0.001, rng);
  sampleTable(s.source, -0.07, 0.07, -0.06, 0.06, 0.05, source_points / 10, I, 0.001, rng);
  sampleBox(s.target, lo, hi, target_object_points, boxTexture, s.X_true, 0.001, rng);
  // Clutter: the table around it and a second, blue box.
  sampleTable(s.target, -0.25, 0.25, -0.25, 0.25, 0.0, 20000, I, 0.001, rng);
  const Eigen::Isometry3d X_other(Eigen::Translation3d(0.16, -0.05, 0.0));
  sampleBox(
      s.target, {-0.03, -0.03, 0.0}, {0.03, 0.03, 0.08}, 6000,
      [](const Eigen::Vector3d&) { return Rgb8(40, 70, 180); }, X_other, 0.001, rng);
  return s;
}

TEST(ColoredIcp, RecoversPushOfTexturedBoxInClutter) {
  const PushScene s = makePushScene(1, 5000, 10000);
  const ColoredIcpResult r = alignColoredIcp(s.source, s.target, Eigen::Isometry3d::Identity());
  EXPECT_TRUE(r.converged) << r.message;
  const double t_err_m = (r.X_target_source.translation() - s.X_true.translation()).norm();
  const double r_err_deg = rotationErrorDeg(r.X_target_source, s.X_true);
  RecordProperty("translation_error_mm", std::to_string(1000 * t_err_m));
  RecordProperty("rotation_error_deg", std::to_string(r_err_deg));
  EXPECT_LT(t_err_m, 0.005) << "issue target: within 5 mm";
  EXPECT_LT(r_err_deg, 2.0) << "issue target: within 2 deg";
  EXPECT_LT(r.mean_cartesian_error_m, 0.003);
  EXPECT_LT(r.mean_color_error, 0.05);
  EXPECT_GT(r.num_inliers, 3500);
  EXPECT_GT(r.iterations, 1);
  std::printf(
      "push: %.2f mm, %.3f deg, %d iterations, mean cart %.2f mm, colour %.4f, %d inliers\n",
      1000 * t_err_m, r_err_deg, r.iterations, 1000 * r.mean_cartesian_error_m, r.mean_color_error,
      r.num_inliers);
}

TEST(ColoredIcp, InverseMotionAndThreadCountGiveTheSame) {
  const PushScene s = makePushScene(2, 3000, 8000);
  // The target tree is built once and reused for several starts (§3.3.3).
  const ColoredIcpTarget target(s.target);
  ColoredIcpConfig one = {}, two = {};
  two.num_threads = 2;
  const ColoredIcpResult a = target.align(s.source, Eigen::Isometry3d::Identity(), one);
  const ColoredIcpResult b = target.align(s.source, Eigen::Isometry3d::Identity(), two);
  EXPECT_TRUE(a.X_target_source.isApprox(b.X_target_source, 0.0))
      << "results depend on num_threads";
  EXPECT_EQ(a.iterations, b.iterations);
  // A start 2 cm and 5 deg off on the other side converges to the same pose.
  const Eigen::Isometry3d start = Eigen::Translation3d(-0.01, 0.02, 0.0) *
                                  Eigen::AngleAxisd(-5 * kDegToRad, Eigen::Vector3d::UnitZ());
  const ColoredIcpResult c = target.align(s.source, start);
  EXPECT_LT((c.X_target_source.translation() - s.X_true.translation()).norm(), 0.005);
  EXPECT_LT(rotationErrorDeg(c.X_target_source, s.X_true), 2.0);
}

/// Each nearest-neighbour search after the first starts bounded by the point's previous
/// neighbour. That must find the same neighbours as a search from scratch: K iterations in one
/// call give the pose of K one-iteration calls chained (each searches unbounded), plain and with
/// the refinement's distance limit and trimming.
TEST(ColoredIcp, WarmStartedSearchFindsTheSameNeighbours) {
  const PushScene s = makePushScene(7, 3000, 8000);
  const ColoredIcpTarget target(s.target);
  ColoredIcpConfig limited;
  limited.max_correspondence_distance_m = 0.02;
  limited.trim_fraction = 0.8;
  for (ColoredIcpConfig config : {ColoredIcpConfig{}, limited}) {
    config.rotation_eps_rad = 0.0;  // no early stop: every call runs all its iterations
    config.translation_eps_m = 0.0;
    config.max_iterations = 12;
    const Eigen::Isometry3d start = makePose({0.01, -0.01, 0.0});
    const ColoredIcpResult whole = target.align(s.source, start, config);
    ASSERT_EQ(whole.iterations, 12) << whole.message;
    ColoredIcpConfig single = config;
    single.max_iterations = 1;
    Eigen::Isometry3d X = start;
    for (int k = 0; k < 12; ++k) X = target.align(s.source, X, single).X_target_source;
    EXPECT_TRUE(whole.X_target_source.isApprox(X, 1e-12))
        << "limit " << config.max_correspondence_distance_m << ":\n"
        << whole.X_target_source.matrix() << "\nvs\n"
        << X.matrix();
  }
}

/// Approximate neighbours (nn_eps, the relocalizer's coarse iterations) still pull a start
/// several cm off into the basin; exact iterations from there give the exact result.
TEST(ColoredIcp, ApproximateNeighboursStillConverge) {
  const PushScene s = makePushScene(1, 5000, 10000);
  const ColoredIcpTarget target(s.target);
  ColoredIcpConfig coarse;
  coarse.nn_eps = 0.5;
  coarse.max_iterations = 8;
  const ColoredIcpResult a = target.align(s.source, Eigen::Isometry3d::Identity(), coarse);
  const ColoredIcpResult exact = target.align(s.source, Eigen::Isometry3d::Identity());
  const ColoredIcpResult fine = target.align(s.source, a.X_target_source);
  EXPECT_LT((a.X_target_source.translation() - s.X_true.translation()).norm(), 0.01);
  EXPECT_LT((fine.X_target_source.translation() - s.X_true.translation()).norm(), 0.005);
  EXPECT_LT(rotationErrorDeg(fine.X_target_source, s.X_true), 2.0);
  EXPECT_LT((fine.X_target_source.translation() - exact.X_target_source.translation()).norm(),
            0.0005);
  EXPECT_LT(rotationErrorDeg(fine.X_target_source, exact.X_target_source), 0.2);
  ColoredIcpConfig bad;
  bad.nn_eps = -1.0;
  EXPECT_NE(bad.validate().find("nn_eps"), std::string::npos);
}

/// A cylinder with four vertical stripes of different colours (red, white, green, blue, each a
/// quarter of the circumference, like a can's label), rotated 30 deg about its own axis: the shape
/// is identical at every angle, so only colour tells the rotation.
TEST(ColoredIcp, ColourDisambiguatesRotationOfSymmetricCylinder) {
  Rng rng(3);
  const Texture stripe = [](const Eigen::Vector3d& p) {
    const double a = std::atan2(p.y(), p.x());  // (-pi, pi]
    const int quarter = std::clamp(static_cast<int>(std::floor((a + M_PI) / (M_PI / 2))), 0, 3);
    const Rgb8 colours[4] = {Rgb8(220, 30, 30), Rgb8(230, 230, 230), Rgb8(30, 170, 40),
                             Rgb8(30, 50, 200)};
    return colours[quarter];
  };
  const Eigen::Isometry3d X_true(Eigen::AngleAxisd(30.0 * kDegToRad, Eigen::Vector3d::UnitZ()));
  PointCloud source, target;
  sampleCylinder(source, 0.04, 0.12, 4000, stripe, Eigen::Isometry3d::Identity(), 0.001, rng);
  sampleCylinder(target, 0.04, 0.12, 20000, stripe, X_true, 0.001, rng);

  ColoredIcpConfig geometric;
  geometric.color_distance_m = 0.0;
  geometric.brightness_distance_m = 0.0;
  const ColoredIcpResult g =
      alignColoredIcp(source, target, Eigen::Isometry3d::Identity(), geometric);
  // Only the points near the colour borders pull the rotation (elsewhere the shape slides freely),
  // so ICP converges linearly and slowly here: give it more iterations than the default.
  ColoredIcpConfig colored;
  colored.max_iterations = 200;
  const ColoredIcpResult c =
      alignColoredIcp(source, target, Eigen::Isometry3d::Identity(), colored);
  const double g_err = rotationErrorDeg(g.X_target_source, X_true);
  const double c_err = rotationErrorDeg(c.X_target_source, X_true);
  std::printf("cylinder: geometric ICP %.2f deg off, coloured ICP %.2f deg off (%d iterations)\n",
              g_err, c_err, c.iterations);
  EXPECT_GT(g_err, 20.0) << "geometric ICP should not see the rotation about the axis";
  EXPECT_LT(c_err, 2.0);
  EXPECT_LT((c.X_target_source.translation() - X_true.translation()).norm(), 0.005);
  EXPECT_LT(c.mean_color_error, 0.02) << "aligned stripes: pairs of the same colour";
}

/// §3.3.3's refinement: a hypothesis that also holds points of a neighbouring object which did not
/// move (here 15 % of its points, a green box beside it). Plain ICP is pulled towards the
/// neighbour's old place; a second ICP from its result on the 75 % best pairs is not.
TEST(ColoredIcp, TrimmedRefinementIgnoresPointsOfAnotherObject) {
  Rng rng(5);
  PushScene s = makePushScene(6, 4250, 10000);
  const Eigen::Isometry3d X_neighbour(Eigen::Translation3d(0.0, 0.075, 0.0));
  const Texture green = [](const Eigen::Vector3d&) { return Rgb8(40, 170, 60); };
  sampleBox(s.source, {-0.03, -0.03, 0.0}, {0.03, 0.03, 0.06}, 750, green, X_neighbour, 0.001, rng);
  sampleBox(s.target, {-0.03, -0.03, 0.0}, {0.03, 0.03, 0.06}, 3000, green, X_neighbour, 0.001,
            rng);
  const ColoredIcpTarget target(s.target);
  const ColoredIcpResult plain = target.align(s.source, Eigen::Isometry3d::Identity());
  ColoredIcpConfig refine;
  refine.trim_fraction = 0.75;
  const ColoredIcpResult refined = target.align(s.source, plain.X_target_source, refine);
  const double plain_err_m = (plain.X_target_source.translation() - s.X_true.translation()).norm();
  const double refined_err_m =
      (refined.X_target_source.translation() - s.X_true.translation()).norm();
  std::printf("outliers: plain %.2f mm / %.2f deg, refined %.2f mm / %.2f deg, %d inliers\n",
              1000 * plain_err_m, rotationErrorDeg(plain.X_target_source, s.X_true),
              1000 * refined_err_m, rotationErrorDeg(refined.X_target_source, s.X_true),
              refined.num_inliers);
  EXPECT_TRUE(refined.converged) << refined.message;
  EXPECT_LT(refined_err_m, 0.003);
  EXPECT_LT(rotationErrorDeg(refined.X_target_source, s.X_true), 1.0);
  EXPECT_LT(refined_err_m, plain_err_m);
  EXPECT_EQ(refined.num_inliers,
            static_cast<int>(std::ceil(0.75 * static_cast<double>(s.source.size()))));
}

TEST(ColoredIcp, EmptyOrTinyCloudsGiveAMessage) {
  PointCloud empty, three, cloud;
  Rng rng(4);
  sampleCylinder(
      cloud, 0.04, 0.1, 500, [](const Eigen::Vector3d&) { return Rgb8(1, 2, 3); },
      Eigen::Isometry3d::Identity(), 0.0, rng);
  for (int i = 0; i < 2; ++i) three.push_back(cloud.points_W[static_cast<std::size_t>(i)]);
  const Eigen::Isometry3d start = makePose({0.01, 0, 0});
  for (const auto& [source, target] : {std::pair{&empty, &cloud}, std::pair{&cloud, &empty},
                                       std::pair{&empty, &empty}, std::pair{&three, &cloud}}) {
    const ColoredIcpResult r = alignColoredIcp(*source, *target, start);
    EXPECT_FALSE(r.converged);
    EXPECT_FALSE(r.message.empty());
    EXPECT_EQ(r.iterations, 0);
    EXPECT_TRUE(r.X_target_source.isApprox(start)) << "a failed alignment returns the start";
  }
}

TEST(ColoredIcp, InvalidConfigThrowsNamingTheField) {
  PointCloud cloud;
  cloud.push_back({0, 0, 0});
  ColoredIcpConfig bad;
  bad.trim_fraction = 1.5;
  try {
    alignColoredIcp(cloud, cloud, Eigen::Isometry3d::Identity(), bad);
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("trim_fraction = 1.5"), std::string::npos) << e.what();
  }
  // The colour weights are fixed by the tree.
  const ColoredIcpTarget target(cloud);
  ColoredIcpConfig other;
  other.color_distance_m = 0.2;
  EXPECT_THROW(target.align(cloud, Eigen::Isometry3d::Identity(), other), Error);
}

}  // namespace
}  // namespace nudge
