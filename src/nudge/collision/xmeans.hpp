#pragma once
// X-means clustering (Pelleg & Moore, "X-means: Extending K-means with Efficient Estimation of the
// Number of Clusters", ICML 2000): k-means whose number of clusters k is chosen between k_min and
// k_max by the Bayesian information criterion. Thesis §5.1.3 clusters the optical flow vectors of
// the camera image with it ("a variant of k-means that automatically determines an appropriate
// number of clusters given a parameter that balances the number of clusters and their intraclass
// variance"); that parameter is XMeansConfig::bic_penalty_scale here.
//
// The algorithm, after the paper (§3 "Improve-Params" / "Improve-Structure"):
//  1. k_min centroids by k-means++ (Arthur & Vassilvitskii 2007), then Lloyd's k-means.
//  2. Improve-Structure: every cluster, on its own points only, is split into two children by a
//     local 2-means; the split is kept where the BIC of the two-cluster model of those points
//     beats the BIC of the one-cluster model (the paper's local test). When more splits pass than
//     k_max allows, those with the largest BIC gain are taken.
//  3. Improve-Params: a global k-means over all points from the new centroids.
//  4. Repeat 2-3 until no split passes (after `lookahead_rounds` forced splits, see below) or k
//     reaches k_max; return the model with the best global BIC among those visited (the paper:
//     "report the best scoring model found during the search").
//
// BIC under the identical spherical Gaussian model (paper §2, eqs. 2-4): R points in M dimensions,
// K clusters of sizes R_n, SSE the sum of squared distances to the assigned centroids,
//   sigma^2 = SSE / (M (R - K))            (pooled variance per dimension; the paper prints it
//                                            without the 1/M, which makes the likelihood of M > 1
//                                            dimensions inconsistent, a known erratum)
//   log L   = sum_n R_n log(R_n / R) - R M / 2 log(2 pi sigma^2) - SSE / (2 sigma^2)
//   p       = K (M + 1)                     (K - 1 mixing weights, K M coordinates, 1 variance)
//   BIC     = log L - bic_penalty_scale * p / 2 * log R.
//
// Where nudge departs from the paper (each choice says why):
// - The paper places the two children at the parent's centroid plus and minus a random vector.
//   nudge runs the local 2-means from several deterministic starts and tests the one with the
//   best local BIC: the parent's principal axis at +-sqrt(2 / pi) sigma_max (where 2-means
//   converges on a Gaussian along that axis, as G-means, Hamerly & Elkan 2003, does), which is
//   where a split of a large cluster gains most; and the centroid with the point farthest from
//   it, which lets a small, distant group (a small moving object among thousands of background
//   flow vectors) split off — 2-means from the principal axis converges to halving the large
//   group instead. `split_restarts` more starts draw the second child by D^2 sampling
//   (k-means++, Arthur & Vassilvitskii 2007) from the seeded generator.
// - A cluster that Lloyd's iterations leave empty is reseeded at the point farthest from its
//   centroid, so k stays what the structure search chose.
// - Lookahead: when no local test passes, up to `lookahead_rounds` rounds split the cluster with
//   the least bad local BIC anyway; the global BIC then decides (see the field).
// - The variance has a floor (`min_variance`): identical points would give log(0).

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace nudge::collision {

/// Options of xmeans(). Distances are in the units of the points given; nothing is rescaled here
/// (the caller chooses the feature scaling, which is what the spherical model compares).
struct XMeansConfig {
  /// Fewest clusters: the search starts at k_min. 1 lets a scene that moves as a whole (pure
  /// ego-motion, §5.1.3) be one cluster.
  int k_min = 1;
  /// Most clusters. 16 leaves room for a background split into several parts (depth-dependent
  /// flow, §5.1.3) plus hand, object and flow outliers, at a cost that stays linear in k.
  int k_max = 16;
  /// Lloyd iterations per k-means run (global and local). They stop earlier when no label
  /// changes; 30 is several times what well separated clusters need (~5-10).
  int max_kmeans_iterations = 30;
  /// Extra starts of each local 2-means besides the principal axis and the farthest point,
  /// seeded by D^2 sampling (see the header comment). 2: a far group is drawn with probability
  /// ~ its share of the squared distances, so two draws catch most groups that the farthest
  /// point misses (one outlier farther out than the group), at twice the cost.
  int split_restarts = 2;
  /// Multiplies the BIC's parameter penalty p / 2 log R: the thesis's "parameter that balances
  /// the number of clusters and their intraclass variance". 1 is the plain BIC of the paper;
  /// larger values give fewer clusters.
  double bic_penalty_scale = 1.0;
  /// Floor of the pooled per-dimension variance [squared point units], so that clusters of
  /// identical points have a finite likelihood. 1e-12 is far below any meaningful spread of
  /// features of order 1, yet keeps log(sigma^2) finite.
  double min_variance = 1e-12;
  /// A split is only tested if both children get at least this many points: a child of 1 point
  /// has no variance to estimate. 2 is the least that makes the model meaningful.
  int min_child_size = 2;
  /// When no cluster passes the local test, the search still splits the cluster with the least
  /// bad local BIC and goes on, up to this many rounds in a row without a better global BIC.
  /// Under the identical-variance model a region holding several blobs can fail the local test
  /// (its two-cluster model still pools the variance of a many-blob child) although splitting
  /// further pays; 2 rounds of lookahead recover that at the cost of two extra k-means runs
  /// when the data really is one cluster. 0 is the paper's stop.
  int lookahead_rounds = 2;
  /// Seed of the k-means++ and restart draws (nudge::Rng, the same stream on every platform).
  std::uint64_t seed = 1;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// Outcome of xmeans(): the model with the best global BIC found during the search.
struct XMeansResult {
  int k = 0;                  ///< number of clusters, in [k_min, k_max]
  Eigen::MatrixXd centroids;  ///< M x k, one centroid per column
  std::vector<int> labels;    ///< cluster of each point, in [0, k)
  std::vector<int> sizes;     ///< points per cluster (k entries)
  double bic = 0.0;           ///< BIC of the returned model (see the header comment)
  double variance = 0.0;      ///< pooled per-dimension variance sigma^2 of the returned model
  int structure_rounds = 0;   ///< Improve-Structure rounds run
  int kmeans_iterations = 0;  ///< Lloyd iterations of all global k-means runs
};

/// Clusters the columns of `points` (M x N, one M-dimensional point per column) by X-means.
/// Deterministic for a given seed. Throws nudge::Error for an invalid config, M = 0, fewer points
/// than k_min, or a non-finite coordinate.
XMeansResult xmeans(const Eigen::MatrixXd& points, const XMeansConfig& config = {});

/// BIC (see the header comment) of the hard partition `labels` of the columns of `points` with
/// the given centroids (M x K): the score xmeans() maximises. `labels` must hold one label in
/// [0, K) per point; throws nudge::Error otherwise. Clusters without points contribute no
/// mixing term but still count in p.
double xmeansBic(const Eigen::MatrixXd& points, const std::vector<int>& labels,
                 const Eigen::MatrixXd& centroids, double bic_penalty_scale = 1.0,
                 double min_variance = 1e-12);

}  // namespace nudge::collision
