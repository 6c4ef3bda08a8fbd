#include "nudge/geometry/ransac.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <numeric>
#include <optional>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/geometry/kdtree.hpp"
#include "nudge/geometry/parallel.hpp"

namespace nudge {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

/// Samples drawn (sequentially) and then scored (in parallel) per batch. Fixed, so that the Rng
/// stream and the stopping point do not depend on the thread count; 32 keeps 2-8 threads busy
/// and wastes at most 31 samples past the adaptive stopping bound.
constexpr int kBatch = 32;
/// Attempts to draw distinct sample indices before a sample is given up (counts as drawn).
constexpr int kDrawAttempts = 20;
/// Scoring checks every this many points whether the sample can still beat the best so far.
constexpr int kAbortStride = 1024;
/// Circle searches per axis candidate of the cylinder search: each retry drops the inliers of a
/// circle that covered too short an arc (a plane touching it), so that a cylinder seen beside
/// one or two planes is still found.
constexpr int kCircleAttempts = 3;
/// Fewer candidates than this are scored on one thread: a batch of 32 samples over 2000 points
/// takes ~0.1 ms, close to the cost of synchronizing a team of threads.
constexpr int kMinPointsPerThread = 2000;

// ---- Generic RANSAC engine ----------------------------------------------------------------------

/// Samples needed to draw one all-inlier sample of size k with probability `confidence` when a
/// fraction w of the points are inliers.
int requiredIterations(double w, int k, double confidence, int max_iterations) {
  if (w >= 1.0) return 1;
  const double wk = std::pow(w, k);
  if (wk <= 1e-12) return max_iterations;
  const double n = std::log(1.0 - confidence) / std::log1p(-wk);
  return n >= max_iterations ? max_iterations : std::max(1, static_cast<int>(std::ceil(n)));
}

struct EngineConfig {
  int sample_size = 3;
  int max_iterations = 1000;
  double confidence = 0.999;
  int num_threads = 0;
  bool keep_all = false;  ///< keep every sample's model and exact score (no early abort)
  /// Only samples with more inliers than this count (and scoring stops early below it): a
  /// caller that already holds a model with this support needs nothing weaker.
  int min_score = 0;
};

template <typename Model>
struct EngineResult {
  bool found = false;
  Model model{};
  int score = 0;
  int iterations = 0;
  std::vector<std::optional<Model>> all_models;  ///< if keep_all
  std::vector<int> all_scores;                   ///< if keep_all
};

/// Draws k distinct indices in [0, n): uniformly, or (if `tree`) the first uniformly and the rest
/// among its neighbours within `radius`. Returns false if that fails.
bool drawSample(Rng& rng, int n, int k, const KdTree3f* tree, float radius,
                std::vector<KdNeighbor>& nb, int* out) {
  out[0] = static_cast<int>(rng.index(n));
  if (tree != nullptr) {
    // Unsorted: nanoflann visits the (deterministic) tree in a fixed order, so the neighbour
    // order is reproducible without sorting thousands of neighbours per sample.
    tree->radius(tree->points()[out[0]], radius, nb, /*sorted=*/false);
    if (static_cast<int>(nb.size()) < k) return false;  // includes the first point itself
  }
  for (int j = 1; j < k; ++j) {
    bool ok = false;
    for (int attempt = 0; attempt < kDrawAttempts && !ok; ++attempt) {
      const int cand = tree != nullptr ? nb[rng.index(nb.size())].index
                                       : static_cast<int>(rng.index(n));
      ok = std::find(out, out + j, cand) == out + j;
      if (ok) out[j] = cand;
    }
    if (!ok) return false;
  }
  return true;
}

/// RANSAC over n items: solve(const int* sample) -> optional<Model>; score(model, to_beat) ->
/// inlier count, which may stop early and return any value <= to_beat once the model cannot
/// exceed to_beat. Best = highest score, earliest sample on ties. The samples of each batch are
/// drawn sequentially from `rng` before the batch is scored in parallel (STYLE.md §8); the team
/// of threads is started once per call, since a batch takes only ~0.1-1 ms.
template <typename Model, typename Solve, typename Score>
EngineResult<Model> runRansac(int n, const EngineConfig& cfg, Rng& rng, const KdTree3f* tree,
                              float sample_radius, Solve&& solve, Score&& score) {
  EngineResult<Model> res;
  const int k = cfg.sample_size;
  if (n < k) return res;
  std::vector<int> samples(static_cast<std::size_t>(kBatch) * k);
  std::vector<char> drawn(kBatch);
  std::vector<std::optional<Model>> models(kBatch);
  std::vector<int> scores(kBatch);
  std::vector<KdNeighbor> nb;
  // With a floor min_score, a model beating it has an inlier fraction above (min_score + 1) / n:
  // once that many samples make finding one likely enough, searching further is pointless.
  const int floor_needed =
      cfg.min_score > 0 ? requiredIterations((cfg.min_score + 1.0) / n, k, cfg.confidence,
                                             cfg.max_iterations)
                        : cfg.max_iterations;
  int needed = floor_needed;
  int batch = 0;
  int to_beat = -1;
  auto draw = [&]() {  // sequential: the Rng stream does not depend on the thread count
    batch = std::min(kBatch, cfg.max_iterations - res.iterations);
    for (int b = 0; b < batch; ++b) {
      drawn[b] = drawSample(rng, n, k, tree, sample_radius, nb,
                            &samples[static_cast<std::size_t>(b) * k]);
    }
    to_beat = cfg.keep_all ? -1 : std::max(res.score, cfg.min_score);
  };
  auto work = [&](int t, int threads) {
    for (int b = t; b < batch; b += threads) {
      models[b].reset();
      scores[b] = -1;
      if (!drawn[b]) continue;
      models[b] = solve(&samples[static_cast<std::size_t>(b) * k]);
      if (models[b]) scores[b] = score(*models[b], to_beat);
    }
  };
  auto next = [&]() {
    // Reduce in sample order: deterministic whatever the thread count.
    for (int b = 0; b < batch; ++b) {
      if (cfg.keep_all) {
        res.all_models.push_back(models[b]);
        res.all_scores.push_back(scores[b]);
      }
      if (models[b] && scores[b] > res.score && scores[b] > cfg.min_score) {
        res.found = true;
        res.score = scores[b];
        res.model = *models[b];
      }
    }
    res.iterations += batch;
    if (res.found) {
      needed = std::min(floor_needed, requiredIterations(static_cast<double>(res.score) / n, k,
                                                         cfg.confidence, cfg.max_iterations));
    }
    if (res.iterations >= needed) return false;
    draw();
    return true;
  };
  // Threads only pay off when a batch is long: below ~2000 points per sample, one thread.
  const int threads = n >= kMinPointsPerThread ? std::min(detail::resolveThreads(cfg.num_threads), kBatch) : 1;
  draw();
  detail::teamRounds(threads, work, next);
  return res;
}

// ---- Shared helpers -----------------------------------------------------------------------------

/// The candidate points of a 3-D search, gathered contiguously for the scoring loops.
struct Gathered {
  std::vector<int> cloud_index;  ///< position in the gather -> index into the cloud
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Vector3f> normals;  ///< empty if not used
};

Gathered gather(const PointCloud& cloud, std::span<const int> candidates, bool with_normals,
                bool skip_unknown_normals, const char* where) {
  if (const std::string e = cloud.validate(); !e.empty()) NUDGE_FAIL(where, ": cloud: ", e);
  Gathered g;
  g.cloud_index.reserve(candidates.size());
  g.points.reserve(candidates.size());
  if (with_normals) g.normals.reserve(candidates.size());
  const int n = static_cast<int>(cloud.size());
  for (const int i : candidates) {
    NUDGE_CHECK(i >= 0 && i < n, where, ": candidate index ", i, " outside [0, ", n, ")");
    if (!cloud.points_W[i].allFinite()) continue;
    if (with_normals) {
      if (skip_unknown_normals && cloud.normals_W[i].squaredNorm() < 0.25f) continue;
      g.normals.push_back(cloud.normals_W[i]);
    }
    g.cloud_index.push_back(i);
    g.points.push_back(cloud.points_W[i]);
  }
  return g;
}

std::vector<int> allIndices(std::size_t n) {
  std::vector<int> all(n);
  std::iota(all.begin(), all.end(), 0);
  return all;
}

/// Normal test: unknown (zero) normals pass; otherwise |n . dir| >= cos_tol.
inline bool normalAgrees(const std::vector<Eigen::Vector3f>& normals, int i,
                         const Eigen::Vector3f& dir, float cos_tol) {
  if (normals.empty()) return true;
  const Eigen::Vector3f& n = normals[i];
  if (n.squaredNorm() < 0.25f) return true;
  return std::abs(n.dot(dir)) >= cos_tol;
}

std::unique_ptr<KdTree3f> samplingTree(const std::vector<Eigen::Vector3f>& points, double radius) {
  if (radius <= 0.0) return nullptr;
  return std::make_unique<KdTree3f>(points);
}

/// Counts inliers of one model, in blocks of kAbortStride points (a branch-free inner loop the
/// compiler can vectorize), stopping early once the model cannot exceed `to_beat`.
template <typename IsInlier>
int countInliers(int n, int to_beat, IsInlier&& is_inlier) {
  int count = 0;
  for (int begin = 0; begin < n; begin += kAbortStride) {
    const int end = std::min(n, begin + kAbortStride);
    int block = 0;
    for (int i = begin; i < end; ++i) block += is_inlier(i) ? 1 : 0;
    count += block;
    if (count + (n - end) <= to_beat) return count;
  }
  return count;
}

/// Refit rounds (refit on the inliers, re-collect the inliers) until the inlier set stops
/// changing. A minimal-sample model is off by up to the noise over the sample's extent; the
/// inliers of its band, re-centred by each refit, converge in 2-4 rounds. The bound only stops
/// an oscillation between two inlier sets.
constexpr int kMaxRefitRounds = 10;

/// Collects inliers of `model`, refits until the inliers are stable, fills the result.
/// collect(model) -> local inlier positions (ascending); refit(local positions) ->
/// optional<Model>; dist(model, i) -> residual.
template <typename Model, typename Collect, typename Refit, typename Dist>
void finishResult(RansacResult<Model>& out, const Model& model, const std::vector<int>& to_input,
                  int min_inliers, Collect&& collect, Refit&& refit, Dist&& dist) {
  out.model = model;
  std::vector<int> local = collect(model);
  out.num_sample_inliers = static_cast<int>(local.size());
  Model refined = model;
  for (int round = 0; round < kMaxRefitRounds; ++round) {
    const std::optional<Model> r = refit(local);
    if (!r) break;
    std::vector<int> next = collect(*r);
    if (next.size() < 3) break;  // a refit that loses the support is no improvement
    refined = *r;
    const bool stable = next == local;
    local = std::move(next);
    if (stable) break;
  }
  out.refined = refined;
  double sum_sq = 0.0;
  out.inliers.clear();
  out.inliers.reserve(local.size());
  for (const int i : local) {
    const double d = dist(refined, i);
    sum_sq += d * d;
    out.inliers.push_back(to_input.empty() ? i : to_input[i]);
  }
  std::sort(out.inliers.begin(), out.inliers.end());
  out.rms_error = local.empty() ? 0.0 : std::sqrt(sum_sq / local.size());
  out.found = static_cast<int>(out.inliers.size()) >= min_inliers;
  if (!out.found) {
    std::ostringstream os;
    os << "best model has " << out.inliers.size() << " inliers, fewer than min_inliers = "
       << min_inliers;
    out.message = os.str();
  }
}

template <typename Points>
std::vector<Eigen::Vector3f> pick(const Points& points, const std::vector<int>& local) {
  std::vector<Eigen::Vector3f> out;
  out.reserve(local.size());
  for (const int i : local) out.push_back(points[i]);
  return out;
}

std::string checkCommon(const char* name, double threshold, int max_iterations,
                        double confidence, int min_inliers, int num_threads) {
  std::ostringstream os;
  if (!(std::isfinite(threshold) && threshold > 0.0)) {
    os << name << ".distance_threshold_m = " << threshold << " must be finite and > 0";
  } else if (max_iterations < 1) {
    os << name << ".max_iterations = " << max_iterations << " must be >= 1";
  } else if (!(confidence > 0.0 && confidence < 1.0)) {
    os << name << ".confidence = " << confidence << " must be within (0, 1)";
  } else if (min_inliers < 1) {
    os << name << ".min_inliers = " << min_inliers << " must be >= 1";
  } else if (num_threads < 0) {
    os << name << ".num_threads = " << num_threads << " must be >= 0";
  }
  return os.str();
}

std::string checkAngle(const char* name, const char* field, double deg, bool allow_zero) {
  std::ostringstream os;
  if (!(std::isfinite(deg) && (allow_zero ? deg >= 0.0 : deg > 0.0) && deg < 90.0)) {
    os << name << "." << field << " = " << deg << " must be within " << (allow_zero ? "[0" : "(0")
       << ", 90)";
  }
  return os.str();
}

std::string checkRadii(const char* name, double lo, double hi) {
  std::ostringstream os;
  if (!(std::isfinite(lo) && lo >= 0.0)) {
    os << name << ".min_radius_m = " << lo << " must be finite and >= 0";
  } else if (!(hi > lo) || std::isnan(hi)) {
    os << name << ".max_radius_m = " << hi << " must exceed min_radius_m = " << lo;
  }
  return os.str();
}

// ---- 2-D circles (shared by fitCircleRansac and the cylinder's inner loop) ----------------------

/// Circle RANSAC on 2-D points; if `dirs` is not empty (unit 2-D normals, zero = unknown), an
/// inlier's normal must also lie within acos(cos_tol) of the radial direction.
RansacResult<Circle2D> circleRansac(std::span<const Eigen::Vector2d> pts,
                                    std::span<const Eigen::Vector2d> dirs, double cos_tol,
                                    const CircleRansacConfig& cfg, Rng& rng, int min_support = 0) {
  RansacResult<Circle2D> out;
  const int n = static_cast<int>(pts.size());
  const double thr = cfg.distance_threshold_m;
  const double cos2_tol = cos_tol * cos_tol;
  // Squared comparisons (no square root per point): |len - r| <= thr and |n . w| >= cos * len.
  auto is_inlier = [&](const Circle2D& c, int i) {
    const Eigen::Vector2d w = pts[i] - c.center;
    const double len2 = w.squaredNorm();
    const double lo = std::max(0.0, c.radius - thr), hi = c.radius + thr;
    if (!(len2 >= lo * lo && len2 <= hi * hi)) return false;
    if (dirs.empty() || dirs[i].squaredNorm() < 0.25) return true;
    const double dw = dirs[i].dot(w);
    return len2 > 0.0 && dw * dw >= cos2_tol * len2;
  };
  EngineConfig ec{3, cfg.max_iterations, cfg.confidence, cfg.num_threads, false, min_support};
  auto solve = [&](const int* s) -> std::optional<Circle2D> {
    auto c = circleFromPoints(pts[s[0]], pts[s[1]], pts[s[2]]);
    if (!c || c->radius < cfg.min_radius_m || c->radius > cfg.max_radius_m) return std::nullopt;
    return c;
  };
  auto score = [&](const Circle2D& c, int to_beat) {
    return countInliers(n, to_beat, [&](int i) { return is_inlier(c, i); });
  };
  const auto best = runRansac<Circle2D>(n, ec, rng, nullptr, 0.0f, solve, score);
  out.iterations = best.iterations;
  if (!best.found) {
    out.message = "no valid 3-point circle sample among " + std::to_string(n) + " points";
    return out;
  }
  auto collect = [&](const Circle2D& c) {
    std::vector<int> local;
    for (int i = 0; i < n; ++i) {
      if (is_inlier(c, i)) local.push_back(i);
    }
    return local;
  };
  auto refit = [&](const std::vector<int>& local) -> std::optional<Circle2D> {
    std::vector<Eigen::Vector2d> q;
    q.reserve(local.size());
    for (const int i : local) q.push_back(pts[i]);
    auto c = fitCircleLeastSquares(q);
    if (!c || c->radius < cfg.min_radius_m || c->radius > cfg.max_radius_m) return std::nullopt;
    return c;
  };
  auto dist = [&](const Circle2D& c, int i) { return c.signedDistance(pts[i]); };
  finishResult(out, best.model, {}, cfg.min_inliers, collect, refit, dist);
  return out;
}

/// Angular bins of arcCoverageDeg(): 10 deg resolves a quarter circle into 9 bins.
constexpr int kArcBins = 36;
/// A bin counts as covered if it holds this fraction of the points: 2 % is a fifth of the
/// share of a bin of a uniformly covered half circle, yet above stray outliers in the band.
constexpr double kArcBinShare = 0.02;

/// The part of the circle [deg] that `points` (on or near it) cover, in 10 deg bins.
double arcCoverageDeg(std::span<const Eigen::Vector2d> points, const Eigen::Vector2d& center) {
  if (points.empty()) return 0.0;
  std::array<int, kArcBins> bins{};
  for (const auto& q : points) {
    const Eigen::Vector2d w = q - center;
    const double a = std::atan2(w.y(), w.x());  // (-pi, pi]
    const int b = std::clamp(static_cast<int>((a + M_PI) / (2.0 * M_PI) * kArcBins), 0, kArcBins - 1);
    ++bins[b];
  }
  const double min_count = std::max(1.0, kArcBinShare * static_cast<double>(points.size()));
  const auto covered = std::count_if(bins.begin(), bins.end(), [&](int c) { return c >= min_count; });
  return 360.0 * static_cast<double>(covered) / kArcBins;
}

}  // namespace

