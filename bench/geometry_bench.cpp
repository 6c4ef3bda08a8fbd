// Benchmarks of the geometry layer (thesis §3.1.2 primitives, §3.3.2 nearest neighbours) at the
// sizes the pipeline uses: a 640x480 RGB-D frame, a 20 000-point cloud for RANSAC, a KD-tree
// queried 10 000 times. Run: build/bin/geometry_bench --benchmark_min_time=0.5
// The synthetic scenes come from the tests' ray caster (tests/geometry/synthetic_scene.hpp).

#include <benchmark/benchmark.h>

#include "../tests/geometry/synthetic_scene.hpp"
#include "nudge/geometry/clustering.hpp"
#include "nudge/geometry/kdtree.hpp"
#include "nudge/geometry/normals.hpp"
#include "nudge/geometry/point_cloud.hpp"
#include "nudge/geometry/ransac.hpp"
#include "nudge/geometry/rigid_fit.hpp"

namespace nudge {
namespace {

/// A table-top scene: table, two boxes, a ball, seen obliquely from a head camera at 640x480 with
/// 1 mm depth noise.
const RgbdFrame& tableFrame() {
  static const RgbdFrame frame = [] {
    Rng rng(1);
    const std::vector<testing::Shape> shapes = {
        testing::Shape::box({-0.6, -0.6, -0.02}, {0.6, 0.6, 0.0}),
        testing::Shape::box({-0.15, -0.05, 0.0}, {-0.02, 0.08, 0.1}),
        testing::Shape::box({0.05, 0.0, 0.0}, {0.2, 0.1, 0.06}),
        testing::Shape::sphere({0.0, -0.15, 0.05}, 0.05),
        testing::Shape::plane({0, -1, 0}, 0.8)};  // a wall behind the table
    return testing::render(shapes, CameraModel{}, testing::lookAt({0.0, -0.7, 0.6}, {0.0, 0.0, 0.0}),
                           0.001, rng)
        .frame;
  }();
  return frame;
}

/// 20 000 points, 30 % on a plane patch (2 mm noise), the rest uniform outliers.
PointCloud planeCloud() {
  Rng rng(2);
  PointCloud c;
  for (int i = 0; i < 6000; ++i) {
    c.push_back(Eigen::Vector3f(static_cast<float>(rng.uniform(-0.2, 0.2)), static_cast<float>(rng.uniform(-0.2, 0.2)),
                                static_cast<float>(rng.normal(1.0, 0.002))));
  }
  for (int i = 0; i < 14000; ++i) c.push_back(testing::uniformInBox(rng, {-0.5, -0.5, 0.5}, {0.5, 0.5, 1.5}).cast<float>());
  return c;
}

/// 20 000 points, 30 % on the visible half of a cylinder (r = 4 cm, 2 mm noise), with k-NN
/// normals (k = 40).
PointCloud cylinderCloud() {
  Rng rng(3);
  const Eigen::Vector3d axis = Eigen::Vector3d(0.2, 0.9, 0.3).normalized();
  const Eigen::Vector3d base(0.1, -0.1, 0.9);
  const Eigen::Vector3d to_view = -base - (-base).dot(axis) * axis;
  const Eigen::Vector3d u = to_view.normalized(), v = axis.cross(u);
  PointCloud c;
  for (int i = 0; i < 6000; ++i) {
    const double a = rng.uniform(-M_PI / 2, M_PI / 2);
    c.push_back((base + rng.uniform(0, 0.2) * axis + (0.04 + rng.normal(0, 0.002)) * (std::cos(a) * u + std::sin(a) * v))
                    .cast<float>());
  }
  const Eigen::Vector3d mid = base + 0.1 * axis;
  for (int i = 0; i < 14000; ++i) {
    c.push_back(testing::uniformInBox(rng, mid - Eigen::Vector3d::Constant(0.2), mid + Eigen::Vector3d::Constant(0.2)).cast<float>());
  }
  KnnNormalConfig nc;
  nc.viewpoint_W = Eigen::Vector3d::Zero();
  nc.k = 40;
  c.normals_W = estimateKnnNormals(c, nc).normals_W;
  return c;
}

void BM_MakeOrganizedCloud640x480(benchmark::State& state) {
  const RgbdFrame& f = tableFrame();
  for (auto _ : state) benchmark::DoNotOptimize(makeOrganizedCloud(f));
}
BENCHMARK(BM_MakeOrganizedCloud640x480)->Unit(benchmark::kMillisecond);

void BM_OrganizedNormals640x480(benchmark::State& state) {
  const OrganizedCloud oc = makeOrganizedCloud(tableFrame());
  int valid = 0;
  for (auto _ : state) valid = estimateOrganizedNormals(oc).num_valid;
  state.counters["points"] = static_cast<double>(oc.cloud.size());
  state.counters["with_normal"] = valid;
}
BENCHMARK(BM_OrganizedNormals640x480)->Unit(benchmark::kMillisecond);

void BM_CloudAndNormals640x480(benchmark::State& state) {
  const RgbdFrame& f = tableFrame();
  for (auto _ : state) {
    OrganizedCloud oc = makeOrganizedCloud(f);
    oc.cloud.normals_W = estimateOrganizedNormals(oc).normals_W;
    benchmark::DoNotOptimize(oc);
  }
}
BENCHMARK(BM_CloudAndNormals640x480)->Unit(benchmark::kMillisecond);

void BM_KnnNormals20k(benchmark::State& state) {
  PointCloud c = planeCloud();
  KnnNormalConfig nc;
  nc.num_threads = static_cast<int>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(estimateKnnNormals(c, nc));
}
BENCHMARK(BM_KnnNormals20k)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_PlaneRansac20k(benchmark::State& state) {
  const PointCloud c = planeCloud();
  PlaneRansacConfig config;
  config.num_threads = static_cast<int>(state.range(0));
  int iterations = 0;
  for (auto _ : state) {
    Rng rng(4);
    iterations = fitPlaneRansac(c, config, rng).iterations;
  }
  state.counters["samples"] = iterations;
}
BENCHMARK(BM_PlaneRansac20k)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_SphereRansac20k(benchmark::State& state) {
  Rng data(5);
  PointCloud c;
  const Eigen::Vector3d center(0.3, -0.2, 1.0);
  while (c.size() < 6000) {
    const Eigen::Vector3d d = testing::randomUnit(data);
    if (d.dot(-center) > 0) c.push_back((center + (0.08 + data.normal(0, 0.002)) * d).cast<float>());
  }
  for (int i = 0; i < 14000; ++i) {
    c.push_back(testing::uniformInBox(data, center - Eigen::Vector3d::Constant(0.3), center + Eigen::Vector3d::Constant(0.3)).cast<float>());
  }
  SphereRansacConfig config;
  config.num_threads = static_cast<int>(state.range(0));
  for (auto _ : state) {
    Rng rng(6);
    benchmark::DoNotOptimize(fitSphereRansac(c, config, rng));
  }
}
BENCHMARK(BM_SphereRansac20k)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_CylinderRansac20k(benchmark::State& state) {
  const PointCloud c = cylinderCloud();
  CylinderRansacConfig config;
  config.num_threads = static_cast<int>(state.range(0));
  for (auto _ : state) {
    Rng rng(7);
    benchmark::DoNotOptimize(fitCylinderRansac(c, config, rng));
  }
}
BENCHMARK(BM_CylinderRansac20k)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_ExtractPlanes640x480Stride2(benchmark::State& state) {
  CloudConfig cc;
  cc.pixel_stride = 2;
  const OrganizedCloud oc = makeOrganizedCloud(tableFrame(), cc);
  PlaneExtractionConfig config;
  config.ransac.min_inliers = 50;
  config.ransac.num_threads = 1;
  std::size_t planes = 0;
  for (auto _ : state) {
    Rng rng(8);
    planes = extractPlanes(oc, config, rng).planes.size();
  }
  state.counters["points"] = static_cast<double>(oc.cloud.size());
  state.counters["planes"] = static_cast<double>(planes);
}
BENCHMARK(BM_ExtractPlanes640x480Stride2)->Unit(benchmark::kMillisecond);

std::vector<Eigen::Vector3f> randomPoints(int n, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<Eigen::Vector3f> pts;
  pts.reserve(n);
  for (int i = 0; i < n; ++i) pts.push_back(testing::uniformInBox(rng, {-0.5, -0.5, 0.5}, {0.5, 0.5, 1.5}).cast<float>());
  return pts;
}

void BM_KdTreeBuild(benchmark::State& state) {
  const auto pts = randomPoints(static_cast<int>(state.range(0)), 9);
  for (auto _ : state) benchmark::DoNotOptimize(KdTree3f(pts));
}
BENCHMARK(BM_KdTreeBuild)->Arg(20000)->Arg(300000)->Unit(benchmark::kMillisecond);

void BM_KdTreeNearest10k(benchmark::State& state) {
  const KdTree3f tree(randomPoints(static_cast<int>(state.range(0)), 10));
  const auto queries = randomPoints(10000, 11);
  for (auto _ : state) {
    int sum = 0;
    for (const auto& q : queries) sum += tree.nearest(q).index;
    benchmark::DoNotOptimize(sum);
  }
}
BENCHMARK(BM_KdTreeNearest10k)->Arg(20000)->Arg(300000)->Unit(benchmark::kMillisecond);

void BM_KdTreeKnn10Queries10k(benchmark::State& state) {
  const KdTree3f tree(randomPoints(20000, 12));
  const auto queries = randomPoints(10000, 13);
  std::vector<KdNeighbor> nb;
  for (auto _ : state) {
    for (const auto& q : queries) tree.knn(q, 10, nb);
    benchmark::DoNotOptimize(nb);
  }
}
BENCHMARK(BM_KdTreeKnn10Queries10k)->Unit(benchmark::kMillisecond);

void BM_RigidFit1000(benchmark::State& state) {
  Rng rng(14);
  std::vector<Eigen::Vector3d> a, b;
  const Eigen::Isometry3d X = testing::lookAt({0.1, 0.2, 0.3}, {1, 1, 1});
  for (int i = 0; i < 1000; ++i) {
    b.push_back(testing::uniformInBox(rng, {-0.1, -0.1, -0.1}, {0.1, 0.1, 0.1}));
    a.push_back(X * b.back());
  }
  for (auto _ : state) benchmark::DoNotOptimize(fitRigidTransform(a, b));
}
BENCHMARK(BM_RigidFit1000)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace nudge

BENCHMARK_MAIN();
