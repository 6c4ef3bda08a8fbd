#include "nudge/geometry/ransac.hpp"

#include <gtest/gtest.h>

#include "geometry/synthetic_scene.hpp"
#include "nudge/core/check.hpp"
#include "nudge/geometry/normals.hpp"

namespace nudge {
namespace {

using testing::axisAngleDeg;

// The brief's test conditions: sigma = 2 mm Gaussian noise on the inliers and 70 % of all points
// uniform outliers in a box around the shape.
constexpr double kSigma = 0.002;
constexpr int kInliers = 6000;
constexpr int kOutliers = 14000;  // 70 % of 20 000

/// Appends kOutliers uniform points in [lo, hi] and shuffles nothing (RANSAC draws at random).
void addOutliers(PointCloud& cloud, Rng& rng, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  for (int i = 0; i < kOutliers; ++i) cloud.push_back(testing::uniformInBox(rng, lo, hi).cast<float>());
}

/// Fraction of the first kInliers points (the true inliers) among `inliers`.
double recall(const std::vector<int>& inliers) {
  int hits = 0;
  for (const int i : inliers) hits += i < kInliers ? 1 : 0;
  return static_cast<double>(hits) / kInliers;
}

TEST(PlaneRansac, RecoversPlaneFrom70PercentOutliers) {
  Rng rng(31);
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, -0.3, 1.0).normalized();
  const Eigen::Vector3d p0(0.1, 0.0, 1.0);
  const Eigen::Vector3d u = n.unitOrthogonal(), v = n.cross(u);
  PointCloud cloud;
  for (int i = 0; i < kInliers; ++i) {
    cloud.push_back((p0 + rng.uniform(-0.2, 0.2) * u + rng.uniform(-0.2, 0.2) * v +
                     n * rng.normal(0, kSigma)).cast<float>());
  }
  addOutliers(cloud, rng, p0 - Eigen::Vector3d::Constant(0.5), p0 + Eigen::Vector3d::Constant(0.5));
  const auto res = fitPlaneRansac(cloud, PlaneRansacConfig{}, rng);
  ASSERT_TRUE(res.found) << res.message;
  // Tolerances: normal <= 1 deg, offset at p0 <= 2 mm.
  EXPECT_LT(axisAngleDeg(res.refined.normal, n), 1.0);
  EXPECT_LT(std::abs(res.refined.signedDistance(p0)), 0.002);
  EXPECT_GT(recall(res.inliers), 0.95);
  EXPECT_LT(res.rms_error, 0.003);
  EXPECT_LE(res.iterations, 1000);
  std::cout << "plane: normal error " << axisAngleDeg(res.refined.normal, n) << " deg, "
            << res.iterations << " samples, " << res.inliers.size() << " inliers\n";
}

TEST(PlaneRansac, SameSeedSameResultForAnyThreadCount) {
  Rng data(32);
  PointCloud cloud;
  for (int i = 0; i < 3000; ++i) {
    cloud.push_back(Eigen::Vector3f(static_cast<float>(data.uniform(-0.3, 0.3)),
                                    static_cast<float>(data.uniform(-0.3, 0.3)),
                                    static_cast<float>(data.normal(1.0, 0.002))));
  }
  for (int i = 0; i < 7000; ++i) cloud.push_back(testing::uniformInBox(data, {-0.5, -0.5, 0.5}, {0.5, 0.5, 1.5}).cast<float>());
  PlaneRansacConfig c1;
  c1.num_threads = 1;
  PlaneRansacConfig c3 = c1;
  c3.num_threads = 3;
  Rng a(7), b(7);
  const auto r1 = fitPlaneRansac(cloud, c1, a);
  const auto r3 = fitPlaneRansac(cloud, c3, b);
  ASSERT_TRUE(r1.found);
  EXPECT_EQ(r1.inliers, r3.inliers);
  EXPECT_EQ(r1.iterations, r3.iterations);
  EXPECT_EQ(r1.refined.normal, r3.refined.normal);
  EXPECT_EQ(a.bits(), b.bits()) << "both consumed the same random stream";
}

TEST(PlaneRansac, NormalsKeepPerpendicularFacesOut) {
  // Two perpendicular faces meeting in a line: without normals the band around the first plane
  // takes a strip of the second face.
  PointCloud cloud;
  for (int i = 0; i < 100; ++i) {
    for (int j = 0; j < 100; ++j) {
      cloud.push_back({0.003f * i, 0.003f * j, 0.0f}, {0, 0, 1}, Rgb8::Zero(), PointCloud::noPixel());
      if (j < 40) {
        cloud.push_back({0.003f * i, 0.0f, 0.003f * (j + 1)}, {0, 1, 0}, Rgb8::Zero(), PointCloud::noPixel());
      }
    }
  }
  Rng rng(33);
  const auto with = fitPlaneRansac(cloud, PlaneRansacConfig{}, rng);
  ASSERT_TRUE(with.found);
  EXPECT_EQ(with.inliers.size(), 10000u);
  PointCloud bare = cloud;
  bare.normals_W.clear();
  const auto without = fitPlaneRansac(bare, PlaneRansacConfig{}, rng);
  EXPECT_GT(without.inliers.size(), 10000u);
}

TEST(PlaneRansac, DegenerateInputIsReportedNotThrown) {
  Rng rng(34);
  PointCloud line;
  for (int i = 0; i < 500; ++i) line.push_back(Eigen::Vector3f(0.001f * i, 0.002f * i, 0.5f));
  const auto r = fitPlaneRansac(line, PlaneRansacConfig{}, rng);
  EXPECT_FALSE(r.found);
  EXPECT_FALSE(r.message.empty());
  PointCloud two;
  two.push_back({0, 0, 0});
  two.push_back({1, 0, 0});
  EXPECT_FALSE(fitPlaneRansac(two, PlaneRansacConfig{}, rng).found);
  PointCloud empty;
  EXPECT_FALSE(fitPlaneRansac(empty, PlaneRansacConfig{}, rng).found);

  PlaneRansacConfig bad;
  bad.distance_threshold_m = -1;
  EXPECT_THROW(fitPlaneRansac(two, bad, rng), Error);
  bad = PlaneRansacConfig{};
  bad.confidence = 1.0;
  EXPECT_THROW(fitPlaneRansac(two, bad, rng), Error);
  const std::vector<int> out_of_range = {0, 5};
  EXPECT_THROW(fitPlaneRansac(two, out_of_range, PlaneRansacConfig{}, rng), Error);
}

TEST(SphereRansac, RecoversSphereFrom70PercentOutliers) {
  Rng rng(35);
  const Eigen::Vector3d c(0.3, -0.2, 1.0);
  const double r = 0.08;
  PointCloud cloud;
  while (static_cast<int>(cloud.size()) < kInliers) {
    const Eigen::Vector3d d = testing::randomUnit(rng);
    if (d.dot(-c) <= 0) continue;  // the half facing a camera at the origin
    cloud.push_back((c + (r + rng.normal(0, kSigma)) * d).cast<float>());
  }
  addOutliers(cloud, rng, c - Eigen::Vector3d::Constant(0.3), c + Eigen::Vector3d::Constant(0.3));
  const auto res = fitSphereRansac(cloud, SphereRansacConfig{}, rng);
  ASSERT_TRUE(res.found) << res.message;
  // Tolerances: centre <= 3 mm, radius <= 3 mm.
  EXPECT_LT((res.refined.center - c).norm(), 0.003);
  EXPECT_NEAR(res.refined.radius, r, 0.003);
  EXPECT_GT(recall(res.inliers), 0.95);
  std::cout << "sphere: centre error " << (res.refined.center - c).norm() * 1000 << " mm, radius error "
            << std::abs(res.refined.radius - r) * 1000 << " mm, " << res.iterations << " samples\n";

  // Local (NAPSAC) sampling finds it too.
  SphereRansacConfig local;
  local.sample_radius_m = 2 * local.max_radius_m;
  const auto res_local = fitSphereRansac(cloud, local, rng);
  ASSERT_TRUE(res_local.found);
  EXPECT_LT((res_local.refined.center - c).norm(), 0.003);
}

TEST(SphereRansac, NoSphereInAPlane) {
  Rng rng(36);
  PointCloud plane;
  for (int i = 0; i < 3000; ++i) {
    plane.push_back(Eigen::Vector3f(static_cast<float>(rng.uniform(-0.2, 0.2)),
                                    static_cast<float>(rng.uniform(-0.2, 0.2)), 1.0f));
  }
  const auto r = fitSphereRansac(plane, SphereRansacConfig{}, rng);
  EXPECT_FALSE(r.found);
  EXPECT_FALSE(r.message.empty());
}

TEST(CircleRansac, RecoversCircleAmongOutliers) {
  Rng rng(37);
  std::vector<Eigen::Vector2d> pts;
  for (int i = 0; i < 600; ++i) {
    const double a = rng.uniform(0, M_PI);
    pts.emplace_back(Eigen::Vector2d(0.5, -0.2) + (0.05 + rng.normal(0, kSigma)) * Eigen::Vector2d(std::cos(a), std::sin(a)));
  }
  for (int i = 0; i < 1400; ++i) pts.emplace_back(rng.uniform(0.3, 0.7), rng.uniform(-0.4, 0.0));
  const auto res = fitCircleRansac(pts, CircleRansacConfig{}, rng);
  ASSERT_TRUE(res.found);
  EXPECT_LT((res.refined.center - Eigen::Vector2d(0.5, -0.2)).norm(), 0.003);
  EXPECT_NEAR(res.refined.radius, 0.05, 0.003);
}

/// Normals of a cylinder's visible half with angular noise, plus random unit normals.
TEST(GreatCircleRansac, CylinderAxisFromTheGaussianImageAlone) {
  Rng rng(38);
  const Eigen::Vector3d axis = Eigen::Vector3d(0.4, -0.3, 0.85).normalized();
  const Eigen::Vector3d u = axis.unitOrthogonal(), v = axis.cross(u);
  std::vector<Eigen::Vector3f> normals;
  for (int i = 0; i < 3000; ++i) {
    const double a = rng.uniform(-M_PI / 2, M_PI / 2);  // half a great circle (Figure 3.2, right)
    const Eigen::Vector3d n = std::cos(a) * u + std::sin(a) * v;
    normals.push_back((n + testing::noise3(rng, 0.06)).normalized().cast<float>());  // ~5 deg noise
  }
  for (int i = 0; i < 7000; ++i) normals.push_back(testing::randomUnit(rng).cast<float>());
  normals.push_back(Eigen::Vector3f::Zero());  // unknown normals are skipped
  const auto res = fitGreatCircleRansac(normals, GreatCircleRansacConfig{}, rng);
  ASSERT_TRUE(res.found);
  // Tolerance: axis <= 2 deg from the normals alone.
  EXPECT_LT(axisAngleDeg(res.refined.axis, axis), 2.0);
  EXPECT_EQ(std::count(res.inliers.begin(), res.inliers.end(), 10000), 0);
  std::cout << "great circle: axis error " << axisAngleDeg(res.refined.axis, axis) << " deg\n";
}

/// Points on the visible half of a cylinder (2 mm noise), 70 % outliers, normals by k-NN PCA.
TEST(CylinderRansac, RecoversCylinderFrom70PercentOutliers) {
  Rng rng(39);
  const Eigen::Vector3d axis = Eigen::Vector3d(0.2, 0.9, 0.3).normalized();
  const Eigen::Vector3d base(0.1, -0.1, 0.9);
  const double radius = 0.04, height = 0.2;
  const Eigen::Vector3d view(0, 0, 0);
  // Basis with u pointing from the axis towards the viewer, so a in [-90, 90] deg is visible.
  const Eigen::Vector3d to_view = (view - base) - (view - base).dot(axis) * axis;
  const Eigen::Vector3d u = to_view.normalized(), v = axis.cross(u);
  PointCloud cloud;
  for (int i = 0; i < kInliers; ++i) {
    const double a = rng.uniform(-M_PI / 2, M_PI / 2);
    const Eigen::Vector3d radial = std::cos(a) * u + std::sin(a) * v;
    cloud.push_back((base + rng.uniform(0, height) * axis + (radius + rng.normal(0, kSigma)) * radial).cast<float>());
  }
  const Eigen::Vector3d mid = base + 0.5 * height * axis;
  addOutliers(cloud, rng, mid - Eigen::Vector3d::Constant(0.2), mid + Eigen::Vector3d::Constant(0.2));
  KnnNormalConfig nc;
  nc.viewpoint_W = view;
  // Noise (2 mm) as large as the point spacing (2 mm) needs a wider neighbourhood than the
  // default k = 20 (median normal error 16 deg); k = 40 gives ~8 deg.
  nc.k = 40;
  cloud.normals_W = estimateKnnNormals(cloud, nc).normals_W;

  const auto res = fitCylinderRansac(cloud, CylinderRansacConfig{}, rng);
  ASSERT_TRUE(res.found) << res.message;
  // Tolerances: axis <= 3 deg, radius <= 3 mm, axis position <= 3 mm.
  const double axis_err = axisAngleDeg(res.refined.axis, axis);
  const Eigen::Vector3d w = res.refined.point - base;
  const double offset = (w - w.dot(axis) * axis).norm();
  EXPECT_LT(axis_err, 3.0);
  EXPECT_NEAR(res.refined.radius, radius, 0.003);
  EXPECT_LT(offset, 0.003);
  EXPECT_GT(recall(res.inliers), 0.9);
  std::cout << "cylinder: axis error " << axis_err << " deg, radius error "
            << std::abs(res.refined.radius - radius) * 1000 << " mm, axis offset " << offset * 1000
            << " mm, " << res.inliers.size() << " inliers\n";

  // Thread count does not change the result.
  CylinderRansacConfig one;
  one.num_threads = 1;
  CylinderRansacConfig two = one;
  two.num_threads = 2;
  Rng a(5), b(5);
  const auto r1 = fitCylinderRansac(cloud, one, a);
  const auto r2 = fitCylinderRansac(cloud, two, b);
  EXPECT_EQ(r1.inliers, r2.inliers);
  EXPECT_EQ(r1.refined.axis, r2.refined.axis);
}

/// A can standing on a table in front of a wall. The planes' normals lie on every great circle
/// through them, so they must be extracted first (§3.1.2 removes each plane's inliers); on their
/// own they must not pass for a cylinder (a plane touches a circle only along a short arc).
TEST(CylinderRansac, CanBesidePlanesAfterPlaneExtraction) {
  Rng rng(42);
  const Eigen::Vector3d axis = Eigen::Vector3d::UnitZ(), base(0.1, 0.0, 0.0);
  const Eigen::Vector3d view(0.1, -0.7, 0.6);
  Eigen::Vector3d to_view = view - base;
  to_view -= to_view.dot(axis) * axis;
  const Eigen::Vector3d u = to_view.normalized(), v = axis.cross(u);
  PointCloud planes, scene;
  for (int i = 0; i < 15000; ++i) {  // table z = 0 around the can
    const Eigen::Vector3d p(rng.uniform(-0.4, 0.4), rng.uniform(-0.3, 0.4), rng.normal(0, 0.001));
    if ((p - base).head<2>().norm() > 0.04) planes.push_back(p.cast<float>());
  }
  for (int i = 0; i < 8000; ++i) {  // wall y = 0.4
    planes.push_back(Eigen::Vector3f(static_cast<float>(rng.uniform(-0.4, 0.4)), static_cast<float>(0.4 + rng.normal(0, 0.001)),
                                     static_cast<float>(rng.uniform(0, 0.4))));
  }
  for (int i = 0; i < 3000; ++i) {  // can: r = 3.5 cm, 12 cm high, visible half
    const double a = rng.uniform(-M_PI / 2, M_PI / 2);
    scene.push_back((base + rng.uniform(0, 0.12) * axis + (0.035 + rng.normal(0, 0.001)) * (std::cos(a) * u + std::sin(a) * v))
                        .cast<float>());
  }
  scene.points_W.insert(scene.points_W.end(), planes.points_W.begin(), planes.points_W.end());
  scene.colors.resize(scene.points_W.size(), Rgb8::Zero());
  scene.pixels.resize(scene.points_W.size(), PointCloud::noPixel());
  KnnNormalConfig nc;
  nc.viewpoint_W = view;
  planes.normals_W = estimateKnnNormals(planes, nc).normals_W;
  scene.normals_W = estimateKnnNormals(scene, nc).normals_W;

  const auto only_planes = fitCylinderRansac(planes, CylinderRansacConfig{}, rng);
  EXPECT_FALSE(only_planes.found) << "radius " << only_planes.refined.radius;

  PlaneExtractionConfig pe;
  pe.ransac.min_inliers = 2000;
  const auto extracted = extractPlanes(scene, pe, rng);
  ASSERT_EQ(extracted.planes.size(), 2u);
  const auto res = fitCylinderRansac(scene, extracted.remaining, CylinderRansacConfig{}, rng);
  ASSERT_TRUE(res.found) << res.message;
  EXPECT_LT(axisAngleDeg(res.refined.axis, axis), 3.0);
  EXPECT_NEAR(res.refined.radius, 0.035, 0.003);
  const Eigen::Vector3d w = res.refined.point - base;
  EXPECT_LT((w - w.dot(axis) * axis).norm(), 0.003);
  EXPECT_GT(static_cast<double>(res.inliers.size()), 0.9 * 3000);
}

TEST(CylinderRansac, RequiresNormals) {
  Rng rng(40);
  PointCloud cloud;
  cloud.push_back({0, 0, 0});
  EXPECT_THROW(fitCylinderRansac(cloud, CylinderRansacConfig{}, rng), Error);
  PointCloud few;
  few.push_back({0, 0, 0}, {1, 0, 0}, Rgb8::Zero(), PointCloud::noPixel());
  const auto r = fitCylinderRansac(few, CylinderRansacConfig{}, rng);
  EXPECT_FALSE(r.found);
  EXPECT_FALSE(r.message.empty());
}

TEST(ExtractPlanes, FindsBothFacesOfAWedgeAndStops) {
  Rng rng(41);
  PointCloud cloud;
  for (int i = 0; i < 4000; ++i) {
    cloud.push_back(Eigen::Vector3f(static_cast<float>(rng.uniform(0, 0.3)), static_cast<float>(rng.uniform(0, 0.3)),
                                    static_cast<float>(rng.normal(0, 0.001))));
  }
  for (int i = 0; i < 2500; ++i) {
    cloud.push_back(Eigen::Vector3f(static_cast<float>(rng.uniform(0, 0.3)), static_cast<float>(rng.normal(0, 0.001)),
                                    static_cast<float>(rng.uniform(0.01, 0.2))));
  }
  for (int i = 0; i < 1000; ++i) cloud.push_back(testing::uniformInBox(rng, {0, 0.05, 0.05}, {0.3, 0.3, 0.3}).cast<float>());
  const auto res = extractPlanes(cloud, PlaneExtractionConfig{}, rng);
  ASSERT_EQ(res.planes.size(), 2u);
  EXPECT_LT(axisAngleDeg(res.planes[0].plane.normal, Eigen::Vector3d::UnitZ()), 1.0);
  EXPECT_LT(axisAngleDeg(res.planes[1].plane.normal, Eigen::Vector3d::UnitY()), 1.0);
  EXPECT_EQ(res.planes[0].clusters.size(), 1u);
  EXPECT_GT(res.remaining.size(), 900u);
  std::size_t total = res.remaining.size();
  for (const auto& p : res.planes) total += p.inliers.size();
  EXPECT_EQ(total, cloud.size()) << "every point is in exactly one plane or remaining";
}

}  // namespace
}  // namespace nudge