// ---- Configs ------------------------------------------------------------------------------------

std::string PlaneRansacConfig::validate() const {
  std::string e = checkCommon("PlaneRansacConfig", distance_threshold_m, max_iterations,
                              confidence, min_inliers, num_threads);
  if (e.empty()) e = checkAngle("PlaneRansacConfig", "normal_angle_tol_deg", normal_angle_tol_deg, true);
  return e;
}

std::string SphereRansacConfig::validate() const {
  std::string e = checkCommon("SphereRansacConfig", distance_threshold_m, max_iterations,
                              confidence, min_inliers, num_threads);
  if (e.empty()) e = checkAngle("SphereRansacConfig", "normal_angle_tol_deg", normal_angle_tol_deg, true);
  if (e.empty()) e = checkRadii("SphereRansacConfig", min_radius_m, max_radius_m);
  if (e.empty() && !(std::isfinite(sample_radius_m) && sample_radius_m >= 0.0)) {
    e = "SphereRansacConfig.sample_radius_m = " + std::to_string(sample_radius_m) +
        " must be finite and >= 0";
  }
  return e;
}

std::string CircleRansacConfig::validate() const {
  std::string e = checkCommon("CircleRansacConfig", distance_threshold_m, max_iterations,
                              confidence, min_inliers, num_threads);
  if (e.empty()) e = checkRadii("CircleRansacConfig", min_radius_m, max_radius_m);
  return e;
}

