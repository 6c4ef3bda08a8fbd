// Benchmarks of the motion estimation of thesis §3.3 at the sizes the pipeline uses: change
// detection (§3.3.1) on a 640x480 frame against 5 background frames, and colored ICP (§3.3.2-3.3.3)
// of a 5 000-point object hypothesis against a 300 000-point scene from one start and from 20
// starts of a global search (the scene's KD-tree built once, outside the timed loop).
// Run: build/bin/segmentation_bench --benchmark_min_time=0.5

#include <benchmark/benchmark.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>
#include <utility>

#include "nudge/core/rng.hpp"
#include "nudge/geometry/colored_icp.hpp"
#include "nudge/segmentation/change_detector.hpp"

namespace nudge {
namespace {

/// A 640x480 capture of a scene of coloured rectangles with 2.5-level pixel noise and 1 mm depth
/// noise; `shift_px` moves one rectangle (the pushed object).
RgbdFrame frame(Rng& rng, int shift_px) {
  cv::Mat bgr(480, 640, CV_8UC3, cv::Scalar(60, 120, 170));
  cv::rectangle(bgr, cv::Rect(100, 100, 120, 90), cv::Scalar(40, 40, 200), cv::FILLED);
  cv::rectangle(bgr, cv::Rect(300 + shift_px, 200, 80, 120), cv::Scalar(200, 90, 30), cv::FILLED);
  cv::rectangle(bgr, cv::Rect(420, 60, 150, 80), cv::Scalar(128, 128, 128), cv::FILLED);
  RgbdFrame f;
  f.color.create(480, 640, CV_8UC3);
  f.depth_m.create(480, 640, CV_32FC1);
  for (int r = 0; r < 480; ++r) {
    for (int c = 0; c < 640; ++c) {
      const cv::Vec3b in = bgr.at<cv::Vec3b>(r, c);
      cv::Vec3b out;
      for (int k = 0; k < 3; ++k)
        out[k] = cv::saturate_cast<unsigned char>(std::lround(in[k] + 2.5 * rng.normal()));
      f.color.at<cv::Vec3b>(r, c) = out;
      f.depth_m.at<float>(r, c) = static_cast<float>(0.8 + 0.001 * rng.normal());
    }
  }
  return f;
}

void BM_ChangeDetectorAddBackground(benchmark::State& state) {
  Rng rng(1);
  const RgbdFrame f = frame(rng, 0);
  ChangeDetector detector;  // one detector over many pushes: reset() keeps its buffers
  for (auto _ : state) {
    detector.reset();
    for (int i = 0; i < 5; ++i) detector.addBackground(f);
    benchmark::DoNotOptimize(detector.numBackgroundFrames());
  }
  state.SetLabel("5 frames 640x480");
}
BENCHMARK(BM_ChangeDetectorAddBackground)->Unit(benchmark::kMillisecond);

void BM_ChangeDetectorDetect(benchmark::State& state) {
  Rng rng(2);
  ChangeDetector detector;
  for (int i = 0; i < 5; ++i) detector.addBackground(frame(rng, 0));
  const RgbdFrame after = frame(rng, 30);
  std::string message;
  for (auto _ : state) {
    ChangeResult r = detector.detect(after);
    benchmark::DoNotOptimize(r.changed_fraction);
    message = std::move(r.message);
  }
  state.SetLabel("640x480: " + message);
}
BENCHMARK(BM_ChangeDetectorDetect)->Unit(benchmark::kMillisecond);

/// A textured box's five visible faces, `n` points, mapped by X, 1 mm noise.
void addBox(PointCloud& cloud, const Eigen::Vector3d& half, int n, const Eigen::Isometry3d& X,
            Rng& rng, const Rgb8& a, const Rgb8& b) {
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d p(rng.uniform(-half.x(), half.x()), rng.uniform(-half.y(), half.y()),
                      rng.uniform(0.0, 2 * half.z()));
    const int face = static_cast<int>(rng.index(5));
    if (face == 0) p.z() = 2 * half.z();
    if (face == 1) p.x() = -half.x();
    if (face == 2) p.x() = half.x();
    if (face == 3) p.y() = -half.y();
    if (face == 4) p.y() = half.y();
    const bool checker = (static_cast<int>(std::floor(p.x() / 0.02) + std::floor(p.y() / 0.02) +
                                           std::floor(p.z() / 0.02)) &
                          1) != 0;
    const Eigen::Vector3d q =
        X * p + 0.001 * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
    cloud.push_back(q.cast<float>(), checker ? a : b);
  }
}

struct IcpScene {
  PointCloud source, target;
  Eigen::Isometry3d X_true;
};

/// 300 000 scene points: a 1 x 1 m table (240k) and 12 textured boxes (5k each), one of which is
/// the 5 000-point hypothesis moved by 3 cm and 10 deg.
const IcpScene& icpScene() {
  static const IcpScene scene = [] {
    Rng rng(3);
    IcpScene s;
    s.X_true = Eigen::Translation3d(0.024, 0.018, 0.0) *
               Eigen::AngleAxisd(10.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ());
    addBox(s.source, {0.04, 0.03, 0.05}, 5000, Eigen::Isometry3d::Identity(), rng,
           Rgb8(250, 220, 30), Rgb8(200, 30, 30));
    addBox(s.target, {0.04, 0.03, 0.05}, 5000, s.X_true, rng, Rgb8(250, 220, 30),
           Rgb8(200, 30, 30));
    for (int k = 0; k < 11; ++k) {
      const double a = 2 * M_PI * k / 11;
      const Eigen::Isometry3d X(Eigen::Translation3d(0.3 * std::cos(a), 0.3 * std::sin(a), 0.0) *
                                Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()));
      addBox(s.target, {0.04, 0.03, 0.05}, 5000, X, rng,
             Rgb8(static_cast<std::uint8_t>(20 * k), 120, 200), Rgb8(240, 240, 240));
    }
    for (int i = 0; i < 240000; ++i) {
      s.target.push_back(Eigen::Vector3f(static_cast<float>(rng.uniform(-0.5, 0.5)),
                                         static_cast<float>(rng.uniform(-0.5, 0.5)),
                                         static_cast<float>(0.001 * rng.normal())),
                         Rgb8(200, 180, 150));
    }
    return s;
  }();
  return scene;
}

