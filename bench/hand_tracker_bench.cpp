// Hand tracking (thesis §5.1.1) per frame on rendered 640x480 RGB-D frames of the simulated world:
// the hand above the table in view of the head camera, 2 cm / 5 deg calibration error. Target:
// <= 10 ms per update on one core, so that tracking, optical flow, clustering and the collision
// decision together reach 30 frames/s on two cores.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <vector>

#include "nudge/collision/hand_tracker.hpp"
#include "nudge/core/pose.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/sim/sim_robot.hpp"
#include "nudge/sim/world.hpp"

namespace {

using nudge::collision::HandTracker;
using nudge::collision::HandTrackResult;

struct Recording {
  std::vector<nudge::RgbdFrame> frames;  ///< sensor frames of the still hand (fresh noise each)
  Eigen::Isometry3d X_WG_believed;
  double width_m = 0;
};

const Recording& recording() {
  static const Recording rec = [] {
    nudge::sim::SceneConfig c;
    c.seed = 3;
    c.objects_dir = std::filesystem::path(NUDGE_SHARED_DIR) / "assets" / "ycb";
    c.count = 3;
    c.layout = nudge::sim::Layout::kSpread;
    c.calibration_error_m = 0.02;
    c.calibration_error_deg = 5.0;
    auto world = nudge::sim::World::create(c);
    // Fingers down, 14 cm above the table in front of the heap; the head looks at the palm.
    Eigen::Isometry3d X = world->environment().hand_park_W;
    X.translation() = world->environment().heap_center_W + Eigen::Vector3d(-0.1, 0.03, 0.14);
    X.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()) * X.linear();
    world->setGripperTarget(0.06);
    world->resetHand(X);
    double pan = 0, tilt = 0;
    world->lookAtAngles(X * Eigen::Vector3d(0, 0, -0.10), &pan, &tilt);
    world->setHeadTarget(pan, tilt);
    world->step(1000);
    nudge::sim::SimRobot robot(*world);
    Recording r;
    for (int i = 0; i < 8; ++i) r.frames.push_back(world->captureFrame());
    r.X_WG_believed = robot.sense().X_WG;
    r.width_m = world->gripperWidth();
    return r;
  }();
  return rec;
}

// Steady-state tracking: one update per iteration on the recorded frames in turn.
void BM_HandTrackerUpdate(benchmark::State& state) {
  const Recording& rec = recording();
  HandTracker tracker;
  for (const nudge::RgbdFrame& f : rec.frames) tracker.update(f, rec.X_WG_believed, rec.width_m);
  std::size_t k = 0;
  int tracked = 0;
  for (auto _ : state) {
    const HandTrackResult r =
        tracker.update(rec.frames[k++ % rec.frames.size()], rec.X_WG_believed, rec.width_m);
    tracked += r.status == nudge::collision::HandTrackStatus::kTracked;
    benchmark::DoNotOptimize(r.X_WG);
  }
  state.counters["tracked_share"] =
      static_cast<double>(tracked) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_HandTrackerUpdate)->Unit(benchmark::kMillisecond);

// The first frame after reset(): the marker is searched over the whole interval around
// proprioception and corrects the particles' position.
void BM_HandTrackerFirstFrame(benchmark::State& state) {
  const Recording& rec = recording();
  HandTracker tracker;
  for (auto _ : state) {
    tracker.reset(rec.X_WG_believed, rec.width_m);
    const HandTrackResult r = tracker.update(rec.frames[0], rec.X_WG_believed, rec.width_m);
    benchmark::DoNotOptimize(r.X_WG);
  }
}
BENCHMARK(BM_HandTrackerFirstFrame)->Unit(benchmark::kMillisecond);

// Accuracy over held-out poses (the numbers quoted in collision/hand_tracker.hpp): scenes with
// seeds 20-31, each with its own world (3 YCB objects spread, calibration error 2 cm / 5 deg in a
// direction drawn from the seed) and a hand pose drawn from Rng(77 seed) as in the test; 8 frames
// of the still hand from reset(); errors of frames 4-8 against the true pose. One iteration
// (~20 s: world creation and rendering dominate).
void BM_HandTrackerAccuracy(benchmark::State& state) {
  std::vector<double> pos_mm, rot_deg;
  for (auto _ : state) {
    pos_mm.clear();
    rot_deg.clear();
    for (std::uint64_t seed = 20; seed < 32; ++seed) {
      nudge::sim::SceneConfig c;
      c.seed = seed;
      c.objects_dir = std::filesystem::path(NUDGE_SHARED_DIR) / "assets" / "ycb";
      c.count = 3;
      c.layout = nudge::sim::Layout::kSpread;
      c.calibration_error_m = 0.02;
      c.calibration_error_deg = 5.0;
      auto world = nudge::sim::World::create(c);
      nudge::Rng rng(seed * 77);
      Eigen::Isometry3d X = world->environment().hand_park_W;
      X.translation() =
          world->environment().heap_center_W +
          Eigen::Vector3d(rng.uniform(-0.15, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(0.1, 0.2));
      X.linear() = Eigen::AngleAxisd(rng.uniform(-0.8, 0.8), Eigen::Vector3d::UnitZ()) *
                   Eigen::AngleAxisd(rng.uniform(-0.3, 0.3), Eigen::Vector3d::UnitY()) *
                   Eigen::AngleAxisd(rng.uniform(-0.3, 0.3), Eigen::Vector3d::UnitX()) * X.linear();
      world->setGripperTarget(rng.uniform(0.03, 0.09));
      world->resetHand(X);
      double pan = 0, tilt = 0;
      world->lookAtAngles(X * Eigen::Vector3d(0, 0, -0.10), &pan, &tilt);
      world->setHeadTarget(pan, tilt);
      world->step(1000);
      nudge::sim::SimRobot robot(*world);
      HandTracker tracker;
      for (int k = 0; k < 8; ++k) {
        const nudge::robot::Proprioception p = robot.sense();
        const HandTrackResult r = tracker.update(world->captureFrame(), p.X_WG, p.gripper_width_m);
        if (k < 3) continue;
        const Eigen::Isometry3d truth = world->trueHandPose();
        pos_mm.push_back(1000.0 * (r.X_WG.translation() - truth.translation()).norm());
        rot_deg.push_back(nudge::rotationAngleDeg(truth.linear().transpose() * r.X_WG.linear()));
      }
    }
  }
  auto quantile = [](std::vector<double> v, double q) {
    std::sort(v.begin(), v.end());
    return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5)];
  };
  state.counters["pos_median_mm"] = quantile(pos_mm, 0.5);
  state.counters["pos_p90_mm"] = quantile(pos_mm, 0.9);
  state.counters["pos_max_mm"] = quantile(pos_mm, 1.0);
  state.counters["rot_median_deg"] = quantile(rot_deg, 0.5);
  state.counters["rot_p90_deg"] = quantile(rot_deg, 0.9);
  state.counters["rot_max_deg"] = quantile(rot_deg, 1.0);
}
BENCHMARK(BM_HandTrackerAccuracy)->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
