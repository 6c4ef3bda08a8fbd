// Simulator throughput: colour+depth render rate at 640x480 and physics real-time factor with
// 8 YCB objects and the hand (issue targets: >= 10 frames/s, >= 10x real time).

#include <benchmark/benchmark.h>

#include <filesystem>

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
  static auto world = nudge::sim::World::create(heapConfig());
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

}  // namespace

BENCHMARK_MAIN();