std::string GreatCircleRansacConfig::validate() const {
  std::string e = checkCommon("GreatCircleRansacConfig", 1.0, max_iterations, confidence,
                              min_inliers, num_threads);
  if (e.empty()) e = checkAngle("GreatCircleRansacConfig", "angle_tol_deg", angle_tol_deg, false);
  if (e.empty()) {
    e = checkAngle("GreatCircleRansacConfig", "min_pair_angle_deg", min_pair_angle_deg, true);
  }
  return e;
}

std::string CylinderRansacConfig::validate() const {
  std::string e = checkCommon("CylinderRansacConfig", distance_threshold_m, axis_iterations,
                              confidence, min_inliers, num_threads);
  if (e.empty()) {
    e = checkAngle("CylinderRansacConfig", "normal_angle_tol_deg", normal_angle_tol_deg, false);
  }
  if (e.empty()) {
    e = checkAngle("CylinderRansacConfig", "min_pair_angle_deg", min_pair_angle_deg, true);
  }
  if (e.empty()) e = checkRadii("CylinderRansacConfig", min_radius_m, max_radius_m);
  std::ostringstream os;
  if (!e.empty()) return e;
  if (!(std::isfinite(sample_radius_m) && sample_radius_m >= 0.0)) {
    os << "CylinderRansacConfig.sample_radius_m = " << sample_radius_m << " must be finite and >= 0";
  } else if (axis_candidates < 1) {
    os << "CylinderRansacConfig.axis_candidates = " << axis_candidates << " must be >= 1";
  } else if (circle_iterations < 1) {
    os << "CylinderRansacConfig.circle_iterations = " << circle_iterations << " must be >= 1";
  } else if (!(min_arc_deg >= 0.0 && min_arc_deg <= 360.0)) {
    os << "CylinderRansacConfig.min_arc_deg = " << min_arc_deg << " must be within [0, 360]";
  }
  return os.str();
}

