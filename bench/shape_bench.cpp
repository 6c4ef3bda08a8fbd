// Benchmark of the symmetry-based shape completion (thesis ch. 4, Table 6.2): completeShape() on
// single views of YCB objects cut out of a simulated 640x480 frame by the ground-truth mask
// (every second pixel, as the segmentation's clouds), at the thesis's 2000 candidate poses
// (10 support planes x 20 positions x 10 orientations), on 1 and 2 threads. The per-step
// milliseconds of the last iteration are reported as counters.
// Run: build/bin/shape_bench --benchmark_min_time=1

#include <benchmark/benchmark.h>

#include <filesystem>
#include <algorithm>
#include <map>
#include <string>

#include "nudge/geometry/point_cloud.hpp"
#include "nudge/shape/symmetry_completion.hpp"
#include "nudge/sim/world.hpp"

namespace nudge {
namespace {

/// The completion input of one object standing among two others (spread layout).
CompletionInput makeInput(const std::string& id, const std::string& other1,
                          const std::string& other2) {
  sim::SceneConfig cfg;
  cfg.seed = 3;
  cfg.objects_dir = std::filesystem::path(NUDGE_SHARED_DIR) / "assets" / "ycb";
  cfg.layout = sim::Layout::kSpread;
  cfg.object_ids = {id, other1, other2};
  auto world = sim::World::create(cfg);
  const RgbdFrame frame = world->captureFrame();
  const cv::Mat instances = world->renderInstances();
  int instance = 0;
  for (const auto& o : world->objects())
    if (o.asset.id == id) instance = o.instance;
  CompletionInput input;
  CompletionView view;
  view.camera = frame.camera;
  view.X_WC = frame.X_WC;
  view.depth_m = frame.depth_m;
  for (int v = 0; v < frame.camera.height; v += 2)
    for (int u = 0; u < frame.camera.width; u += 2) {
      const float z = frame.depth_m.at<float>(v, u);
      if (instances.at<std::uint16_t>(v, u) != instance || !(z > 0.0f)) continue;
      view.object_W.push_back((frame.X_WC * frame.camera.backProject(u, v, z)).cast<float>());
    }
  input.views.push_back(view);
  CloudConfig cloud;
  cloud.pixel_stride = 2;
  input.scene_R = makeOrganizedCloud(frame, cloud).cloud.points_W;
  return input;
}

const CompletionInput& inputFor(const std::string& id) {
  static std::map<std::string, CompletionInput> cache;
  auto it = cache.find(id);
  if (it == cache.end())
    it = cache.emplace(id, makeInput(id, "024_bowl", "061_foam_brick")).first;
  return it->second;
}

/// range(0): threads; range(1): 0 = the default sampling (20 x 10 per support plane kept), 1 =
/// orientations raised so that there are 2000 candidates whatever the number of support planes
/// (the thesis's 2000 assume 10 planes; a table-top scene keeps 1-3).
void BM_CompleteShape(benchmark::State& state, const std::string& id) {
  const CompletionInput& input = inputFor(id);
  SymmetryCompletionConfig config;
  config.num_threads = static_cast<int>(state.range(0));
  if (state.range(1) == 1) {
    const CompletionResult probe = completeShape(input, config);
    const int planes = std::max<int>(1, static_cast<int>(probe.support.planes.size()));
    config.num_orientations = (2000 + 20 * planes - 1) / (20 * planes);
  }
  CompletionResult r;
  for (auto _ : state) {
    r = completeShape(input, config);
    benchmark::DoNotOptimize(r.points_R.data());
  }
  if (r.status != CompletionStatus::kCompleted) state.SkipWithError(r.message.c_str());
  state.counters["points_in"] = r.num_original;
  state.counters["points_out"] = static_cast<double>(r.points_R.size());
  state.counters["candidates"] = r.num_candidates;
  state.counters["support_ms"] = r.ms.support;
  state.counters["symmetry_ms"] = r.ms.symmetry;
  state.counters["sides_bottom_ms"] = r.ms.sides_bottom;
}

BENCHMARK_CAPTURE(BM_CompleteShape, mustard_bottle, std::string("006_mustard_bottle"))
    ->ArgsProduct({{1, 2}, {0, 1}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_CompleteShape, cracker_box, std::string("003_cracker_box"))
    ->ArgsProduct({{1, 2}, {0, 1}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_CompleteShape, mug, std::string("025_mug"))
    ->ArgsProduct({{1, 2}, {0, 1}})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace nudge

BENCHMARK_MAIN();
