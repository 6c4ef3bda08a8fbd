#include "nudge/collision/xmeans.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/core/rng.hpp"

namespace nudge::collision {
namespace {

/// Squared Euclidean distance of two M-vectors stored contiguously.
inline double squaredDistance(const double* a, const double* b, int m) {
  double s = 0.0;
  for (int d = 0; d < m; ++d) {
    const double t = a[d] - b[d];
    s += t * t;
  }
  return s;
}

/// BIC of a partition from its statistics (header comment of xmeans.hpp): `num_points` R points
/// in `dims` M dimensions, cluster sizes R_n, total squared distance `sse`.
double bicFromStats(int num_points, int dims, const std::vector<int>& sizes, double sse,
                    double penalty_scale, double min_variance) {
  const int k = static_cast<int>(sizes.size());
  const double r = num_points;
  double variance = num_points > k ? sse / (dims * (r - k)) : 0.0;
  variance = std::max(variance, min_variance);
  double log_likelihood = 0.0;
  for (int n : sizes) {
    if (n > 0) log_likelihood += n * std::log(n / r);
  }
  log_likelihood -= 0.5 * r * dims * std::log(2.0 * std::numbers::pi * variance);
  log_likelihood -= sse / (2.0 * variance);
  const double num_params = static_cast<double>(k) * (dims + 1);
  return log_likelihood - penalty_scale * 0.5 * num_params * std::log(r);
}

/// Lloyd's k-means on the columns of `x` from the centroids `c` (updated in place), `labels`
/// resized and filled; kDims is the dimension when known at compile time (-1: x.rows()). Stops
/// when at most n / 1000 labels changed in an assignment step (exact convergence below 1000
/// points; above, the last few flips move the centroids by < 0.1 % of a cluster's spread and do
/// not change the BIC comparison, while 2-means on a Gaussian takes many rounds to settle them).
/// Empty clusters are reseeded at the point farthest from its centroid. Returns the iterations.
template <int kDims>
int lloydImpl(const Eigen::MatrixXd& x, Eigen::MatrixXd& c, std::vector<int>& labels,
              int max_iterations) {
  const int m = kDims > 0 ? kDims : static_cast<int>(x.rows());
  const int n = static_cast<int>(x.cols());
  const int k = static_cast<int>(c.cols());
  const int tolerance = n / 1000;
  const double* xd = x.data();
  labels.assign(n, -1);
  std::vector<int> counts(k);
  std::vector<double> sums(static_cast<size_t>(k) * m);
  auto point = [&](int i) { return xd + static_cast<std::ptrdiff_t>(i) * m; };
  int it = 0;
  for (; it < max_iterations; ++it) {
    // Assignment step: nearest centroid, ties to the lowest index.
    int changed = 0;
    const double* cd = c.data();
    for (int i = 0; i < n; ++i) {
      const double* p = point(i);
      int best = 0;
      double best_d = squaredDistance(p, cd, m);
      for (int j = 1; j < k; ++j) {
        const double d = squaredDistance(p, cd + static_cast<std::ptrdiff_t>(j) * m, m);
        if (d < best_d) {
          best_d = d;
          best = j;
        }
      }
      if (labels[i] != best) {
        labels[i] = best;
        ++changed;
      }
    }
    if (it > 0 && changed <= tolerance) break;
    // Update step: centroids become the means of their points.
    std::fill(sums.begin(), sums.end(), 0.0);
    std::fill(counts.begin(), counts.end(), 0);
    for (int i = 0; i < n; ++i) {
      double* sp = sums.data() + static_cast<std::ptrdiff_t>(labels[i]) * m;
      const double* p = point(i);
      for (int d = 0; d < m; ++d) sp[d] += p[d];
      ++counts[labels[i]];
    }
    double* cw = c.data();
    for (int j = 0; j < k; ++j) {
      if (counts[j] == 0) continue;
      for (int d = 0; d < m; ++d) cw[j * m + d] = sums[static_cast<size_t>(j) * m + d] / counts[j];
    }
    // Reseed empty clusters at the point farthest from its centroid (in a cluster of > 1 point).
    for (int j = 0; j < k; ++j) {
      if (counts[j] > 0) continue;
      int far = -1;
      double far_d = -1.0;
      for (int i = 0; i < n; ++i) {
        if (counts[labels[i]] < 2) continue;
        const double d =
            squaredDistance(point(i), cw + static_cast<std::ptrdiff_t>(labels[i]) * m, m);
        if (d > far_d) {
          far_d = d;
          far = i;
        }
      }
      if (far < 0 || far_d <= 0.0) continue;  // all points coincide with their centroids
      const int from = labels[far];
      const double* p = point(far);
      --counts[from];
      for (int d = 0; d < m; ++d) {
        sums[static_cast<size_t>(from) * m + d] -= p[d];
        cw[from * m + d] = sums[static_cast<size_t>(from) * m + d] / counts[from];
        sums[static_cast<size_t>(j) * m + d] = p[d];
        cw[j * m + d] = p[d];
      }
      counts[j] = 1;
      labels[far] = j;
    }
  }
  return it;
}

int lloyd(const Eigen::MatrixXd& x, Eigen::MatrixXd& c, std::vector<int>& labels,
          int max_iterations) {
  switch (x.rows()) {  // the dimensions nudge clusters in: unrolled distance loops
    case 2:
      return lloydImpl<2>(x, c, labels, max_iterations);
    case 4:
      return lloydImpl<4>(x, c, labels, max_iterations);
    default:
      return lloydImpl<-1>(x, c, labels, max_iterations);
  }
}

/// Sum of squared distances of the columns of `x` to their assigned centroids, and sizes.
double sseOf(const Eigen::MatrixXd& x, const Eigen::MatrixXd& c, const std::vector<int>& labels,
             std::vector<int>* sizes) {
  const int m = static_cast<int>(x.rows());
  if (sizes != nullptr) sizes->assign(c.cols(), 0);
  double sse = 0.0;
  for (int i = 0; i < static_cast<int>(x.cols()); ++i) {
    sse += squaredDistance(x.data() + static_cast<std::ptrdiff_t>(i) * m,
                           c.data() + static_cast<std::ptrdiff_t>(labels[i]) * m, m);
    if (sizes != nullptr) ++(*sizes)[labels[i]];
  }
  return sse;
}

/// Index drawn with probability proportional to weights[i] (total > 0).
int drawWeighted(const std::vector<double>& weights, double total, Rng& rng) {
  double target = rng.uniform() * total;
  for (int i = 0; i < static_cast<int>(weights.size()); ++i) {
    target -= weights[i];
    if (target < 0.0) return i;
  }
  // Rounding left target >= 0: the last point with positive weight.
  for (int i = static_cast<int>(weights.size()) - 1; i >= 0; --i) {
    if (weights[i] > 0.0) return i;
  }
  return 0;
}

/// k-means++ seeds (Arthur & Vassilvitskii 2007): the first point uniformly, every next one with
/// probability proportional to its squared distance to the nearest seed so far. When all
/// remaining points coincide with seeds, the lowest unused indices are taken.
Eigen::MatrixXd kmeansPlusPlus(const Eigen::MatrixXd& x, int k, Rng& rng) {
  const int n = static_cast<int>(x.cols());
  Eigen::MatrixXd c(x.rows(), k);
  std::vector<char> used(n, 0);
  int first = static_cast<int>(rng.index(static_cast<std::uint64_t>(n)));
  c.col(0) = x.col(first);
  used[first] = 1;
  std::vector<double> d2(n);
  for (int i = 0; i < n; ++i) d2[i] = (x.col(i) - c.col(0)).squaredNorm();
  for (int j = 1; j < k; ++j) {
    double total = 0.0;
    for (double d : d2) total += d;
    int pick = -1;
    if (total > 0.0) {
      pick = drawWeighted(d2, total, rng);
    } else {
      for (int i = 0; i < n && pick < 0; ++i) {
        if (!used[i]) pick = i;
      }
    }
    if (pick < 0) pick = j;  // unreachable: k <= n leaves an unused point
    used[static_cast<size_t>(pick)] = 1;
    c.col(j) = x.col(pick);
    for (int i = 0; i < n; ++i) d2[i] = std::min(d2[i], (x.col(i) - c.col(j)).squaredNorm());
  }
  return c;
}

/// Best split of one cluster's points `p` (M x R) into two children by local 2-means.
struct Split {
  bool valid = false;  ///< two children of at least min_child_size points were found
  double gain = 0.0;   ///< BIC(children) - BIC(parent) on the cluster's points
  Eigen::VectorXd child0, child1;
};

Split bestSplit(const Eigen::MatrixXd& p, const XMeansConfig& config, Rng& rng) {
  Split out;
  const int m = static_cast<int>(p.rows());
  const int r = static_cast<int>(p.cols());
  if (r < 2 * config.min_child_size) return out;
  const Eigen::VectorXd mean = p.rowwise().mean();
  const Eigen::MatrixXd centered = p.colwise() - mean;
  const double parent_sse = centered.squaredNorm();
  if (!(parent_sse > 0.0)) return out;  // identical points: nothing to split
  const double parent_bic =
      bicFromStats(r, m, {r}, parent_sse, config.bic_penalty_scale, config.min_variance);

  // Starts: the principal axis at +-sqrt(2 / pi) sigma (2-means on a Gaussian along that axis
  // converges there); the centroid and the point farthest from it (a small distant group holds
  // the farthest points); then D^2 draws from the centroid.
  std::vector<Eigen::MatrixXd> starts;
  {
    const Eigen::MatrixXd cov = centered * centered.transpose() / r;
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
    const double lambda = eig.eigenvalues()(m - 1);
    if (lambda > 0.0) {
      const Eigen::VectorXd offset =
          std::sqrt(2.0 * lambda / std::numbers::pi) * eig.eigenvectors().col(m - 1);
      Eigen::MatrixXd s(m, 2);
      s.col(0) = mean + offset;
      s.col(1) = mean - offset;
      starts.push_back(std::move(s));
    }
  }
  std::vector<double> d2(r);
  int farthest = 0;
  for (int i = 0; i < r; ++i) {
    d2[i] = centered.col(i).squaredNorm();
    if (d2[i] > d2[farthest]) farthest = i;
  }
  {
    Eigen::MatrixXd s(m, 2);
    s.col(0) = mean;
    s.col(1) = p.col(farthest);
    starts.push_back(std::move(s));
  }
  if (config.split_restarts > 0) {
    for (int t = 0; t < config.split_restarts; ++t) {
      Eigen::MatrixXd s(m, 2);
      s.col(0) = mean;
      s.col(1) = p.col(drawWeighted(d2, parent_sse, rng));
      starts.push_back(std::move(s));
    }
  }

  double best_bic = -std::numeric_limits<double>::infinity();
  std::vector<int> labels, sizes;
  for (Eigen::MatrixXd& c : starts) {
    lloyd(p, c, labels, config.max_kmeans_iterations);
    const double sse = sseOf(p, c, labels, &sizes);
    if (std::min(sizes[0], sizes[1]) < config.min_child_size) continue;
    const double bic =
        bicFromStats(r, m, sizes, sse, config.bic_penalty_scale, config.min_variance);
    if (bic > best_bic) {
      best_bic = bic;
      out.child0 = c.col(0);
      out.child1 = c.col(1);
    }
  }
  if (std::isfinite(best_bic)) {
    out.valid = true;
    out.gain = best_bic - parent_bic;
  }
  return out;
}

}  // namespace

std::string XMeansConfig::validate() const {
  std::ostringstream os;
  auto bad = [&](const char* field, double value, const char* constraint) {
    if (os.tellp() == 0)
      os << "XMeansConfig." << field << " = " << value << " must be " << constraint;
  };
  if (k_min < 1) bad("k_min", k_min, ">= 1");
  if (k_max < k_min) bad("k_max", k_max, ">= k_min");
  if (max_kmeans_iterations < 1) bad("max_kmeans_iterations", max_kmeans_iterations, ">= 1");
  if (split_restarts < 0) bad("split_restarts", split_restarts, ">= 0");
  if (!(bic_penalty_scale > 0.0 && std::isfinite(bic_penalty_scale)))
    bad("bic_penalty_scale", bic_penalty_scale, "finite and > 0");
  if (!(min_variance > 0.0 && std::isfinite(min_variance)))
    bad("min_variance", min_variance, "finite and > 0");
  if (min_child_size < 1) bad("min_child_size", min_child_size, ">= 1");
  if (lookahead_rounds < 0) bad("lookahead_rounds", lookahead_rounds, ">= 0");
  return os.str();
}

double xmeansBic(const Eigen::MatrixXd& points, const std::vector<int>& labels,
                 const Eigen::MatrixXd& centroids, double bic_penalty_scale, double min_variance) {
  NUDGE_CHECK(static_cast<Eigen::Index>(labels.size()) == points.cols(),
              "xmeansBic: ", labels.size(), " labels for ", points.cols(), " points");
  NUDGE_CHECK(centroids.rows() == points.rows() && centroids.cols() > 0,
              "xmeansBic: centroids are ", centroids.rows(), "x", centroids.cols(), ", expected ",
              points.rows(), " rows and >= 1 column");
  NUDGE_CHECK(points.cols() > 0, "xmeansBic: no points");
  for (int l : labels) {
    NUDGE_CHECK(l >= 0 && l < centroids.cols(), "xmeansBic: label ", l, " outside [0, ",
                centroids.cols(), ")");
  }
  std::vector<int> sizes;
  const double sse = sseOf(points, centroids, labels, &sizes);
  return bicFromStats(static_cast<int>(points.cols()), static_cast<int>(points.rows()), sizes, sse,
                      bic_penalty_scale, min_variance);
}

XMeansResult xmeans(const Eigen::MatrixXd& points, const XMeansConfig& config) {
  if (const std::string error = config.validate(); !error.empty()) throw Error(error);
  const int m = static_cast<int>(points.rows());
  const int n = static_cast<int>(points.cols());
  NUDGE_CHECK(m > 0, "xmeans: points have 0 dimensions");
  NUDGE_CHECK(n >= config.k_min, "xmeans: ", n, " points, fewer than k_min = ", config.k_min);
  NUDGE_CHECK(points.allFinite(), "xmeans: a point has a non-finite coordinate");

  Rng rng(config.seed);
  XMeansResult result;
  auto score = [&](const Eigen::MatrixXd& c, const std::vector<int>& labels,
                   std::vector<int>* sizes) {
    const double sse = sseOf(points, c, labels, sizes);
    return bicFromStats(n, m, *sizes, sse, config.bic_penalty_scale, config.min_variance);
  };

  // 1. k_min centroids by k-means++, then global k-means (Improve-Params).
  Eigen::MatrixXd c = kmeansPlusPlus(points, config.k_min, rng);
  std::vector<int> labels;
  result.kmeans_iterations += lloyd(points, c, labels, config.max_kmeans_iterations);
  std::vector<int> sizes;
  double bic = score(c, labels, &sizes);
  result.k = config.k_min;
  result.centroids = c;
  result.labels = labels;
  result.sizes = sizes;
  result.bic = bic;

  int k = config.k_min;
  int forced = 0;  // lookahead rounds since the best model last improved
  std::vector<int> members;
  while (k < config.k_max) {
    ++result.structure_rounds;
    // 2. Improve-Structure: the local BIC test of each cluster's best split.
    struct Candidate {
      int parent;
      Split split;
    };
    std::vector<Candidate> candidates;
    for (int j = 0; j < k; ++j) {
      members.clear();
      for (int i = 0; i < n; ++i) {
        if (labels[i] == j) members.push_back(i);
      }
      Eigen::MatrixXd p(m, static_cast<Eigen::Index>(members.size()));
      for (int t = 0; t < static_cast<int>(members.size()); ++t) p.col(t) = points.col(members[t]);
      Split s = bestSplit(p, config, rng);
      if (s.valid) candidates.push_back({j, std::move(s)});
    }
    if (candidates.empty()) break;
    std::stable_sort(
        candidates.begin(), candidates.end(),
        [](const Candidate& a, const Candidate& b) { return a.split.gain > b.split.gain; });
    int passing = 0;
    while (passing < static_cast<int>(candidates.size()) && candidates[passing].split.gain > 0.0)
      ++passing;
    if (passing == 0) {
      // No local test passed: look ahead by the least bad split, up to lookahead_rounds times.
      if (forced >= config.lookahead_rounds) break;
      ++forced;
      passing = 1;
    }
    const int take = std::min(passing, config.k_max - k);
    Eigen::MatrixXd grown(m, k + take);
    grown.leftCols(k) = c;
    for (int t = 0; t < take; ++t) {
      grown.col(candidates[t].parent) = candidates[t].split.child0;
      grown.col(k + t) = candidates[t].split.child1;
    }
    k += take;
    c = std::move(grown);
    // 3. Improve-Params: global k-means from the grown centroid set.
    result.kmeans_iterations += lloyd(points, c, labels, config.max_kmeans_iterations);
    bic = score(c, labels, &sizes);
    // 4. Keep the best-scoring model visited.
    if (bic > result.bic) {
      forced = 0;
      result.k = k;
      result.centroids = c;
      result.labels = labels;
      result.sizes = sizes;
      result.bic = bic;
    }
  }
  const double sse = sseOf(points, result.centroids, result.labels, nullptr);
  result.variance = std::max(n > result.k ? sse / (m * static_cast<double>(n - result.k)) : 0.0,
                             config.min_variance);
  return result;
}

}  // namespace nudge::collision