std::string PlaneExtractionConfig::validate() const {
  std::string e = ransac.validate();
  if (e.empty() && split_clusters) e = clustering.validate();
  if (e.empty() && max_planes < 1) {
    e = "PlaneExtractionConfig.max_planes = " + std::to_string(max_planes) + " must be >= 1";
  }
  return e;
}

// ---- Planes -------------------------------------------------------------------------------------

RansacResult<Plane> fitPlaneRansac(const PointCloud& cloud, std::span<const int> candidates,
                                   const PlaneRansacConfig& config, Rng& rng) {
  if (const std::string e = config.validate(); !e.empty()) NUDGE_FAIL("fitPlaneRansac: ", e);
  const bool use_normals = cloud.hasNormals() && config.normal_angle_tol_deg > 0.0;
  const Gathered g = gather(cloud, candidates, use_normals, false, "fitPlaneRansac");
  const int n = static_cast<int>(g.points.size());
  const auto thr = static_cast<float>(config.distance_threshold_m);
  const auto cos_tol = static_cast<float>(std::cos(config.normal_angle_tol_deg * kDegToRad));

  RansacResult<Plane> out;
  auto is_inlier = [&](const Eigen::Vector3f& nf, float d, int i) {
    return std::abs(nf.dot(g.points[i]) + d) <= thr && normalAgrees(g.normals, i, nf, cos_tol);
  };
  auto is_near = [&](const Eigen::Vector3f& nf, float d, int i) {  // without normals
    const Eigen::Vector3f& p = g.points[i];
    return std::abs(nf.x() * p.x() + nf.y() * p.y() + nf.z() * p.z() + d) <= thr;
  };
  auto solve = [&](const int* s) {
    return planeFromPoints(g.points[s[0]].cast<double>(), g.points[s[1]].cast<double>(),
                           g.points[s[2]].cast<double>());
  };
  auto score = [&](const Plane& pl, int to_beat) {
    const Eigen::Vector3f nf = pl.normal.cast<float>();
    const auto d = static_cast<float>(pl.d);
    if (g.normals.empty()) return countInliers(n, to_beat, [&](int i) { return is_near(nf, d, i); });
    return countInliers(n, to_beat, [&](int i) { return is_inlier(nf, d, i); });
  };
  EngineConfig ec{3, config.max_iterations, config.confidence, config.num_threads, false};
  const auto best = runRansac<Plane>(n, ec, rng, nullptr, 0.0f, solve, score);
  out.iterations = best.iterations;
  if (!best.found) {
    out.message = "no non-degenerate 3-point sample among " + std::to_string(n) + " points";
    return out;
  }
  auto collect = [&](const Plane& pl) {
    const Eigen::Vector3f nf = pl.normal.cast<float>();
    const auto d = static_cast<float>(pl.d);
    std::vector<int> local;
    for (int i = 0; i < n; ++i) {
      if (is_inlier(nf, d, i)) local.push_back(i);
    }
    return local;
  };
  auto refit = [&](const std::vector<int>& local) { return fitPlaneLeastSquares(pick(g.points, local)); };
  auto dist = [&](const Plane& pl, int i) { return pl.signedDistance(g.points[i].cast<double>()); };
  finishResult(out, best.model, g.cloud_index, config.min_inliers, collect, refit, dist);
  return out;
}

