#include "nudge/geometry/kdtree.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <thread>

#include "geometry/synthetic_scene.hpp"
#include "nudge/core/check.hpp"

namespace nudge {
namespace {

std::vector<Eigen::Vector3f> randomPoints(int n, Rng& rng) {
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < n; ++i) {
    pts.push_back(testing::uniformInBox(rng, {-0.5, -0.5, 0.5}, {0.5, 0.5, 1.5}).cast<float>());
  }
  return pts;
}

/// Reference: all points sorted by squared distance (ties by index).
std::vector<KdNeighbor> bruteForce(const std::vector<Eigen::Vector3f>& pts,
                                   const Eigen::Vector3f& q) {
  std::vector<KdNeighbor> all;
  for (int i = 0; i < static_cast<int>(pts.size()); ++i) all.push_back({i, (pts[i] - q).squaredNorm()});
  std::sort(all.begin(), all.end(), [](const KdNeighbor& a, const KdNeighbor& b) {
    return a.sq_dist < b.sq_dist || (a.sq_dist == b.sq_dist && a.index < b.index);
  });
  return all;
}

TEST(KdTree3f, MatchesBruteForce) {
  Rng rng(11);
  const auto pts = randomPoints(3000, rng);
  const KdTree3f tree(pts);
  ASSERT_EQ(tree.size(), 3000u);
  for (int t = 0; t < 200; ++t) {
    const Eigen::Vector3f q = testing::uniformInBox(rng, {-0.6, -0.6, 0.4}, {0.6, 0.6, 1.6}).cast<float>();
    const auto ref = bruteForce(pts, q);

    const KdNeighbor nn = tree.nearest(q);
    EXPECT_EQ(nn.index, ref[0].index);
    EXPECT_FLOAT_EQ(nn.sq_dist, ref[0].sq_dist);

    const auto knn = tree.knn(q, 12);
    ASSERT_EQ(knn.size(), 12u);
    for (int k = 0; k < 12; ++k) {
      EXPECT_EQ(knn[k].index, ref[k].index) << "query " << t << " rank " << k;
      EXPECT_FLOAT_EQ(knn[k].sq_dist, ref[k].sq_dist);
    }

    const float r = 0.05f;
    const auto in_r = tree.radius(q, r);
    std::size_t expected = 0;
    while (expected < ref.size() && ref[expected].sq_dist <= r * r) ++expected;
    ASSERT_EQ(in_r.size(), expected) << "query " << t;
    for (std::size_t k = 0; k < expected; ++k) {
      EXPECT_EQ(in_r[k].index, ref[k].index);
      EXPECT_FLOAT_EQ(in_r[k].sq_dist, ref[k].sq_dist);
    }
  }
}

TEST(KdTree3f, RadiusIncludesPointsOnTheSphere) {
  const KdTree3f tree(std::vector<Eigen::Vector3f>{{0, 0, 0}, {0.5f, 0, 0}, {1, 0, 0}});
  const auto nb = tree.radius(Eigen::Vector3f::Zero(), 0.5f);
  ASSERT_EQ(nb.size(), 2u);
  EXPECT_EQ(nb[0].index, 0);
  EXPECT_EQ(nb[1].index, 1);
  std::vector<KdNeighbor> out(5);
  tree.radius(Eigen::Vector3f(1, 0, 0), 0.1f, out, /*sorted=*/false);
  ASSERT_EQ(out.size(), 1u) << "the output buffer is cleared first";
  EXPECT_EQ(out[0].index, 2);
}

TEST(KdTree3f, EdgeCases) {
  const KdTree3f empty(std::vector<Eigen::Vector3f>{});
  EXPECT_TRUE(empty.empty());
  EXPECT_EQ(empty.nearest({0, 0, 0}).index, -1);
  EXPECT_TRUE(empty.knn({0, 0, 0}, 5).empty());
  EXPECT_TRUE(empty.radius({0, 0, 0}, 1.0f).empty());

  const KdTree3f two(std::vector<Eigen::Vector3f>{{0, 0, 0}, {0, 0, 0}});
  EXPECT_EQ(two.knn({1, 0, 0}, 10).size(), 2u) << "k beyond size returns all points";
  EXPECT_TRUE(two.knn({1, 0, 0}, 0).empty());
  EXPECT_THROW(two.knn({1, 0, 0}, -1), Error);
  EXPECT_THROW(two.radius({1, 0, 0}, -1.0f), Error);

  const float nan = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(KdTree3f(std::vector<Eigen::Vector3f>{{nan, 0, 0}}), Error);

  KdTree3f moved(std::vector<Eigen::Vector3f>{{1, 2, 3}});
  KdTree3f target = std::move(moved);
  EXPECT_EQ(target.nearest({1, 2, 3}).index, 0);
}

TEST(KdTree3f, ConcurrentQueriesAgreeWithSequentialOnes) {
  Rng rng(12);
  const auto pts = randomPoints(20000, rng);
  const KdTree3f tree(pts);
  const auto queries = randomPoints(4000, rng);
  std::vector<int> sequential(queries.size());
  for (std::size_t i = 0; i < queries.size(); ++i) sequential[i] = tree.knn(queries[i], 8).back().index;
  std::vector<int> parallel(queries.size(), -2);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      std::vector<KdNeighbor> buf;
      for (std::size_t i = t; i < queries.size(); i += 4) {
        tree.knn(queries[i], 8, buf);
        parallel[i] = buf.back().index;
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(parallel, sequential);
}

}  // namespace
}  // namespace nudge
