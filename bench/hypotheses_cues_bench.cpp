// The hypothesis cues of thesis §3.1 on a real 640x480 RealSense frame (ucn_demo/000000, ten
// objects on a table), on one core (OpenCV's own threads off): colour regions (§3.1.1, budget
// 80 ms), saliency (§3.1.3) and the height filter (§3.1.4).
//
//   build-hyp/bin/hypotheses_cues_bench --benchmark_repetitions=5
//   --benchmark_report_aggregates_only

#include <benchmark/benchmark.h>

#include <filesystem>
#include <opencv2/core.hpp>
#include <vector>

#include "nudge/core/frame_io.hpp"
#include "nudge/hypotheses/color_regions.hpp"
#include "nudge/hypotheses/height_filter.hpp"
#include "nudge/hypotheses/saliency.hpp"

namespace {

const nudge::RgbdFrame& frame() {
  static const nudge::RgbdFrame f =
      nudge::loadFrame(std::filesystem::path(NUDGE_SHARED_DIR) / "real" / "ucn_demo", "000000");
  return f;
}

void colorRegions(benchmark::State& state, nudge::ColorRegionConfig config) {
  std::size_t n = 0;
  for (auto _ : state) {
    const std::vector<nudge::ImageRegion> regions = nudge::findColorRegions(frame().color, config);
    n = regions.size();
    benchmark::DoNotOptimize(n);
  }
  state.counters["regions"] = static_cast<double>(n);
}

// The default: nudge's MSCR at half resolution.
void BM_ColorRegions(benchmark::State& state) { colorRegions(state, {}); }
BENCHMARK(BM_ColorRegions)->Unit(benchmark::kMillisecond);

// The same at full resolution, the reason for downscale = 2.
void BM_ColorRegionsFullResolution(benchmark::State& state) {
  nudge::ColorRegionConfig config;
  config.downscale = 1;
  colorRegions(state, config);
}
BENCHMARK(BM_ColorRegionsFullResolution)->Unit(benchmark::kMillisecond);

// OpenCV's MSCR (cv::MSER on the colour image) at half resolution, for comparison.
void BM_ColorRegionsOpenCv(benchmark::State& state) {
  nudge::ColorRegionConfig config;
  config.engine = nudge::ColorRegionEngine::kOpenCv;
  config.edge_blur_size = 3;
  colorRegions(state, config);
}
BENCHMARK(BM_ColorRegionsOpenCv)->Unit(benchmark::kMillisecond);

void BM_SaliencyMap(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(nudge::saliencyMap(frame().color));
}
BENCHMARK(BM_SaliencyMap)->Unit(benchmark::kMillisecond);

void BM_SalientRegions(benchmark::State& state) {
  std::size_t n = 0;
  for (auto _ : state) {
    n = nudge::findSalientRegions(frame().color).size();
    benchmark::DoNotOptimize(n);
  }
  state.counters["regions"] = static_cast<double>(n);
}
BENCHMARK(BM_SalientRegions)->Unit(benchmark::kMillisecond);

void BM_HeightMap(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(nudge::computeHeightMap(frame()));
}
BENCHMARK(BM_HeightMap)->Unit(benchmark::kMillisecond);

// Judging every colour region of the frame against a precomputed height map.
void BM_HeightFilterAllColorRegions(benchmark::State& state) {
  const nudge::HeightMap map = nudge::computeHeightMap(frame());
  const std::vector<nudge::ImageRegion> regions = nudge::findColorRegions(frame().color);
  int kept = 0;
  for (auto _ : state) {
    kept = 0;
    for (const nudge::ImageRegion& r : regions)
      kept += nudge::liesHigherThanSurroundings(map, r.pixels) ? 1 : 0;
    benchmark::DoNotOptimize(kept);
  }
  state.counters["regions"] = static_cast<double>(regions.size());
  state.counters["kept"] = kept;
}
BENCHMARK(BM_HeightFilterAllColorRegions)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  cv::setNumThreads(1);  // the budgets are for one core
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