RansacResult<Plane> fitPlaneRansac(const PointCloud& cloud, const PlaneRansacConfig& config,
                                   Rng& rng) {
  return fitPlaneRansac(cloud, allIndices(cloud.size()), config, rng);
}

// ---- Spheres ------------------------------------------------------------------------------------

RansacResult<Sphere> fitSphereRansac(const PointCloud& cloud, std::span<const int> candidates,
                                     const SphereRansacConfig& config, Rng& rng) {
  if (const std::string e = config.validate(); !e.empty()) NUDGE_FAIL("fitSphereRansac: ", e);
  const bool use_normals = cloud.hasNormals() && config.normal_angle_tol_deg > 0.0;
  const Gathered g = gather(cloud, candidates, use_normals, false, "fitSphereRansac");
  const int n = static_cast<int>(g.points.size());
  const double thr = config.distance_threshold_m;
  const auto cos_tol = static_cast<float>(std::cos(config.normal_angle_tol_deg * kDegToRad));

  auto in_range = [&](const Sphere& s) {
    return s.radius >= config.min_radius_m && s.radius <= config.max_radius_m;
  };
  auto is_inlier = [&](const Eigen::Vector3f& c, float r, int i) {
    const Eigen::Vector3f w = g.points[i] - c;
    const float len = w.norm();
    if (!(std::abs(len - r) <= thr)) return false;
    return len > 0.0f && normalAgrees(g.normals, i, w / len, cos_tol);
  };
  auto solve = [&](const int* s) -> std::optional<Sphere> {
    auto sp = sphereFromPoints(g.points[s[0]].cast<double>(), g.points[s[1]].cast<double>(),
                               g.points[s[2]].cast<double>(), g.points[s[3]].cast<double>());
    if (!sp || !in_range(*sp)) return std::nullopt;
    return sp;
  };
  auto score = [&](const Sphere& sp, int to_beat) {
    const Eigen::Vector3f c = sp.center.cast<float>();
    const auto r = static_cast<float>(sp.radius);
    return countInliers(n, to_beat, [&](int i) { return is_inlier(c, r, i); });
  };
  const auto tree = samplingTree(g.points, config.sample_radius_m);
  EngineConfig ec{4, config.max_iterations, config.confidence, config.num_threads, false};
  const auto best = runRansac<Sphere>(n, ec, rng, tree.get(),
                                      static_cast<float>(config.sample_radius_m), solve, score);
  RansacResult<Sphere> out;
  out.iterations = best.iterations;
  if (!best.found) {
    out.message = "no 4-point sample gave a sphere with radius in [" +
                  std::to_string(config.min_radius_m) + ", " + std::to_string(config.max_radius_m) +
                  "] m among " + std::to_string(n) + " points";
    return out;
  }
  auto collect = [&](const Sphere& sp) {
    const Eigen::Vector3f c = sp.center.cast<float>();
    const auto r = static_cast<float>(sp.radius);
    std::vector<int> local;
    for (int i = 0; i < n; ++i) {
      if (is_inlier(c, r, i)) local.push_back(i);
    }
    return local;
  };
  auto refit = [&](const std::vector<int>& local) -> std::optional<Sphere> {
    auto sp = fitSphereLeastSquares(pick(g.points, local));
    if (!sp || !in_range(*sp)) return std::nullopt;
    return sp;
  };
  auto dist = [&](const Sphere& sp, int i) { return sp.signedDistance(g.points[i].cast<double>()); };
  finishResult(out, best.model, g.cloud_index, config.min_inliers, collect, refit, dist);
  return out;
}

