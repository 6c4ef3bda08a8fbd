// The whole of thesis §3.1 (generateHypotheses: cloud, normals, height map, colour regions,
// RANSAC planes/spheres/cylinders, salient regions, filter, selection) on a real 640x480
// RealSense frame (ucn_demo/000000, ten objects) and on a simulated heap (seed 1, 8 YCB objects,
// rgbd depth), with 2 threads (the budget: <= 300 ms per frame on 2 cores) and with 1.
//
//   build-h3/bin/hypotheses_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only

#include <benchmark/benchmark.h>

#include <filesystem>

#include "nudge/core/frame_io.hpp"
#include "nudge/hypotheses/hypothesis_generator.hpp"
#include "nudge/sim/world.hpp"

namespace {

const nudge::RgbdFrame& realFrame() {
  static const nudge::RgbdFrame f =
      nudge::loadFrame(std::filesystem::path(NUDGE_SHARED_DIR) / "real" / "ucn_demo", "000000");
  return f;
}

const nudge::RgbdFrame& simFrame() {
  static const nudge::RgbdFrame f = [] {
    nudge::sim::SceneConfig scene;
    scene.seed = 1;
    scene.objects_dir = std::filesystem::path(NUDGE_SHARED_DIR) / "assets" / "ycb";
    return nudge::sim::World::create(scene)->captureFrame();
  }();
  return f;
}

void run(benchmark::State& state, const nudge::RgbdFrame& frame) {
  nudge::HypothesisConfig config;
  config.num_threads = static_cast<int>(state.range(0));
  nudge::HypothesisResult r;
  for (auto _ : state) {
    r = nudge::generateHypotheses(frame, config);
    benchmark::DoNotOptimize(r.hypotheses.data());
  }
  state.counters["hypotheses"] = static_cast<double>(r.hypotheses.size());
  state.counters["planes_ms"] = r.ms.planes_ms;
  state.counters["spheres_ms"] = r.ms.spheres_ms;
  state.counters["cylinders_ms"] = r.ms.cylinders_ms;
  state.counters["color_ms"] = r.ms.color_ms;
}

void BM_HypothesesRealFrame(benchmark::State& state) { run(state, realFrame()); }
BENCHMARK(BM_HypothesesRealFrame)->Arg(2)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_HypothesesSimulatedFrame(benchmark::State& state) { run(state, simFrame()); }
BENCHMARK(BM_HypothesesSimulatedFrame)
    ->Arg(2)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
