// Benchmark of the relocalization of thesis §3.3.3: a simulated YCB sugar box (seed 18, ~2 400
// points at stride 2, the size of a typical hypothesis) moved by 12 cm and 40 deg, found in the
// 640x480 frame after the move (stride-2 scene cloud, ~70 000 points) by ICP from the old pose,
// the histogram-window global search (~90 starts) and the refinement. The scene's KD-tree
// (ColoredIcpTarget) is built outside the timed loop, as the pipeline builds it once per frame
// for all hypotheses; BM_ColoredIcpTargetBuild times that build.
// Run: build/bin/relocalizer_bench --benchmark_min_time=2

#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <vector>

#include "nudge/core/rng.hpp"
#include "nudge/geometry/colored_icp.hpp"
#include "nudge/segmentation/change_detector.hpp"
#include "nudge/segmentation/relocalizer.hpp"
#include "nudge/sim/world.hpp"

namespace nudge {
namespace {

/// The scene before and after the move, built once.
struct Setup {
  PointCloud hypothesis;
  OrganizedCloud after;
  cv::Mat changed;
  Eigen::Vector3d direction_W{1, 0, 0};
  std::unique_ptr<ColoredIcpTarget> target;

  Setup() {
    sim::SceneConfig cfg;
    cfg.seed = 18;
    cfg.objects_dir = std::filesystem::path(NUDGE_SHARED_DIR) / "assets" / "ycb";
    cfg.layout = sim::Layout::kSpread;
    cfg.count = 3;
    auto world = sim::World::create(cfg);
    ChangeDetector detector;
    std::vector<RgbdFrame> frames;
    for (int i = 0; i < 5; ++i) {
      frames.push_back(world->captureFrame());
      detector.addBackground(frames.back());
    }
    CloudConfig cc;
    cc.pixel_stride = 2;
    const OrganizedCloud before = makeOrganizedCloud(frames[0], cc);
    const cv::Mat inst = world->renderInstances();
    // The most visible object is the hypothesis.
    std::vector<std::vector<int>> per_instance(world->objects().size() + 1);
    for (int i = 0; i < static_cast<int>(before.cloud.size()); ++i) {
      const Eigen::Vector2i px = before.cloud.pixels[i];
      per_instance[inst.at<std::uint16_t>(px.y(), px.x())].push_back(i);
    }
    int k = 1;
    for (int j = 1; j < static_cast<int>(per_instance.size()); ++j)
      if (per_instance[j].size() > per_instance[k].size()) k = j;
    hypothesis = before.cloud.subset(per_instance[k]);
    // 12 cm and 40 deg about z towards the table centre's side with room (+y or -y).
    Eigen::Isometry3d X = world->objects()[k - 1].X_WO;
    direction_W = Eigen::Vector3d(0, X.translation().y() > 0 ? -1.0 : 1.0, 0);
    X.linear() = Eigen::AngleAxisd(40 * M_PI / 180, Eigen::Vector3d::UnitZ()) * X.linear();
    X.translation() += 0.12 * direction_W + Eigen::Vector3d(0, 0, 0.002);
    world->setObjectPose(k, X);
    world->settle(2.0);
    const RgbdFrame f_after = world->captureFrame();
    after = makeOrganizedCloud(f_after, cc);
    changed = detector.detect(f_after).changed;
    target = std::make_unique<ColoredIcpTarget>(after.cloud);
  }
};

const Setup& setup() {
  static const Setup s;
  return s;
}

void BM_Relocalize(benchmark::State& state) {
  const Setup& s = setup();
  RelocalizerConfig config;
  config.num_threads = static_cast<int>(state.range(0));
  int starts = 0;
  for (auto _ : state) {
    Rng rng(1);
    const RelocalizationResult r =
        relocalize(s.hypothesis, s.after, *s.target, s.changed, s.direction_W, config, rng);
    starts = r.starts_tried;
    benchmark::DoNotOptimize(r.X_new_old);
  }
  state.counters["hypothesis_points"] = static_cast<double>(s.hypothesis.size());
  state.counters["scene_points"] = static_cast<double>(s.after.cloud.size());
  state.counters["starts"] = starts;
}
BENCHMARK(BM_Relocalize)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_ColoredIcpTargetBuild(benchmark::State& state) {
  const Setup& s = setup();
  for (auto _ : state) {
    ColoredIcpTarget t(s.after.cloud);
    benchmark::DoNotOptimize(t.size());
  }
}
BENCHMARK(BM_ColoredIcpTargetBuild)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace nudge

BENCHMARK_MAIN();
