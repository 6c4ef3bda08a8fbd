// Simulator throughput: colour+depth render rate at 640x480 and physics real-time factor with
// 8 YCB objects and the hand (issue targets: >= 10 frames/s, >= 10x real time).

#include <benchmark/benchmark.h>

#include <filesystem>
#include <opencv2/core/mat.hpp>

#include "nudge/sim/sim_robot.hpp"
#include "nudge/sim/world.hpp"

namespace {

nudge::sim::SceneConfig heapConfig() {
  nudge::sim::SceneConfig c;
  c.seed = 1;
  c.objects_dir = std::filesystem::path(NUDGE_SHARED_DIR) / "assets" / "ycb";
  c.count = 8;
  return c;
}

nudge::sim::World& heapWorld() {
  static auto world = [] {
    auto w = nudge::sim::World::create(heapConfig());
    cv::Mat color, depth;
    w->renderIdeal(0, &color, &depth);  // the GL context and textures are made on first use
    return w;
  }();
  return *world;
}

// Ideal colour + depth (what MuJoCo/OSMesa deliver).
void BM_RenderColorDepth(benchmark::State& state) {
  auto& world = heapWorld();
  cv::Mat color, depth;
  for (auto _ : state) {
    world.renderIdeal(0, &color, &depth);
    benchmark::DoNotOptimize(color.data);
  }
  state.counters["frames_per_s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RenderColorDepth)->Unit(benchmark::kMillisecond)->UseRealTime();

// A full sensor frame: render + colour noise + rgbd depth model.
void BM_CaptureRgbdFrame(benchmark::State& state) {
  auto& world = heapWorld();
  for (auto _ : state) {
    auto frame = world.captureFrame();
    benchmark::DoNotOptimize(frame.color.data);
  }
  state.counters["frames_per_s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_CaptureRgbdFrame)->Unit(benchmark::kMillisecond)->UseRealTime();

// Physics of the settled heap with the hand moving through the workspace: 1 s simulated per
// iteration; real-time factor = simulated / wall seconds.
void BM_PhysicsRealTimeFactor(benchmark::State& state) {
  auto& world = heapWorld();
  nudge::sim::SimRobot robot(world);
  const double dt = world.timestep();
  double simulated = 0;
  for (auto _ : state) {
    world.step(static_cast<int>(1.0 / dt));
    simulated += 1.0;
  }
  state.counters["real_time_factor"] =
      benchmark::Counter(simulated, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_PhysicsRealTimeFactor)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);

// The same with the hand pushing through the heap and back (contacts with hand and objects):
// one 0.3 s push stroke per iteration.
void BM_PhysicsRealTimeFactorPushing(benchmark::State& state) {
  auto world = nudge::sim::World::create(heapConfig());
  nudge::sim::SimRobot robot(*world);
  const Eigen::Vector3d c = world->environment().heap_center_W;
  Eigen::Isometry3d X = world->environment().hand_park_W;
  X.translation() = c + Eigen::Vector3d(-0.2, 0, 0.25);
  robot.moveLinear({X, 0.3}, {}, 1.0);
  X.translation().z() = c.z() + 0.04;
  robot.moveLinear({X, 0.2}, {}, 1.0);
  double simulated = 0;
  int dir = 1;
  for (auto _ : state) {
    const double t0 = world->time();
    X.translation().x() += dir * 0.03;
    dir = -dir;
    robot.moveLinear({X, 0.1}, {}, 1.0);
    simulated += world->time() - t0;
  }
  state.counters["real_time_factor"] = benchmark::Counter(simulated, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_PhysicsRealTimeFactorPushing)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);

}  // namespace

BENCHMARK_MAIN();