RansacResult<Sphere> fitSphereRansac(const PointCloud& cloud, const SphereRansacConfig& config,
                                     Rng& rng) {
  return fitSphereRansac(cloud, allIndices(cloud.size()), config, rng);
}

// ---- Circles and great circles ------------------------------------------------------------------

RansacResult<Circle2D> fitCircleRansac(std::span<const Eigen::Vector2d> points,
                                       const CircleRansacConfig& config, Rng& rng) {
  if (const std::string e = config.validate(); !e.empty()) NUDGE_FAIL("fitCircleRansac: ", e);
  for (std::size_t i = 0; i < points.size(); ++i) {
    NUDGE_CHECK(points[i].allFinite(), "fitCircleRansac: point ", i, " is not finite");
  }
  return circleRansac(points, {}, 0.0, config, rng);
}

namespace {

/// Great-circle RANSAC on gathered unit normals; keep_all exposes every sample for the top-K
/// axis candidates of the cylinder search. `tree` (optional) samples the second normal near the
/// first point.
EngineResult<GreatCircle> greatCircleEngine(const std::vector<Eigen::Vector3f>& normals,
                                            double angle_tol_deg, double min_pair_angle_deg,
                                            int max_iterations, double confidence,
                                            int num_threads, bool keep_all, Rng& rng,
                                            const KdTree3f* tree, float sample_radius) {
  const int n = static_cast<int>(normals.size());
  const auto sin_tol = static_cast<float>(std::sin(angle_tol_deg * kDegToRad));
  const double min_pair = min_pair_angle_deg * kDegToRad;
  auto solve = [&](const int* s) {
    return greatCircleFromNormals(normals[s[0]].cast<double>(), normals[s[1]].cast<double>(),
                                  min_pair);
  };
  auto score = [&](const GreatCircle& gc, int to_beat) {
    const Eigen::Vector3f a = gc.axis.cast<float>();
    return countInliers(n, to_beat, [&](int i) { return std::abs(a.dot(normals[i])) <= sin_tol; });
  };
  EngineConfig ec{2, max_iterations, confidence, num_threads, keep_all};
  return runRansac<GreatCircle>(n, ec, rng, tree, sample_radius, solve, score);
}

std::vector<int> greatCircleInliers(const std::vector<Eigen::Vector3f>& normals,
                                    const Eigen::Vector3d& axis, float sin_tol) {
  const Eigen::Vector3f a = axis.cast<float>();
  std::vector<int> local;
  for (int i = 0; i < static_cast<int>(normals.size()); ++i) {
    if (std::abs(a.dot(normals[i])) <= sin_tol) local.push_back(i);
  }
  return local;
}

}  // namespace

RansacResult<GreatCircle> fitGreatCircleRansac(std::span<const Eigen::Vector3f> normals,
                                               const GreatCircleRansacConfig& config, Rng& rng) {
  if (const std::string e = config.validate(); !e.empty()) NUDGE_FAIL("fitGreatCircleRansac: ", e);
  // Keep the known unit normals (zero = unknown), normalized.
  std::vector<int> to_input;
  std::vector<Eigen::Vector3f> unit;
  for (int i = 0; i < static_cast<int>(normals.size()); ++i) {
    const float len = normals[i].norm();
    if (!(len > 0.5f) || !std::isfinite(len)) continue;
    to_input.push_back(i);
    unit.push_back(normals[i] / len);
  }
  RansacResult<GreatCircle> out;
  const auto best = greatCircleEngine(unit, config.angle_tol_deg, config.min_pair_angle_deg,
                                      config.max_iterations, config.confidence,
                                      config.num_threads, false, rng, nullptr, 0.0f);
  out.iterations = best.iterations;
  if (!best.found) {
    out.message = "no pair of non-parallel normals among " + std::to_string(unit.size());
    return out;
  }
  const auto sin_tol = static_cast<float>(std::sin(config.angle_tol_deg * kDegToRad));
  auto collect = [&](const GreatCircle& gc) { return greatCircleInliers(unit, gc.axis, sin_tol); };
  auto refit = [&](const std::vector<int>& local) { return fitGreatCircleLeastSquares(pick(unit, local)); };
  auto dist = [&](const GreatCircle& gc, int i) { return gc.distance(unit[i].cast<double>()); };
  finishResult(out, best.model, to_input, config.min_inliers, collect, refit, dist);
  return out;
}

