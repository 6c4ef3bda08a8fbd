// Benchmark of the perception of one push (thesis §3.3-3.4): InteractiveSegmenter::update() --
// change detection against 5 background frames, the new frame's cloud and KD-tree,
// relocalization of every hypothesis in a changed region, per-point verification, extension and
// the new hypotheses -- on a 640x480 frame of an 8-object YCB heap after a real push by the
// simulated robot. Two cases: the first push (60 initial hypotheses, of which those in changed
// regions are relocalized) and the second push (the tracked hypotheses of the first).
// The pushes are simulated once; each iteration replays the segmenter from the recorded frames.
// Run: build/bin/push_analysis_bench --benchmark_min_time=1

#include <benchmark/benchmark.h>

#include <filesystem>
#include <memory>
#include <vector>

#include "nudge/hypotheses/hypothesis_generator.hpp"
#include "nudge/robot/push_executor.hpp"
#include "nudge/robot/segmentation_episode.hpp"
#include "nudge/segmentation/interactive_segmenter.hpp"
#include "nudge/sim/sim_robot.hpp"
#include "nudge/sim/world.hpp"

namespace nudge {
namespace {

/// Two pushes of YCB heap seed 1 with the episode's planner and executor settings.
struct Recording {
  std::vector<ObjectHypothesis> initial;
  std::vector<RgbdFrame> before1, before2;
  RgbdFrame after1, after2;
  Eigen::Vector3d direction1 = Eigen::Vector3d::Zero(), direction2 = Eigen::Vector3d::Zero();

  Recording() {
    sim::SceneConfig cfg;
    cfg.seed = 1;
    cfg.objects_dir = std::filesystem::path(NUDGE_SHARED_DIR) / "assets" / "ycb";
    auto world = sim::World::create(cfg);
    sim::SimRobot robot(*world);
    sim::SimCamera camera(*world);
    const robot::EpisodeConfig ep;
    robot.park();
    const RgbdFrame first = camera.capture();
    initial = generateHypotheses(first, ep.hypotheses).hypotheses;
    InteractiveSegmenter seg(ep.segmenter);
    seg.setInitialHypotheses(initial);
    // Push 1: the planner's choice among the initial hypotheses.
    const int i = robot::choosePushHypothesis(initial, ep.planner);
    const robot::PushPlan plan1 = robot::planPush(initial[static_cast<std::size_t>(i)], ep.planner);
    for (int f = 0; f < 5; ++f) before1.push_back(camera.capture());
    robot::executePush(robot, plan1, ep.executor);
    robot.wait(ep.settle_s);
    after1 = camera.capture();
    direction1 = plan1.direction_W;
    for (const RgbdFrame& f : before1) seg.addBackground(f);
    seg.update(after1, direction1);
    // Push 2: the selected tracked hypothesis.
    const TrackedHypothesis* s = seg.selected();
    const robot::PushPlan plan2 =
        robot::planPush(InteractiveSegmenter::toObjectHypothesis(*s), ep.planner);
    for (int f = 0; f < 5; ++f) before2.push_back(camera.capture());
    robot::executePush(robot, plan2, ep.executor);
    robot.wait(ep.settle_s);
    after2 = camera.capture();
    direction2 = plan2.direction_W;
  }
};

const Recording& recording() {
  static const Recording r;
  return r;
}

/// The last iteration's step times and summary as counters and label.
void report(benchmark::State& state, const PushUpdate& u) {
  state.counters["hypotheses"] = static_cast<double>(u.updates.size());
  state.counters["change_ms"] = u.ms.change_ms;
  state.counters["cloud_ms"] = u.ms.cloud_ms;
  state.counters["relocalize_ms"] = u.ms.relocalize_ms;
  state.counters["refine_ms"] = u.ms.refine_ms;
  state.SetLabel(u.message);
}

void BM_FirstPush(benchmark::State& state) {
  const Recording& r = recording();
  const robot::EpisodeConfig ep;
  PushUpdate u;
  for (auto _ : state) {
    state.PauseTiming();
    InteractiveSegmenter seg(ep.segmenter);
    seg.setInitialHypotheses(r.initial);
    for (const RgbdFrame& f : r.before1) seg.addBackground(f);
    state.ResumeTiming();
    u = seg.update(r.after1, r.direction1);
    benchmark::DoNotOptimize(u.selected_id);
  }
  report(state, u);
}
BENCHMARK(BM_FirstPush)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(5);

void BM_SecondPush(benchmark::State& state) {
  const Recording& r = recording();
  const robot::EpisodeConfig ep;
  PushUpdate u;
  for (auto _ : state) {
    state.PauseTiming();
    InteractiveSegmenter seg(ep.segmenter);
    seg.setInitialHypotheses(r.initial);
    for (const RgbdFrame& f : r.before1) seg.addBackground(f);
    seg.update(r.after1, r.direction1);
    for (const RgbdFrame& f : r.before2) seg.addBackground(f);
    state.ResumeTiming();
    u = seg.update(r.after2, r.direction2);
    benchmark::DoNotOptimize(u.selected_id);
  }
  report(state, u);
}
BENCHMARK(BM_SecondPush)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(5);

}  // namespace
}  // namespace nudge

BENCHMARK_MAIN();