void BM_ColoredIcpBuildTarget(benchmark::State& state) {
  const IcpScene& s = icpScene();
  for (auto _ : state) {
    const ColoredIcpTarget target(s.target);
    benchmark::DoNotOptimize(target.size());
  }
  state.SetLabel("300k points, 7-D KD-tree");
}
BENCHMARK(BM_ColoredIcpBuildTarget)->Unit(benchmark::kMillisecond);

void BM_ColoredIcpOneStart(benchmark::State& state) {
  const IcpScene& s = icpScene();
  const ColoredIcpTarget target(s.target);
  ColoredIcpResult r;
  for (auto _ : state) {
    r = target.align(s.source, Eigen::Isometry3d::Identity());
    benchmark::DoNotOptimize(r.iterations);
  }
  state.counters["iterations"] = r.iterations;
  state.counters["t_err_mm"] =
      1000.0 * (r.X_target_source.translation() - s.X_true.translation()).norm();
  state.SetLabel("5k source vs 300k scene");
}
BENCHMARK(BM_ColoredIcpOneStart)->Unit(benchmark::kMillisecond);

void BM_ColoredIcpTwentyStarts(benchmark::State& state) {
  const IcpScene& s = icpScene();
  const ColoredIcpTarget target(s.target);
  // 20 starts of a global search: 5 positions within 5 cm of the old pose x 4 orientations.
  std::vector<Eigen::Isometry3d> starts;
  for (int p = 0; p < 5; ++p) {
    const double a = 2 * M_PI * p / 5;
    for (int o = 0; o < 4; ++o) {
      starts.push_back(Eigen::Translation3d(p == 0 ? 0.0 : 0.05 * std::cos(a),
                                            p == 0 ? 0.0 : 0.05 * std::sin(a), 0.0) *
                       Eigen::AngleAxisd(o * M_PI / 2, Eigen::Vector3d::UnitZ()));
    }
  }
  double best_err_m = 0.0;
  int total_iterations = 0;
  for (auto _ : state) {
    double best = 1e9;
    total_iterations = 0;
    for (const Eigen::Isometry3d& start : starts) {
      const ColoredIcpResult r = target.align(s.source, start);
      total_iterations += r.iterations;
      if (r.mean_joint_error_m < best) {
        best = r.mean_joint_error_m;
        best_err_m = (r.X_target_source.translation() - s.X_true.translation()).norm();
      }
    }
    benchmark::DoNotOptimize(best);
  }
  state.counters["iterations"] = total_iterations;
  state.counters["best_t_err_mm"] = 1000.0 * best_err_m;
  state.SetLabel("20 starts, tree built once");
}
BENCHMARK(BM_ColoredIcpTwentyStarts)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace nudge

BENCHMARK_MAIN();