// ---- Cylinders ----------------------------------------------------------------------------------

RansacResult<Cylinder> fitCylinderRansac(const PointCloud& cloud, std::span<const int> candidates,
                                         const CylinderRansacConfig& config, Rng& rng) {
  if (const std::string e = config.validate(); !e.empty()) NUDGE_FAIL("fitCylinderRansac: ", e);
  NUDGE_CHECK(cloud.hasNormals(), "fitCylinderRansac: the cloud has no normals; the axis search "
              "needs the Gaussian image (estimateOrganizedNormals or estimateKnnNormals)");
  Gathered g = gather(cloud, candidates, true, true, "fitCylinderRansac");
  for (auto& nrm : g.normals) nrm.normalize();
  const int n = static_cast<int>(g.points.size());
  RansacResult<Cylinder> out;
  if (n < std::max(3, config.min_inliers)) {
    out.message = std::to_string(n) + " candidates with normals, fewer than min_inliers = " +
                  std::to_string(config.min_inliers);
    return out;
  }
  const double tol_rad = config.normal_angle_tol_deg * kDegToRad;
  const auto sin_tol = static_cast<float>(std::sin(tol_rad));
  const auto cos_tol = static_cast<float>(std::cos(tol_rad));

  // Outer loop: great circles of the Gaussian image, every sample kept for the top-K choice.
  const auto tree = samplingTree(g.points, config.sample_radius_m);
  const auto gc = greatCircleEngine(g.normals, config.normal_angle_tol_deg,
                                    config.min_pair_angle_deg, config.axis_iterations,
                                    config.confidence, config.num_threads, true, rng, tree.get(),
                                    static_cast<float>(config.sample_radius_m));
  out.iterations = gc.iterations;
  std::vector<int> order;
  for (int s = 0; s < static_cast<int>(gc.all_scores.size()); ++s) {
    if (gc.all_models[s]) order.push_back(s);
  }
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return gc.all_scores[a] > gc.all_scores[b]; });
  std::vector<Eigen::Vector3d> axes;
  for (const int s : order) {
    if (static_cast<int>(axes.size()) >= config.axis_candidates) break;
    const Eigen::Vector3d a = gc.all_models[s]->axis;
    const bool distinct = std::all_of(axes.begin(), axes.end(), [&](const Eigen::Vector3d& b) {
      return std::abs(a.dot(b)) < std::cos(tol_rad);
    });
    if (distinct) axes.push_back(a);
  }

  // Inner loop per axis candidate: least-squares great circle, then circle RANSAC on the
  // great-circle inliers projected along the axis (§3.1.2).
  CircleRansacConfig cc;
  cc.distance_threshold_m = config.distance_threshold_m;
  cc.min_radius_m = config.min_radius_m;
  cc.max_radius_m = config.max_radius_m;
  cc.max_iterations = config.circle_iterations;
  cc.confidence = config.confidence;
  cc.min_inliers = 3;
  cc.num_threads = config.num_threads;
  int best_support = -1;
  Cylinder best_model;
  std::vector<int> best_local;
  for (Eigen::Vector3d axis : axes) {
    std::vector<int> on_circle = greatCircleInliers(g.normals, axis, sin_tol);
    if (auto ls = fitGreatCircleLeastSquares(pick(g.normals, on_circle))) {
      axis = ls->axis;
      on_circle = greatCircleInliers(g.normals, axis, sin_tol);
    }
    // A candidate with fewer great-circle inliers than the best circle so far cannot win.
    if (static_cast<int>(on_circle.size()) < std::max({3, config.min_inliers, best_support + 1})) {
      continue;
    }
    const Eigen::Vector3d u = axis.unitOrthogonal();
    const Eigen::Vector3d v = axis.cross(u);
    // Points projected along the axis, with their normals projected likewise (unit 2-D
    // normals; the great-circle test keeps them within normal_angle_tol_deg of the plane).
    std::vector<int> active = on_circle;  // indices into g of the points still in play
    for (int attempt = 0; attempt < kCircleAttempts &&
                          static_cast<int>(active.size()) > std::max(best_support, config.min_inliers - 1);
         ++attempt) {
      std::vector<Eigen::Vector2d> q, d;
      q.reserve(active.size());
      d.reserve(active.size());
      for (const int i : active) {
        const Eigen::Vector3d p = g.points[i].cast<double>();
        const Eigen::Vector3d nrm = g.normals[i].cast<double>();
        q.emplace_back(p.dot(u), p.dot(v));
        d.emplace_back(Eigen::Vector2d(nrm.dot(u), nrm.dot(v)).normalized());
      }
      // Only a circle with more inliers than the best cylinder so far is of interest.
      const RansacResult<Circle2D> circle = circleRansac(q, d, cos_tol, cc, rng, best_support);
      if (circle.inliers.empty()) break;
      std::vector<Eigen::Vector2d> on_arc;
      for (const int k : circle.inliers) on_arc.push_back(q[k]);
      if (arcCoverageDeg(on_arc, circle.refined.center) < config.min_arc_deg) {
        // A short arc: typically a plane touching the circle. Drop it and look again.
        std::vector<char> drop(active.size(), 0);
        for (const int k : circle.inliers) drop[k] = 1;
        std::vector<int> kept;
        for (std::size_t k = 0; k < active.size(); ++k) {
          if (!drop[k]) kept.push_back(active[k]);
        }
        active = std::move(kept);
        continue;
      }
      const int support = static_cast<int>(circle.inliers.size());
      if (support > best_support) {
        best_support = support;
        best_model.axis = axis;
        best_model.point = circle.refined.center.x() * u + circle.refined.center.y() * v;
        best_model.radius = circle.refined.radius;
        best_local.clear();
        for (const int k : circle.inliers) best_local.push_back(active[k]);
      }
      break;
    }
  }
  if (best_support < 0) {
    out.message = "no great circle of the normals held min_inliers = " +
                  std::to_string(config.min_inliers) +
                  " normals with a circle in the radius range covering min_arc_deg = " +
                  std::to_string(config.min_arc_deg);
    return out;
  }

  // Refine on the circle's inliers, then collect inliers among all candidates.
  Cylinder start = best_model;
  if (auto ls = fitCylinderLeastSquares(pick(g.points, best_local), best_model)) {
    if (ls->radius >= config.min_radius_m && ls->radius <= config.max_radius_m) start = *ls;
  }
  const auto thr = config.distance_threshold_m;
  auto collect = [&](const Cylinder& cyl) {
    std::vector<int> local;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d p = g.points[i].cast<double>();
      if (!(std::abs(cyl.signedDistance(p)) <= thr)) continue;
      const Eigen::Vector3f e = cyl.radialDirection(p).cast<float>();
      if (std::abs(e.dot(g.normals[i])) >= cos_tol) local.push_back(i);
    }
    return local;
  };
  auto refit = [&](const std::vector<int>& local) -> std::optional<Cylinder> {
    auto cyl = fitCylinderLeastSquares(pick(g.points, local), start);
    if (!cyl || cyl->radius < config.min_radius_m || cyl->radius > config.max_radius_m) {
      return std::nullopt;
    }
    return cyl;
  };
  auto dist = [&](const Cylinder& cyl, int i) { return cyl.signedDistance(g.points[i].cast<double>()); };
  finishResult(out, start, g.cloud_index, config.min_inliers, collect, refit, dist);
  out.model = best_model;  // the minimal-sample model (the refit started from `start`)
  out.num_sample_inliers = static_cast<int>(collect(best_model).size());
  if (out.found) {  // the refit may have slid onto a plane: check the arc again
    const Eigen::Vector3d u = out.refined.axis.unitOrthogonal();
    const Eigen::Vector3d v = out.refined.axis.cross(u);
    std::vector<Eigen::Vector2d> on_arc;
    for (const int i : collect(out.refined)) {
      const Eigen::Vector3d p = g.points[i].cast<double>();
      on_arc.emplace_back(p.dot(u), p.dot(v));
    }
    const Eigen::Vector2d c(out.refined.point.dot(u), out.refined.point.dot(v));
    const double arc = arcCoverageDeg(on_arc, c);
    if (arc < config.min_arc_deg) {
      out.found = false;
      out.message = "the refined cylinder's inliers cover " + std::to_string(arc) +
                    " deg of its circumference, less than min_arc_deg = " +
                    std::to_string(config.min_arc_deg);
    }
  }
  return out;
}

