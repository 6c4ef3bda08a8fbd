// Benchmarks of the visual collision detection of thesis §5.1 at 640x480: dense optical flow
// (§5.1.2; Farneback as in the thesis, DIS with several settings) and the clustering + decision
// of §5.1.3 (ego-motion fit, X-means, the a_i / n_i test, jaw localization), alone and chained.
// Target: the whole chain (hand tracking ~10 ms + flow + clustering + decision) at >= 30
// frames/s on 2 cores, so flow + clustering + decision must stay within ~20 ms.
//
// The frames: a rendered textured scene (the simulator's wall and table textures, three
// textured objects, a grey arm with blue fingertips), the next frame warped by a head motion of
// 0.3 deg roll plus (2.4, 1.3) px, the object in front of the thumb pushed by another (3, -2) px,
// camera noise of 2.5 levels. Times are wall-clock per frame (OpenCV's flow runs on its own
// thread pool, all cores by default).
// Run: build/bin/collision_bench --benchmark_min_time=1

#include <benchmark/benchmark.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

#include "nudge/collision/collision_detector.hpp"
#include "nudge/collision/optical_flow.hpp"
#include "nudge/collision/xmeans.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/sim/textures.hpp"

namespace nudge::collision {
namespace {

constexpr int kW = 640, kH = 480;
constexpr double kFx = 579.4;  // the simulated head camera

/// The rendered pair and what the hand tracker would report with it.
struct Scene {
  cv::Mat prev, next_pushed, next_still;  ///< BGR frames; next with and without the push
  cv::Mat hand_mask;                      ///< arm and fingertips, CV_8UC1
  CollisionInput input;                   ///< hand point, motion, window, jaw tips
};

cv::Mat noisy(const cv::Mat& img, Rng& rng) {
  cv::Mat out = img.clone();
  for (size_t i = 0; i < out.total() * 3; ++i)
    out.data[i] = cv::saturate_cast<unsigned char>(std::lround(out.data[i] + 2.5 * rng.normal()));
  return out;
}

const Scene& scene() {
  static const Scene s = [] {
    Rng rng(5);
    Scene sc;
    // Background: wall above, linen-like laminate table below.
    cv::Mat canvas(kH, kW, CV_8UC3);
    const cv::Mat wall = sim::makeBackgroundTexture(rng, 1024);
    const cv::Mat table = sim::makeTableTexture(sim::TableTexture::kSpeckledLaminate, rng, 1024);
    wall(cv::Rect(100, 200, kW, 170)).copyTo(canvas(cv::Rect(0, 0, kW, 170)));
    table(cv::Rect(0, 0, kW, kH - 170)).copyTo(canvas(cv::Rect(0, 170, kW, kH - 170)));
    // Three objects; the first stands in front of the thumb.
    const cv::Rect pushed_obj(332, 220, 60, 44);
    const cv::Mat gingham = sim::makeTableTexture(sim::TableTexture::kGingham, rng, 256);
    const cv::Mat wood = sim::makeTableTexture(sim::TableTexture::kWood, rng, 256);
    const cv::Mat striped = sim::makeTableTexture(sim::TableTexture::kStripedCloth, rng, 256);
    gingham(cv::Rect(0, 0, 60, 44)).copyTo(canvas(pushed_obj));
    wood(cv::Rect(0, 0, 80, 120)).copyTo(canvas(cv::Rect(120, 250, 80, 120)));
    striped(cv::Rect(0, 0, 90, 70)).copyTo(canvas(cv::Rect(480, 300, 90, 70)));

    // Head motion: 0.3 deg about the image centre plus (2.4, 1.3) px; the pushed object moves
    // by another (3, -2) px.
    cv::Mat a_ego = cv::getRotationMatrix2D(cv::Point2f(319.5f, 239.5f), 0.3, 1.0);
    a_ego.at<double>(0, 2) += 2.4;
    a_ego.at<double>(1, 2) += 1.3;
    cv::Mat a_push = a_ego.clone();
    a_push.at<double>(0, 2) += 3.0;
    a_push.at<double>(1, 2) -= 2.0;
    cv::Mat still, moved, obj_mask = cv::Mat::zeros(kH, kW, CV_8UC1), obj_mask_next;
    cv::warpAffine(canvas, still, a_ego, canvas.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
    cv::warpAffine(canvas, moved, a_push, canvas.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
    obj_mask(pushed_obj).setTo(255);
    cv::warpAffine(obj_mask, obj_mask_next, a_push, canvas.size(), cv::INTER_NEAREST);
    cv::Mat pushed = still.clone();
    moved.copyTo(pushed, obj_mask_next);

    // The hand: a grey forearm from the left and two blue fingertips, moving 4 px further right
    // than the background between the frames; the mask covers both positions.
    sc.hand_mask = cv::Mat::zeros(kH, kW, CV_8UC1);
    auto drawHand = [&](cv::Mat& img, int dx) {
      cv::rectangle(img, cv::Rect(150 + dx, 236, 170, 48), cv::Scalar(120, 120, 125), cv::FILLED);
      cv::rectangle(img, cv::Rect(316 + dx, 226, 14, 14), cv::Scalar(200, 60, 20), cv::FILLED);
      cv::rectangle(img, cv::Rect(316 + dx, 280, 14, 14), cv::Scalar(200, 60, 20), cv::FILLED);
      for (const cv::Rect& r : {cv::Rect(150 + dx, 236, 170, 48), cv::Rect(316 + dx, 226, 14, 14),
                                cv::Rect(316 + dx, 280, 14, 14)})
        sc.hand_mask(r & cv::Rect(0, 0, kW, kH)).setTo(255);
    };
    sc.prev = canvas.clone();
    drawHand(sc.prev, 0);
    drawHand(still, 6);
    drawHand(pushed, 6);
    sc.prev = noisy(sc.prev, rng);
    sc.next_still = noisy(still, rng);
    sc.next_pushed = noisy(pushed, rng);

    sc.input.ignore_mask = sc.hand_mask;
    sc.input.hand_px = {320.0, 260.0};
    sc.input.hand_motion_px = {30.0, 0.0};
    sc.input.window_side_px = collisionWindowSidePx(0.08, 0.6, kFx);  // 8 cm object at 60 cm
    sc.input.jaw_tips_px = {Eigen::Vector2d(323.0, 233.0), Eigen::Vector2d(323.0, 287.0)};
    return sc;
  }();
  return s;
}

struct FlowVariant {
  const char* name;
  FlowMethod method;
  DisPreset preset;
  int finest_scale;
  int downscale;
};

const FlowVariant kVariants[] = {
    {"Farneback (thesis)", FlowMethod::kFarneback, DisPreset::kFast, -1, 1},
    {"Farneback downscale 2", FlowMethod::kFarneback, DisPreset::kFast, -1, 2},
    {"DIS ultrafast, finest scale 1 (default)", FlowMethod::kDis, DisPreset::kUltrafast, 1, 1},
    {"DIS ultrafast preset (finest scale 2)", FlowMethod::kDis, DisPreset::kUltrafast, -1, 1},
    {"DIS fast preset (finest scale 2)", FlowMethod::kDis, DisPreset::kFast, -1, 1},
    {"DIS fast, finest scale 1", FlowMethod::kDis, DisPreset::kFast, 1, 1},
    {"DIS medium preset (finest scale 1)", FlowMethod::kDis, DisPreset::kMedium, -1, 1},
    {"DIS ultrafast, finest scale 0", FlowMethod::kDis, DisPreset::kUltrafast, 0, 1},
};

FlowConfig configOf(const FlowVariant& v) {
  FlowConfig c;
  c.method = v.method;
  c.dis_preset = v.preset;
  c.dis_finest_scale = v.finest_scale;
  c.downscale = v.downscale;
  return c;
}

/// Optical flow of the pushed pair, including grey conversion and the texture mask.
void BM_OpticalFlow(benchmark::State& state) {
  const Scene& s = scene();
  const FlowVariant& v = kVariants[state.range(0)];
  OpticalFlow estimator(configOf(v));
  FlowResult r;
  for (auto _ : state) {
    r = estimator.compute(s.prev, s.next_pushed);
    benchmark::DoNotOptimize(r.flow.data);
  }
  state.SetLabel(std::string(v.name) + ": " + r.message);
}
BENCHMARK(BM_OpticalFlow)->DenseRange(0, 7)->Unit(benchmark::kMillisecond)->UseRealTime();

/// Clustering + decision (§5.1.3) on the default DIS flow: arg 0 pushed, 1 still (pure
/// ego-motion).
void BM_ClusteringAndDecision(benchmark::State& state) {
  const Scene& s = scene();
  const bool pushed = state.range(0) == 0;
  const FlowResult flow = computeOpticalFlow(s.prev, pushed ? s.next_pushed : s.next_still);
  CollisionInput in = s.input;
  in.flow = flow.flow;
  in.valid_mask = flow.valid;
  CollisionResult r;
  for (auto _ : state) {
    r = detectCollision(in);
    benchmark::DoNotOptimize(r.collision);
  }
  state.SetLabel(std::string(pushed ? "pushed: " : "ego-motion only: ") + r.message);
}
BENCHMARK(BM_ClusteringAndDecision)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

/// The chain per frame: flow (variant 0 Farneback, 2 the DIS default) + clustering + decision.
void BM_FlowClusteringDecision(benchmark::State& state) {
  const Scene& s = scene();
  const FlowVariant& v = kVariants[state.range(0)];
  OpticalFlow estimator(configOf(v));
  CollisionInput in = s.input;
  CollisionResult r;
  for (auto _ : state) {
    const FlowResult flow = estimator.compute(s.prev, s.next_pushed);
    in.flow = flow.flow;
    in.valid_mask = flow.valid;
    r = detectCollision(in);
    benchmark::DoNotOptimize(r.collision);
  }
  state.SetLabel(std::string(v.name) + ": " + r.message);
}
BENCHMARK(BM_FlowClusteringDecision)
    ->Arg(0)
    ->Arg(1)
    ->Arg(2)
    ->Arg(3)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

/// X-means alone on 4800 4-D points: a background of unit spread over a 10 x 7.5 region (the
/// detector's grid at 64 px per unit) and a 40-point object 8 sigma away in flow.
void BM_XMeans(benchmark::State& state) {
  Rng rng(3);
  Eigen::MatrixXd x(4, 4800);
  for (int i = 0; i < 4800; ++i) {
    const bool object = i < 40;
    x(0, i) = object ? 5.5 + 0.1 * rng.normal() : rng.uniform(0.0, 10.0);
    x(1, i) = object ? 4.0 + 0.1 * rng.normal() : rng.uniform(0.0, 7.5);
    x(2, i) = (object ? 8.0 : 0.0) + rng.normal();
    x(3, i) = rng.normal();
  }
  const XMeansConfig config = state.range(0) == 0 ? flowXMeansConfig() : XMeansConfig{};
  XMeansResult r;
  for (auto _ : state) {
    r = xmeans(x, config);
    benchmark::DoNotOptimize(r.bic);
  }
  state.SetLabel(std::string(state.range(0) == 0 ? "flowXMeansConfig" : "XMeansConfig{}") +
                 ": k = " + std::to_string(r.k));
}
BENCHMARK(BM_XMeans)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace nudge::collision

BENCHMARK_MAIN();
