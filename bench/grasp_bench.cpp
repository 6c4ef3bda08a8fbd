// Benchmark of the parallel-gripper grasp planner (grasp/grasp_planner.hpp, thesis §4.3): a
// completed object of ~5000 points (a 6 x 4 x 12 cm box, or a cylinder r = 3.5 cm, h = 10 cm,
// sampled on its whole surface with normals) among ~20000 scene points (a 60 x 60 cm patch of the
// table every 5 mm and two neighbouring boxes 2 cm away), with the default configuration
// (300 orientations, 1 cm positions). range(0): 1 = the support plane is given (its points are
// handled by the plane test), 0 = not (the table points are obstacles like any other);
// range(1): 1 = normals given, 0 = estimated by the planner. Single-threaded (the planner is).
// Run: build/bin/grasp_bench --benchmark_min_time=1

#include <benchmark/benchmark.h>

#include <cmath>

#include "nudge/grasp/grasp_planner.hpp"

namespace nudge::grasp {
namespace {

constexpr double kTableZ = 0.75;

/// The surface of an axis-aligned box (centre c, full sizes) every `spacing`, outward normals.
void addBox(PointCloud& cloud, const Eigen::Vector3d& c, const Eigen::Vector3d& size,
            double spacing, bool normals) {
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
          Eigen::Vector3f n = Eigen::Vector3f::Zero();
          n[axis] = static_cast<float>(s);
          if (normals)
            cloud.push_back((c + q).cast<float>(), n, Rgb8::Zero(), PointCloud::noPixel());
          else
            cloud.push_back((c + q).cast<float>());
        }
    }
}

void addCylinder(PointCloud& cloud, const Eigen::Vector3d& base, double r, double h, double spacing,
                 bool normals) {
  const int na = static_cast<int>(std::round(2 * M_PI * r / spacing));
  const int nh = static_cast<int>(std::round(h / spacing));
  const auto add = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
    if (normals)
      cloud.push_back(p.cast<float>(), n.cast<float>(), Rgb8::Zero(), PointCloud::noPixel());
    else
      cloud.push_back(p.cast<float>());
  };
  for (int i = 0; i < na; ++i) {
    const Eigen::Vector3d n(std::cos(2 * M_PI * i / na), std::sin(2 * M_PI * i / na), 0.0);
    for (int j = 0; j <= nh; ++j) add(base + r * n + Eigen::Vector3d(0, 0, h * j / nh), n);
  }
  for (double x = -r; x <= r; x += spacing)
    for (double y = -r; y <= r; y += spacing)
      if (x * x + y * y <= r * r) {
        add(base + Eigen::Vector3d(x, y, 0), -Eigen::Vector3d::UnitZ());
        add(base + Eigen::Vector3d(x, y, h), Eigen::Vector3d::UnitZ());
      }
}

GraspInput makeInput(bool cylinder, bool support, bool normals) {
  GraspInput in;
  const Eigen::Vector3d c(0.55, 0.0, kTableZ);
  if (cylinder)
    addCylinder(in.object_W, c, 0.035, 0.10, 0.00235, normals);  // ~5000 points
  else
    addBox(in.object_W, c + Eigen::Vector3d(0, 0, 0.06), {0.06, 0.04, 0.12}, 0.0024, normals);
  for (double x = -0.3; x <= 0.3; x += 0.005)
    for (double y = -0.3; y <= 0.3; y += 0.005)
      in.scene_W.push_back(Eigen::Vector3f(static_cast<float>(c.x() + x),
                                           static_cast<float>(c.y() + y),
                                           static_cast<float>(kTableZ)));
  // Two neighbours 2 cm from the object's +y and -x sides.
  addBox(in.scene_W, c + Eigen::Vector3d(0, 0.035 + 0.02 + 0.03, 0.06), {0.08, 0.06, 0.12}, 0.0035,
         false);
  addBox(in.scene_W, c + Eigen::Vector3d(-0.035 - 0.02 - 0.03, 0, 0.05), {0.06, 0.08, 0.10}, 0.0035,
         false);
  if (support) in.support_W = Plane{Eigen::Vector3d::UnitZ(), -kTableZ};
  return in;
}

void BM_PlanGrasps(benchmark::State& state, bool cylinder) {
  const GraspInput in = makeInput(cylinder, state.range(0) == 1, state.range(1) == 1);
  GraspPlan plan;
  for (auto _ : state) {
    plan = planGrasps(in);
    benchmark::DoNotOptimize(plan.candidates.data());
  }
  if (plan.status != GraspPlanStatus::kPlanned) state.SkipWithError(plan.message.c_str());
  state.counters["object_points"] = static_cast<double>(in.object_W.size());
  state.counters["scene_points"] = static_cast<double>(in.scene_W.size());
  state.counters["scene_kept"] = plan.num_scene_points;
  state.counters["evaluated"] = plan.num_evaluated;
  state.counters["accepted"] = plan.num_accepted;
  state.counters["colliding"] = plan.num_colliding;
  state.counters["best_score"] = plan.candidates.empty() ? 0.0 : plan.best().score;
}

BENCHMARK_CAPTURE(BM_PlanGrasps, box, false)
    ->ArgsProduct({{1, 0}, {1, 0}})
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_PlanGrasps, cylinder, true)
    ->ArgsProduct({{1, 0}, {1}})
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace nudge::grasp

BENCHMARK_MAIN();
