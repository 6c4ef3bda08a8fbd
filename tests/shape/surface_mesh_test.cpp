// Surface meshes of completed clouds (thesis §4.3) checked against the true surfaces they were
// sampled from: a sphere and a box (closed form distances), with sensor-like noise; outward
// normals and winding; the viewpoint and given-normal orientations; degenerate inputs as one-line
// errors; the greedy projection vs Poisson comparison on noisy samples of YCB scans that chose the
// default method.

#include "nudge/shape/surface_mesh.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <map>
#include <numeric>

#include "nudge/core/check.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/eval/shape_metrics.hpp"
#include "nudge/geometry/kdtree.hpp"
#include "support/shared_paths.hpp"
#include "support/box_mesh.hpp"

namespace nudge::shape {
namespace {

namespace fs = std::filesystem;

const Eigen::Vector3d kCentre(0.4, -0.1, 0.08);
constexpr double kRadius = 0.05;  // a 10 cm ball (YCB's softball is 9.6 cm)

/// `n` points on the sphere (kCentre, kRadius), uniform (normalized Gaussian directions), moved
/// along the radius by Gaussian noise of `noise_m`.
std::vector<Eigen::Vector3f> spherePoints(int n, double noise_m, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<Eigen::Vector3f> p;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d d =
        Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
    p.push_back((kCentre + (kRadius + rng.normal(0.0, noise_m)) * d).cast<float>());
  }
  return p;
}

using nudge::test::boxMesh;

double distanceToBoxSurface(const Eigen::Vector3d& p, const Eigen::Vector3d& lo,
                            const Eigen::Vector3d& hi) {
  const Eigen::Vector3d out = (lo - p).cwiseMax(p - hi).cwiseMax(0.0);
  if (out.squaredNorm() > 0.0) return out.norm();
  return std::min((p - lo).minCoeff(), (hi - p).minCoeff());
}

/// Gaussian noise of `noise_m` on every coordinate.
std::vector<Eigen::Vector3f> noisy(std::vector<Eigen::Vector3f> p, double noise_m,
                                   std::uint64_t seed) {
  Rng rng(seed);
  for (auto& q : p)
    q += Eigen::Vector3d(rng.normal(0, noise_m), rng.normal(0, noise_m), rng.normal(0, noise_m))
             .cast<float>();
  return p;
}

/// Fraction of the faces whose geometric normal points away from `centre` (for convex shapes:
/// outward).
double outwardFaceFraction(const TriangleMesh& m, const Eigen::Vector3d& centre) {
  int out = 0;
  for (const auto& f : m.faces) {
    const Eigen::Vector3d& a = m.vertices[static_cast<std::size_t>(f[0])];
    const Eigen::Vector3d& b = m.vertices[static_cast<std::size_t>(f[1])];
    const Eigen::Vector3d& c = m.vertices[static_cast<std::size_t>(f[2])];
    if ((b - a).cross(c - a).dot((a + b + c) / 3.0 - centre) > 0.0) ++out;
  }
  return static_cast<double>(out) / static_cast<double>(m.faces.size());
}

double outwardNormalFraction(const TriangleMesh& m, const Eigen::Vector3d& centre) {
  int out = 0;
  for (std::size_t i = 0; i < m.vertices.size(); ++i)
    if (m.normals[i].dot(m.vertices[i] - centre) > 0.0) ++out;
  return static_cast<double>(out) / static_cast<double>(m.vertices.size());
}

/// Mean distance of the true surface (`truth`, sampled) to the mesh (sampled at 0.5 mm) [m]
/// and its 95th percentile: how well the mesh covers the surface.
std::pair<double, double> coverage(const std::vector<Eigen::Vector3f>& truth,
                                   const TriangleMesh& mesh) {
  const KdTree3f tree(eval::samplePointsOnMeshAtSpacing(mesh, 0.0005, 3));
  std::vector<double> d;
  for (const auto& q : truth) d.push_back(std::sqrt(static_cast<double>(tree.nearest(q).sq_dist)));
  const double mean = std::accumulate(d.begin(), d.end(), 0.0) / static_cast<double>(d.size());
  std::sort(d.begin(), d.end());
  return {mean, d[d.size() * 95 / 100]};
}

template <typename Fn>
void expectError(Fn&& fn, std::initializer_list<std::string> parts) {
  try {
    fn();
    ADD_FAILURE() << "no nudge::Error thrown";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    for (const auto& p : parts)
      EXPECT_NE(what.find(p), std::string::npos) << what << " lacks '" << p << "'";
  } catch (const std::exception& e) {
    ADD_FAILURE() << "wrong exception type: " << e.what();
  }
}

MeshConfig withMethod(MeshMethod m) {
  MeshConfig c;
  c.method = m;
  return c;
}

const char* name(MeshMethod m) {
  return m == MeshMethod::kGreedyProjection ? "greedy projection" : "Poisson";
}

// ---- sphere and box ---------------------------------------------------------------------------

class SurfaceMeshBothMethods : public ::testing::TestWithParam<MeshMethod> {};

TEST_P(SurfaceMeshBothMethods, ANoisySphereGivesAnOutwardMeshOnItsSurface) {
  // 3000 points (~3.2 mm apart, a completed object's density) with 0.5 mm radial noise.
  const std::vector<Eigen::Vector3f> points = spherePoints(3000, 0.0005, 21);
  const MeshResult r = meshFromPoints(points, {}, withMethod(GetParam()));
  ASSERT_FALSE(r.mesh.faces.empty()) << r.message;
  EXPECT_EQ(r.estimated_normals, 3000);
  // Vertices on the surface: mean |distance to the sphere| within 1 mm (noise 0.5 mm: mean
  // |N(0, 0.5)| = 0.4 mm for greedy projection, whose vertices are the input points; Poisson
  // smooths the noise away but cuts chords across its cells).
  double mean_off = 0;
  for (const auto& v : r.mesh.vertices) mean_off += std::abs((v - kCentre).norm() - kRadius);
  mean_off /= static_cast<double>(r.mesh.vertices.size());
  EXPECT_LT(mean_off, 0.001);
  // It covers the sphere: the true surface is on average within 1.5 mm of the mesh.
  const auto [cover_mean, cover_p95] = coverage(spherePoints(5000, 0.0, 22), r.mesh);
  EXPECT_LT(cover_mean, 0.0015);
  // Outward: vertex normals and triangle winding.
  EXPECT_GT(outwardNormalFraction(r.mesh, kCentre), 0.995);
  EXPECT_GT(outwardFaceFraction(r.mesh, kCentre), 0.995);
  if (GetParam() == MeshMethod::kPoisson) {
    EXPECT_TRUE(r.closed) << r.message;
    const double volume = 4.0 / 3.0 * M_PI * std::pow(kRadius, 3);
    EXPECT_NEAR(signedVolume(r.mesh), volume, 0.05 * volume);  // positive: wound outward
  }
  std::cout << name(GetParam()) << ", sphere: " << r.message << "; vertex off-surface "
            << 1000 * mean_off << " mm, coverage mean " << 1000 * cover_mean << " mm, p95 "
            << 1000 * cover_p95 << " mm, " << r.ms << " ms\n";
}

TEST_P(SurfaceMeshBothMethods, ANoisyBoxGivesAnOutwardMeshOnItsSurface) {
  // A 10 x 6 x 4 cm box sampled at 3 mm with 0.5 mm noise per coordinate.
  const Eigen::Vector3d lo(0.2, -0.1, 0.0), hi(0.3, -0.04, 0.04);
  const TriangleMesh box = boxMesh(lo, hi);
  const std::vector<Eigen::Vector3f> points =
      noisy(eval::samplePointsOnMeshAtSpacing(box, 0.003, 23), 0.0005, 24);
  const MeshResult r = meshFromPoints(points, {}, withMethod(GetParam()));
  ASSERT_FALSE(r.mesh.faces.empty()) << r.message;
  double mean_off = 0;
  for (const auto& v : r.mesh.vertices) mean_off += distanceToBoxSurface(v, lo, hi);
  mean_off /= static_cast<double>(r.mesh.vertices.size());
  EXPECT_LT(mean_off, 0.001);
  const auto [cover_mean, cover_p95] =
      coverage(eval::samplePointsOnMeshAtSpacing(box, 0.001, 25), r.mesh);
  EXPECT_LT(cover_mean, 0.0015);
  const Eigen::Vector3d centre = (lo + hi) / 2;
  EXPECT_GT(outwardNormalFraction(r.mesh, centre), 0.995);
  // Greedy projection's vertices are the noisy points, and where two lie closer than the noise
  // (a random sample has many such pairs) a triangle may stand steeply on the surface; it is
  // wound by its corners' normals, but its geometric normal can point along the face: ~5 % here.
  EXPECT_GT(outwardFaceFraction(r.mesh, centre), GetParam() == MeshMethod::kPoisson ? 0.98 : 0.93);
  if (GetParam() == MeshMethod::kPoisson) {
    EXPECT_TRUE(r.closed) << r.message;
    EXPECT_NEAR(signedVolume(r.mesh), 0.1 * 0.06 * 0.04, 0.1 * 0.1 * 0.06 * 0.04);
  }
  std::cout << name(GetParam()) << ", box: " << r.message << "; vertex off-surface "
            << 1000 * mean_off << " mm, coverage mean " << 1000 * cover_mean << " mm, p95 "
            << 1000 * cover_p95 << " mm, " << r.ms << " ms\n";
}

TEST_P(SurfaceMeshBothMethods, GivenNormalsAreUsedAsTheyAre) {
  // Exact inward normals: the mesh is wound inward (the caller's orientation wins).
  const std::vector<Eigen::Vector3f> points = spherePoints(2000, 0.0, 26);
  std::vector<Eigen::Vector3f> inward;
  for (const auto& p : points) inward.push_back((kCentre.cast<float>() - p).normalized());
  const MeshResult r = meshFromPoints(points, inward, withMethod(GetParam()));
  EXPECT_EQ(r.estimated_normals, 0);
  EXPECT_LT(outwardFaceFraction(r.mesh, kCentre), 0.005);
  if (GetParam() == MeshMethod::kPoisson) {
    EXPECT_LT(signedVolume(r.mesh), 0.0);
  }
}

TEST_P(SurfaceMeshBothMethods, AViewpointOrientsASingleViewTowardsTheCamera) {
  // The half of the sphere facing a camera 1 m away along +x: normals face the camera, so its
  // triangles are wound counter-clockwise seen from there.
  const Eigen::Vector3d eye = kCentre + Eigen::Vector3d(1.0, 0, 0);
  std::vector<Eigen::Vector3f> front;
  for (const auto& p : spherePoints(4000, 0.0003, 27))
    if (p.x() > kCentre.x()) front.push_back(p);
  MeshConfig config = withMethod(GetParam());
  config.orientation = NormalOrientation::kTowardsViewpoint;
  config.viewpoint_W = eye;
  const MeshResult r = meshFromPoints(front, {}, config);
  ASSERT_FALSE(r.mesh.faces.empty());
  // On the front cap the camera side is the outside.
  int facing = 0, total = 0;
  for (const auto& f : r.mesh.faces) {
    const Eigen::Vector3d& a = r.mesh.vertices[static_cast<std::size_t>(f[0])];
    const Eigen::Vector3d& b = r.mesh.vertices[static_cast<std::size_t>(f[1])];
    const Eigen::Vector3d& c = r.mesh.vertices[static_cast<std::size_t>(f[2])];
    const Eigen::Vector3d m = (a + b + c) / 3.0;
    if (m.x() < kCentre.x() + 0.2 * kRadius) continue;  // Poisson's closing cap behind
    ++total;
    if ((b - a).cross(c - a).dot(m - kCentre) > 0.0) ++facing;
  }
  ASSERT_GT(total, 100);
  EXPECT_GT(static_cast<double>(facing) / total, 0.99);
}

INSTANTIATE_TEST_SUITE_P(SurfaceMesh, SurfaceMeshBothMethods,
                         ::testing::Values(MeshMethod::kGreedyProjection, MeshMethod::kPoisson),
                         [](const ::testing::TestParamInfo<MeshMethod>& method) {
                           return method.param == MeshMethod::kGreedyProjection
                                      ? std::string("GreedyProjection")
                                      : std::string("Poisson");
                         });

TEST(SurfaceMesh, GreedyProjectionKeepsTheInputPointsAsVertices) {
  const std::vector<Eigen::Vector3f> points = spherePoints(2000, 0.0, 28);
  const MeshResult r = meshFromPoints(points, {}, withMethod(MeshMethod::kGreedyProjection));
  EXPECT_EQ(static_cast<int>(r.mesh.vertices.size()) + r.unused_points, 2000);
  EXPECT_EQ(r.poisson_depth, 0);
  const KdTree3f tree(points);
  for (const auto& v : r.mesh.vertices) EXPECT_LT(tree.nearest(v.cast<float>()).sq_dist, 1e-12f);
  for (const auto& n : r.mesh.normals) EXPECT_NEAR(n.norm(), 1.0, 1e-5);
}

TEST(SurfaceMesh, TheMeshIsWrittenAsPlyAndObj) {
  const fs::path dir =
      fs::temp_directory_path() / ("nudge_surface_mesh_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const MeshResult r = meshFromPoints(spherePoints(1500, 0.0, 29));
  writePly(dir / "sphere.ply", r.mesh);
  writeObj(dir / "sphere.obj", r.mesh);
  const TriangleMesh back = readObj(dir / "sphere.obj");
  EXPECT_EQ(back.faces.size(), r.mesh.faces.size());
  EXPECT_EQ(back.vertices.size(), r.mesh.vertices.size());
  EXPECT_GT(fs::file_size(dir / "sphere.ply"), 12 * r.mesh.vertices.size());
  fs::remove_all(dir);
}

TEST(SurfaceMesh, APointCloudWithNormalsIsMeshedWithThem) {
  const std::vector<Eigen::Vector3f> points = spherePoints(1500, 0.0, 30);
  PointCloud cloud;
  cloud.reserve(points.size(), true);
  for (std::size_t i = 0; i < points.size(); ++i) {
    // Half the normals given (exact, outward), half unknown (zero): those are estimated.
    const Eigen::Vector3f n =
        i % 2 ? Eigen::Vector3f((points[i] - kCentre.cast<float>()).normalized())
              : Eigen::Vector3f::Zero();
    cloud.push_back(points[i], n, Rgb8::Zero(), PointCloud::noPixel());
  }
  const MeshResult r = meshFromPoints(cloud);
  EXPECT_EQ(r.estimated_normals, 750);
  EXPECT_TRUE(r.closed);
  EXPECT_GT(signedVolume(r.mesh), 0.0);
}

// ---- degenerate input -------------------------------------------------------------------------

TEST(SurfaceMesh, DegenerateInputsAreOneLineErrorsNeverCrashes) {
  for (const MeshMethod m : {MeshMethod::kGreedyProjection, MeshMethod::kPoisson}) {
    const MeshConfig c = withMethod(m);
    expectError([&] { meshFromPoints(std::vector<Eigen::Vector3f>{}, {}, c); },
                {"0 distinct points", "at least 3"});
    expectError(
        [&] {
          meshFromPoints(std::vector<Eigen::Vector3f>{{0, 0, 0}, {1, 0, 0}}, {}, c);
        },
        {"2 distinct points"});
    // Three copies of one point are one point.
    expectError(
        [&] { meshFromPoints(std::vector<Eigen::Vector3f>(3, Eigen::Vector3f(1, 2, 3)), {}, c); },
        {"1 distinct points"});
    std::vector<Eigen::Vector3f> line;
    for (int i = 0; i < 100; ++i) line.emplace_back(0.001f * i, 0.002f * i, 0.5f);
    expectError([&] { meshFromPoints(line, {}, c); }, {"collinear"});
    std::vector<Eigen::Vector3f> nan = spherePoints(100, 0.0, 31);
    nan[42].z() = std::numeric_limits<float>::quiet_NaN();
    expectError([&] { meshFromPoints(nan, {}, c); }, {"point 42 is not finite"});
    const std::vector<Eigen::Vector3f> ok = spherePoints(100, 0.0, 32);
    expectError([&] { meshFromPoints(ok, std::vector<Eigen::Vector3f>(99), c); },
                {"99 normals for 100 points"});
  }
  // A flat patch is a valid surface: greedy projection triangulates it in its plane.
  std::vector<Eigen::Vector3f> flat;
  for (int i = 0; i < 30; ++i)
    for (int j = 0; j < 30; ++j) flat.emplace_back(0.003f * i, 0.003f * j, 0.7f);
  const MeshResult r = meshFromPoints(flat, {}, withMethod(MeshMethod::kGreedyProjection));
  EXPECT_GT(r.mesh.faces.size(), 1000u);  // a 30 x 30 grid has 2 * 29 * 29 = 1682 triangles
  for (const auto& v : r.mesh.vertices) EXPECT_NEAR(v.z(), 0.7, 1e-6);
  // Poisson closes it into a thin shell; it must not crash.
  EXPECT_NO_THROW(meshFromPoints(flat, {}, withMethod(MeshMethod::kPoisson)));
}

TEST(SurfaceMeshConfig, ValidateNamesFieldValueAndConstraint) {
  EXPECT_EQ(MeshConfig{}.validate(), "");
  auto check = [](auto mutate, const std::string& field) {
    MeshConfig c;
    mutate(c);
    const std::string msg = c.validate();
    EXPECT_NE(msg.find("MeshConfig." + field), std::string::npos) << msg;
    expectError([&] { meshFromPoints(spherePoints(100, 0.0, 33), {}, c); }, {field});
  };
  check([](MeshConfig& c) { c.method = static_cast<MeshMethod>(5); }, "method = 5");
  check([](MeshConfig& c) { c.normal_k = 2; }, "normal_k = 2");
  check([](MeshConfig& c) { c.viewpoint_W = Eigen::Vector3d::Zero(); },
        "viewpoint_W = 0 0 0: is used only by orientation kTowardsViewpoint");
  check([](MeshConfig& c) { c.orientation = NormalOrientation::kTowardsViewpoint; },
        "viewpoint_W = unset");
  check(
      [](MeshConfig& c) {
        c.orientation = NormalOrientation::kTowardsViewpoint;
        c.viewpoint_W = Eigen::Vector3d::Zero();
        c.interior_W = Eigen::Vector3d::Zero();
      },
      "interior_W");
  check([](MeshConfig& c) { c.orientation = static_cast<NormalOrientation>(9); },
        "orientation = 9");
  check([](MeshConfig& c) { c.orientation_k = 1; }, "orientation_k = 1");
  check([](MeshConfig& c) { c.orientation_max_tilt_deg = 0; }, "orientation_max_tilt_deg = 0");
  check([](MeshConfig& c) { c.interior_W = Eigen::Vector3d(NAN, 0, 0); }, "interior_W");
  check([](MeshConfig& c) { c.num_threads = -1; }, "num_threads = -1");
  check([](MeshConfig& c) { c.gp3_search_radius_m = -1; }, "gp3_search_radius_m = -1");
  check([](MeshConfig& c) { c.gp3_radius_factor = 0; }, "gp3_radius_factor = 0");
  check([](MeshConfig& c) { c.gp3_mu = 0; }, "gp3_mu = 0");
  check([](MeshConfig& c) { c.gp3_max_nearest_neighbors = 2; }, "gp3_max_nearest_neighbors = 2");
  check([](MeshConfig& c) { c.gp3_max_surface_angle_deg = 0; }, "gp3_max_surface_angle_deg = 0");
  check([](MeshConfig& c) { c.gp3_min_angle_deg = 60; }, "gp3_min_angle_deg = 60");
  check([](MeshConfig& c) { c.gp3_max_angle_deg = 180; }, "gp3_max_angle_deg = 180");
  check([](MeshConfig& c) { c.poisson_depth = 4; }, "poisson_depth = 4");
  check([](MeshConfig& c) { c.poisson_cell_factor = -1; }, "poisson_cell_factor = -1");
  check([](MeshConfig& c) { c.poisson_samples_per_node = 0.5; }, "poisson_samples_per_node = 0.5");
  check([](MeshConfig& c) { c.poisson_scale = 0.9; }, "poisson_scale = 0.9");
}

// ---- the comparison that chose the default ----------------------------------------------------

TEST(SurfaceMesh, YcbComparisonGreedyProjectionVersusPoisson) {
  // Closed YCB scans sampled like a completed object (3 mm, ~2000-12000 points) with 1 mm noise
  // per coordinate (Kinect-class depth noise at ~0.8 m), normals estimated and oriented by the
  // defaults; each mesh is compared with the true scan by compareShapes on a 1 mm sample of the
  // mesh, without re-alignment (both are in W): mesh -> truth is how far the surface is off,
  // truth -> mesh how much of the object it covers. The first five are shapes like those the
  // symmetry completion produces (boxes, cans, bottles, fruit: star-shaped about their centroid
  // or nearly); the last two have a real inside (the mug's cavity, the drill's handle), which the
  // centroid rule orients wrongly: reported, not asserted.
  const std::vector<std::pair<std::string, bool>> objects = {
      {"003_cracker_box", true}, {"005_tomato_soup_can", true}, {"006_mustard_bottle", true},
      {"013_apple", true},       {"011_banana", true},          {"025_mug", false},
      {"035_power_drill", false}};  // second: completion-like
  struct Row {
    bool closed = false;
    double off_mm = 0, cover_mm = 0, iou = 0, ms = 0, far = 0;
  };
  std::map<MeshMethod, std::vector<Row>> rows;
  eval::ShapeMetricsConfig unaligned_only;  // only the unaligned figures are used: no ICP steps
  unaligned_only.starts = eval::AlignmentStarts::kHalfTurns;
  unaligned_only.icp_max_iterations = 0;
  std::cout << std::fixed << std::setprecision(2)
            << "object               method             closed  mesh->truth  truth->mesh   IoU"
               "      ms\n";
  {
    for (const auto& [id, completion_like] : objects) {
      const TriangleMesh truth = readObj(test::ycbDir() / id / "visual.obj");
      const std::vector<Eigen::Vector3f> points =
          noisy(eval::samplePointsOnMeshAtSpacing(truth, 0.003, 41), 0.001, 42);
      for (const MeshMethod m : {MeshMethod::kGreedyProjection, MeshMethod::kPoisson}) {
        const MeshResult r = meshFromPoints(points, {}, withMethod(m));
        const eval::ShapeMetricsResult s = eval::compareShapes(
            eval::samplePointsOnMeshAtSpacing(r.mesh, 0.001, 43), truth, unaligned_only);
        const Row row{r.closed,
                      s.unaligned.completed_to_model_mm,
                      s.unaligned.model_to_completed_mm,
                      s.unaligned.iou,
                      r.ms,
                      r.far_vertex_fraction};
        if (completion_like) rows[m].push_back(row);
        std::cout << std::left << std::setw(21) << id << std::setw(19) << name(m) << std::setw(8)
                  << (row.closed ? "yes" : "no") << std::right << std::setw(8) << row.off_mm
                  << " mm  " << std::setw(8) << row.cover_mm << " mm  " << std::setw(6) << row.iou
                  << std::setw(8) << row.ms << "   (" << points.size() << " points; " << r.message
                  << ")\n";
      }
    }
  }
  // What the default rests on, for completion-like shapes: Poisson is closed for every object and
  // nearer to the truth in both directions on average.
  auto mean = [](const std::vector<Row>& v, double Row::*f) {
    double sum = 0;
    for (const auto& r : v) sum += r.*f;
    return sum / static_cast<double>(v.size());
  };
  for (const Row& r : rows[MeshMethod::kPoisson]) {
    EXPECT_TRUE(r.closed);
    EXPECT_LT(r.far, 0.01);  // the surface stays on the data
  }
  const double gp_off = mean(rows[MeshMethod::kGreedyProjection], &Row::off_mm);
  const double po_off = mean(rows[MeshMethod::kPoisson], &Row::off_mm);
  const double gp_cover = mean(rows[MeshMethod::kGreedyProjection], &Row::cover_mm);
  const double po_cover = mean(rows[MeshMethod::kPoisson], &Row::cover_mm);
  const double gp_ms = mean(rows[MeshMethod::kGreedyProjection], &Row::ms);
  const double po_ms = mean(rows[MeshMethod::kPoisson], &Row::ms);
  std::cout << "completion-like mean: mesh->truth greedy " << gp_off << " mm, Poisson " << po_off
            << " mm; truth->mesh greedy " << gp_cover << " mm, Poisson " << po_cover
            << " mm; time greedy " << gp_ms << " ms, Poisson " << po_ms << " ms\n";
  EXPECT_EQ(MeshConfig{}.method, MeshMethod::kPoisson);
  EXPECT_LT(po_off, gp_off);
  EXPECT_LT(po_cover, gp_cover);
}

}  // namespace
}  // namespace nudge::shape
