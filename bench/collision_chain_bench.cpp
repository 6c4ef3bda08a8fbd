// Benchmark of the whole visual collision check per camera frame (thesis §5.1, §6.3.1 "frames per
// second"): robot::CollisionMonitor::update() -- hand tracking (particle filter), optical flow
// against the previous frame (on a second thread meanwhile), X-means clustering of the flow and
// the decision in the window in front of the hand -- on 640x480 frames of the simulated hand
// approaching an object, with DIS (the default) and with Farneback (the thesis's) flow.
// The frames are rendered once; each iteration feeds the next recorded frame.
// Run: build/bin/collision_chain_bench --benchmark_min_time=1

#include <benchmark/benchmark.h>

#include <vector>

#include "nudge/eval/collision_eval.hpp"
#include "nudge/robot/collision_monitor.hpp"
#include "nudge/sim/sim_robot.hpp"
#include "nudge/sim/world.hpp"

namespace nudge {
namespace {

/// 30 frames (1 s at 30 frames/s) of the hand moving in beside an object, with proprioception.
struct Recording {
  std::vector<RgbdFrame> frames;
  std::vector<robot::Proprioception> proprio;
  robot::HandGeometry hand;

  Recording() {
    sim::SceneConfig cfg;
    cfg.seed = 3;
    cfg.layout = sim::Layout::kSpread;
    cfg.count = 3;
    auto world = sim::World::create(cfg);
    sim::SimRobot robot(*world);
    hand = world->handGeometry();
    robot::CollisionMonitor monitor(hand);
    const int instance = world->objects().front().instance;
    eval::approachBeside(*world, robot, monitor, instance, 0.03, 0.05, 0, 0.02, 0.05, 1.0 / 30.0);
    // Then 30 frames with the hand creeping on towards the object.
    const robot::Proprioception start = robot.sense();
    for (int k = 0; k < 30; ++k) {
      world->step(static_cast<int>(1.0 / 30.0 / world->timestep()));
      frames.push_back(world->captureFrame());
      proprio.push_back(robot.sense());
    }
    (void)start;
  }
};

const Recording& recording() {
  static const Recording r;
  return r;
}

void BM_CollisionMonitorUpdate(benchmark::State& state) {
  const Recording& rec = recording();
  robot::CollisionMonitorConfig config;
  if (state.range(0) == 1) config.flow.method = collision::FlowMethod::kFarneback;
  robot::CollisionMonitor monitor(rec.hand, config);
  std::size_t k = 0;
  double tracker = 0, flow = 0, detect = 0;
  int n = 0;
  for (auto _ : state) {
    const robot::MonitorResult r = monitor.update(rec.frames[k], rec.proprio[k]);
    benchmark::DoNotOptimize(r.collision);
    if (r.status == robot::MonitorStatus::kOk) {
      tracker += r.ms.tracker_ms;
      flow += r.ms.flow_ms;
      detect += r.ms.detect_ms;
      ++n;
    }
    k = (k + 1) % rec.frames.size();
  }
  state.SetLabel(state.range(0) == 1 ? "farneback" : "dis");
  if (n > 0) {
    state.counters["tracker_ms"] = tracker / n;
    state.counters["flow_ms"] = flow / n;
    state.counters["detect_ms"] = detect / n;
  }
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_CollisionMonitorUpdate)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace nudge

BENCHMARK_MAIN();
