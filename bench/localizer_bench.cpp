// Benchmark of the object localizer of thesis §3.5 (recognition/localizer.hpp): one view of a
// simulated YCB cracker box (5 408 points at stride 2, from the ground-truth mask of YCB spread
// scene seed 7) localized in the 640x480 frame after the box was moved by 10 cm and turned by
// 40 deg (a stride-2 scene cloud of ~70 000 points): histogram windows over the whole image, ~65
// colour-ICP starts, refinement, match error. Target (issue 5): <= 0.5 s per view on 2 cores.
// The frame's cloud and KD-trees (LocalizationScene) are built once per frame for all views and
// models, outside the timed loop; BM_LocalizationSceneBuild times that build.
// Run: build/bin/localizer_bench --benchmark_min_time=2

#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>

#include "nudge/recognition/localizer.hpp"
#include "nudge/sim/world.hpp"

namespace nudge {
namespace {

struct Setup {
  ObjectModel model;
  RgbdFrame frame;
  LocalizerConfig config;
  std::unique_ptr<LocalizationScene> scene;

  Setup() {
    sim::SceneConfig cfg;
    cfg.seed = 7;
    cfg.objects_dir = std::filesystem::path(NUDGE_SHARED_DIR) / "assets" / "ycb";
    cfg.layout = sim::Layout::kSpread;
    cfg.object_ids = {"003_cracker_box", "005_tomato_soup_can", "021_bleach_cleanser"};
    auto world = sim::World::create(cfg);
    const RgbdFrame learn = world->captureFrame();
    const cv::Mat inst = world->renderInstances();
    CloudConfig cc;
    cc.pixel_stride = 2;
    const OrganizedCloud oc = makeOrganizedCloud(learn, cc);
    std::vector<int> idx;
    for (int i = 0; i < static_cast<int>(oc.cloud.size()); ++i) {
      const Eigen::Vector2i px = oc.cloud.pixels[i];
      if (inst.at<std::uint16_t>(px.y(), px.x()) == 1) idx.push_back(i);
    }
    ObjectView v;
    v.points_W = oc.cloud.subset(idx);
    v.camera = learn.camera;
    v.X_WC = learn.X_WC;
    model.views.push_back(v);
    // Moved 10 cm towards the heap centre's -x side and turned by 40 deg about the vertical.
    const Eigen::Isometry3d X_WO = world->objects()[0].X_WO;
    const Eigen::Vector3d p = X_WO.translation();
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.linear() = Eigen::AngleAxisd(40.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).matrix();
    X.translation() = p + Eigen::Vector3d(p.x() > 0.5 ? -0.1 : 0.1, 0, 0) - X.linear() * p;
    world->setObjectPose(1, X * X_WO);
    world->settle(2.0);
    frame = world->captureFrame();
    config.search.num_threads = 2;
    scene = std::make_unique<LocalizationScene>(frame, config);
  }
};

Setup& setup() {
  static Setup s;
  return s;
}

void BM_LocalizeView(benchmark::State& state) {
  Setup& s = setup();
  LocalizerConfig config = s.config;
  config.search.num_threads = static_cast<int>(state.range(0));
  double error = 0;
  for (auto _ : state) {
    const ViewMatch m = localizeView(s.model, 0, *s.scene, config);
    error = m.error_m;
    benchmark::DoNotOptimize(m);
  }
  state.counters["points"] = static_cast<double>(s.model.views[0].points_W.size());
  state.counters["error_mm"] = error * 1e3;
}
BENCHMARK(BM_LocalizeView)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_LocalizationSceneBuild(benchmark::State& state) {
  Setup& s = setup();
  for (auto _ : state) {
    LocalizationScene scene(s.frame, s.config);
    benchmark::DoNotOptimize(scene);
  }
}
BENCHMARK(BM_LocalizationSceneBuild)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace nudge

BENCHMARK_MAIN();
