// Tests of X-means (Pelleg & Moore 2000), the clustering of thesis §5.1.3: well separated
// Gaussian blobs with known centres in 2-D and 4-D, a small distant group among many points, the
// k_min / k_max bounds, the BIC against its closed form, determinism and bad input.

#include "nudge/collision/xmeans.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <set>

#include "nudge/core/check.hpp"
#include "nudge/core/rng.hpp"

namespace nudge::collision {
namespace {

/// `per_blob` points around each column of `centres` with standard deviation `sigma` per
/// dimension; `truth` receives the blob of each point.
Eigen::MatrixXd blobs(const Eigen::MatrixXd& centres, int per_blob, double sigma, Rng& rng,
                      std::vector<int>* truth) {
  const int m = static_cast<int>(centres.rows());
  const int k = static_cast<int>(centres.cols());
  Eigen::MatrixXd x(m, k * per_blob);
  truth->clear();
  for (int j = 0; j < k; ++j) {
    for (int i = 0; i < per_blob; ++i) {
      for (int d = 0; d < m; ++d) x(d, j * per_blob + i) = centres(d, j) + sigma * rng.normal();
      truth->push_back(j);
    }
  }
  return x;
}

/// k centres in M dimensions, drawn in [-20, 20]^M and at least `min_separation` apart.
Eigen::MatrixXd separatedCentres(int m, int k, double min_separation, Rng& rng) {
  Eigen::MatrixXd c(m, k);
  for (int j = 0; j < k;) {
    for (int d = 0; d < m; ++d) c(d, j) = rng.uniform(-20.0, 20.0);
    bool ok = true;
    for (int i = 0; i < j; ++i) ok = ok && (c.col(i) - c.col(j)).norm() >= min_separation;
    if (ok) ++j;
  }
  return c;
}

struct BlobCase {
  int dims;
  int k;
};

class XMeansBlobs : public ::testing::TestWithParam<BlobCase> {};

// Blobs 10 sigma apart: X-means must find exactly their number, each centre within 0.3 sigma
// (the standard error of a 300-point mean is 0.06 sigma) and a label partition identical to the
// truth (up to renaming).
TEST_P(XMeansBlobs, FindsKAndCentres) {
  const BlobCase bc = GetParam();
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    Rng rng(100 * seed + static_cast<std::uint64_t>(bc.dims * 10 + bc.k));
    const Eigen::MatrixXd centres = separatedCentres(bc.dims, bc.k, 10.0, rng);
    std::vector<int> truth;
    const Eigen::MatrixXd x = blobs(centres, 300, 1.0, rng, &truth);
    XMeansConfig config;
    config.seed = seed;
    const XMeansResult r = xmeans(x, config);
    ASSERT_EQ(r.k, bc.k) << "dims " << bc.dims << " seed " << seed;
    ASSERT_EQ(r.centroids.cols(), bc.k);
    ASSERT_EQ(r.sizes.size(), static_cast<size_t>(bc.k));
    // Each true centre has a found centroid within 0.3, and the matching is one-to-one.
    std::set<int> matched;
    for (int j = 0; j < bc.k; ++j) {
      int best = -1;
      double best_d = 1e9;
      for (int i = 0; i < r.k; ++i) {
        const double d = (r.centroids.col(i) - centres.col(j)).norm();
        if (d < best_d) {
          best_d = d;
          best = i;
        }
      }
      EXPECT_LT(best_d, 0.3) << "blob " << j;
      matched.insert(best);
      EXPECT_EQ(r.sizes[best], 300);
    }
    EXPECT_EQ(matched.size(), static_cast<size_t>(bc.k));
    // Same partition as the truth: every blob maps to one label.
    for (int j = 0; j < bc.k; ++j) {
      std::set<int> labels_of_blob;
      for (size_t i = 0; i < truth.size(); ++i) {
        if (truth[i] == j) labels_of_blob.insert(r.labels[i]);
      }
      EXPECT_EQ(labels_of_blob.size(), 1u);
    }
    EXPECT_DOUBLE_EQ(r.bic, xmeansBic(x, r.labels, r.centroids));
    // The pooled per-dimension variance of the blobs: 1, with a standard error of 0.04 (1200
    // values).
    EXPECT_NEAR(r.variance, 1.0, 0.16);
  }
}

INSTANTIATE_TEST_SUITE_P(Blobs, XMeansBlobs,
                         ::testing::Values(BlobCase{2, 1}, BlobCase{2, 3}, BlobCase{2, 5},
                                           BlobCase{4, 1}, BlobCase{4, 3}, BlobCase{4, 5}),
                         [](const auto& param_info) {
                           return "d" + std::to_string(param_info.param.dims) + "_k" +
                                  std::to_string(param_info.param.k);
                         });

// The use of §5.1.3: a small group (30 points, 1.5 %) far from a large one must become its own
// cluster — the object moving in front of the hand among the background's flow vectors.
TEST(XMeans, SmallDistantGroupSplitsOff) {
  Rng rng(7);
  Eigen::MatrixXd centres = Eigen::MatrixXd::Zero(4, 2);  // (0, 0, 0, 0) and (0, 0, 6, 6)
  centres(2, 1) = centres(3, 1) = 6.0;
  Eigen::MatrixXd x(4, 2030);
  for (int i = 0; i < 2030; ++i) {
    const int j = i < 2000 ? 0 : 1;
    for (int d = 0; d < 4; ++d) x(d, i) = centres(d, j) + rng.normal();
  }
  const XMeansResult r = xmeans(x);
  // The 30 far points share one label that (almost) no near point has.
  const int label = r.labels[2000];
  int far_same = 0, near_same = 0;
  for (int i = 0; i < 2030; ++i) {
    if (r.labels[i] != label) continue;
    (i >= 2000 ? far_same : near_same)++;
  }
  EXPECT_EQ(far_same, 30);
  EXPECT_LE(near_same, 3);  // a point of the big group beyond 4 sigma towards the small one
  EXPECT_EQ(r.k, 2);
}

// One Gaussian blob: X-means must not split it (the BIC's mixing term log(R_n / R) is what stops
// a Gaussian from being halved).
TEST(XMeans, SingleGaussianStaysOneCluster) {
  for (int dims : {1, 2, 4, 8}) {
    Rng rng(static_cast<std::uint64_t>(dims));
    Eigen::MatrixXd x(dims, 5000);
    for (int i = 0; i < x.size(); ++i) x.data()[i] = rng.normal();
    const XMeansResult r = xmeans(x);
    EXPECT_EQ(r.k, 1) << "dims " << dims;
    EXPECT_NEAR(r.centroids.col(0).norm(), 0.0, 4.0 * std::sqrt(dims / 5000.0));
  }
}

TEST(XMeans, KBounds) {
  Rng rng(11);
  std::vector<int> truth;
  const Eigen::MatrixXd x = blobs(separatedCentres(2, 5, 10.0, rng), 200, 1.0, rng, &truth);
  XMeansConfig capped;
  capped.k_max = 3;
  const XMeansResult c = xmeans(x, capped);
  EXPECT_LE(c.k, 3);
  EXPECT_EQ(c.centroids.cols(), c.k);
  // The best model within the cap still beats one cluster by far (5 blobs 10 sigma apart).
  EXPECT_GE(c.k, 2);
  XMeansConfig floor;
  floor.k_min = 7;
  floor.k_max = 9;
  const XMeansResult r = xmeans(x, floor);
  EXPECT_GE(r.k, 7);
  EXPECT_LE(r.k, 9);
  for (int s : r.sizes) EXPECT_GT(s, 0);
  XMeansConfig exact;
  exact.k_min = exact.k_max = 4;
  EXPECT_EQ(xmeans(x, exact).k, 4);
}

// The paper's start (principal axis only, no restarts) finds well separated blobs too.
TEST(XMeans, WithoutRestarts) {
  Rng rng(5);
  std::vector<int> truth;
  const Eigen::MatrixXd x = blobs(separatedCentres(3, 4, 12.0, rng), 250, 1.0, rng, &truth);
  XMeansConfig config;
  config.split_restarts = 0;
  EXPECT_EQ(xmeans(x, config).k, 4);
}

// A larger BIC penalty (the thesis's balancing parameter) merges clusters that the plain BIC
// keeps apart: two blobs 5 sigma apart are two clusters at scale 1 and one at scale 200.
TEST(XMeans, PenaltyScaleBalancesK) {
  Rng rng(9);
  Eigen::MatrixXd centres(2, 2);
  centres << 0.0, 5.0, 0.0, 0.0;
  std::vector<int> truth;
  const Eigen::MatrixXd x = blobs(centres, 300, 1.0, rng, &truth);
  EXPECT_EQ(xmeans(x).k, 2);
  XMeansConfig strict;
  strict.bic_penalty_scale = 200.0;
  EXPECT_EQ(xmeans(x, strict).k, 1);
}

TEST(XMeans, DeterministicForASeed) {
  Rng rng(13);
  std::vector<int> truth;
  const Eigen::MatrixXd x = blobs(separatedCentres(4, 5, 6.0, rng), 150, 1.0, rng, &truth);
  const XMeansResult a = xmeans(x), b = xmeans(x);
  EXPECT_EQ(a.labels, b.labels);
  EXPECT_EQ(a.k, b.k);
  EXPECT_EQ(a.bic, b.bic);
}

// BIC against the closed form: 4 points in 1-D, {0, 2} and {10, 12}, centroids 1 and 11:
// SSE = 4, sigma^2 = 4 / (1 * (4 - 2)) = 2, log L = 4 log(1/2) - 2 log(2 pi 2) - 4 / 4,
// p = 2 * 2 = 4, BIC = log L - 4 / 2 log 4.
TEST(XMeans, BicClosedForm) {
  Eigen::MatrixXd x(1, 4);
  x << 0.0, 2.0, 10.0, 12.0;
  Eigen::MatrixXd c(1, 2);
  c << 1.0, 11.0;
  const double expected =
      4.0 * std::log(0.5) - 2.0 * std::log(4.0 * std::numbers::pi) - 1.0 - 2.0 * std::log(4.0);
  EXPECT_NEAR(xmeansBic(x, {0, 0, 1, 1}, c), expected, 1e-12);
  // Penalty scale 2 doubles the parameter term.
  EXPECT_NEAR(xmeansBic(x, {0, 0, 1, 1}, c, 2.0), expected - 2.0 * std::log(4.0), 1e-12);
}

// Identical points: the variance floor keeps everything finite, and there is nothing to split.
TEST(XMeans, IdenticalPoints) {
  Eigen::MatrixXd x = Eigen::MatrixXd::Constant(3, 50, 2.5);
  const XMeansResult r = xmeans(x);
  EXPECT_EQ(r.k, 1);
  EXPECT_TRUE(std::isfinite(r.bic));
  EXPECT_DOUBLE_EQ(r.centroids(0, 0), 2.5);
}

TEST(XMeans, BadInput) {
  XMeansConfig config;
  config.k_max = 0;
  try {
    xmeans(Eigen::MatrixXd::Zero(2, 10), config);
    FAIL() << "expected nudge::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("k_max"), std::string::npos) << e.what();
  }
  EXPECT_THROW(xmeans(Eigen::MatrixXd(0, 10)), Error);
  XMeansConfig k3;
  k3.k_min = 3;
  k3.k_max = 4;
  EXPECT_THROW(xmeans(Eigen::MatrixXd::Zero(2, 2), k3), Error);
  Eigen::MatrixXd nan = Eigen::MatrixXd::Zero(2, 10);
  nan(1, 3) = std::nan("");
  EXPECT_THROW(xmeans(nan), Error);
  EXPECT_THROW(xmeansBic(Eigen::MatrixXd::Zero(1, 2), {0, 2}, Eigen::MatrixXd::Zero(1, 2)), Error);
}

}  // namespace
}  // namespace nudge::collision