RansacResult<Cylinder> fitCylinderRansac(const PointCloud& cloud,
                                         const CylinderRansacConfig& config, Rng& rng) {
  return fitCylinderRansac(cloud, allIndices(cloud.size()), config, rng);
}

// ---- Plane extraction ---------------------------------------------------------------------------

namespace {

template <typename Cluster>
PlaneExtractionResult extractPlanesImpl(const PointCloud& cloud,
                                        const PlaneExtractionConfig& config, Rng& rng,
                                        Cluster&& cluster) {
  if (const std::string e = config.validate(); !e.empty()) NUDGE_FAIL("extractPlanes: ", e);
  PlaneExtractionResult out;
  std::vector<int> remaining = allIndices(cloud.size());
  std::vector<char> taken(cloud.size(), 0);
  while (static_cast<int>(out.planes.size()) < config.max_planes &&
         static_cast<int>(remaining.size()) >= config.ransac.min_inliers) {
    RansacResult<Plane> fit = fitPlaneRansac(cloud, remaining, config.ransac, rng);
    if (!fit.found) break;  // no plane with the minimal support is left (§3.1.2)
    ExtractedPlane plane;
    plane.plane = fit.refined;
    plane.rms_error_m = fit.rms_error;
    plane.inliers = std::move(fit.inliers);
    for (const int i : plane.inliers) taken[i] = 1;
    if (config.split_clusters) plane.clusters = cluster(plane.inliers);
    out.planes.push_back(std::move(plane));
    std::erase_if(remaining, [&](int i) { return taken[i] != 0; });
  }
  out.remaining = std::move(remaining);
  return out;
}

}  // namespace

PlaneExtractionResult extractPlanes(const PointCloud& cloud, const PlaneExtractionConfig& config,
                                    Rng& rng) {
  return extractPlanesImpl(cloud, config, rng, [&](const std::vector<int>& inliers) {
    return euclideanClusters(cloud, inliers, config.clustering);
  });
}

PlaneExtractionResult extractPlanes(const OrganizedCloud& cloud,
                                    const PlaneExtractionConfig& config, Rng& rng) {
  return extractPlanesImpl(cloud.cloud, config, rng, [&](const std::vector<int>& inliers) {
    return euclideanClustersOrganized(cloud, inliers, config.clustering);
  });
}

}  // namespace nudge
