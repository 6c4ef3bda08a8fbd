#include "nudge/geometry/clustering.hpp"

#include <gtest/gtest.h>

#include <numeric>

#include "geometry/synthetic_scene.hpp"
#include "nudge/core/check.hpp"
#include "nudge/geometry/ransac.hpp"

namespace nudge {
namespace {

TEST(EuclideanClusters, SplitsBlobsAndOrdersBySize) {
  Rng rng(51);
  PointCloud cloud;
  // Uniform blobs dense enough to be connected at 1 cm (the smallest one's diagonal is 8.7 mm).
  auto blob = [&](const Eigen::Vector3d& c, double size, int n) {
    const Eigen::Vector3d h = Eigen::Vector3d::Constant(size / 2);
    for (int i = 0; i < n; ++i) cloud.push_back(testing::uniformInBox(rng, c - h, c + h).cast<float>());
  };
  blob({0, 0, 1}, 0.02, 300);
  blob({0.2, 0, 1}, 0.02, 500);
  blob({0, 0.2, 1}, 0.005, 20);  // below min_size
  const auto clusters = euclideanClusters(cloud);
  ASSERT_EQ(clusters.size(), 2u);
  EXPECT_EQ(clusters[0].size(), 500u);
  EXPECT_EQ(clusters[1].size(), 300u);
  EXPECT_EQ(clusters[0].front(), 300);
  EXPECT_TRUE(std::is_sorted(clusters[0].begin(), clusters[0].end()));

  ClusterConfig keep_all;
  keep_all.min_size = 1;
  EXPECT_EQ(euclideanClusters(cloud, keep_all).size(), 3u);
}

TEST(EuclideanClusters, ChainsOfCloseNeighboursStayConnected) {
  PointCloud chain;
  for (int i = 0; i < 100; ++i) chain.push_back(Eigen::Vector3f(0.009f * i, 0, 0));  // 9 mm apart
  chain.push_back(Eigen::Vector3f(0.009f * 99 + 0.011f, 0, 0));                        // 11 mm gap
  ClusterConfig c;
  c.min_size = 1;
  const auto clusters = euclideanClusters(chain, c);
  ASSERT_EQ(clusters.size(), 2u);
  EXPECT_EQ(clusters[0].size(), 100u);
  const std::vector<int> some = {0, 1, 2, 50, 51};
  const auto sub = euclideanClusters(chain, some, c);
  ASSERT_EQ(sub.size(), 2u);
  EXPECT_EQ(sub[0], (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(sub[1], (std::vector<int>{50, 51}));

  ClusterConfig bad;
  bad.tolerance_m = 0;
  EXPECT_THROW(euclideanClusters(chain, bad), Error);
  const std::vector<int> outside = {1000};
  EXPECT_THROW(euclideanClusters(chain, outside, c), Error);
}

/// Two boxes on a table, their tops coplanar 3 cm apart, seen obliquely by a head camera.
class CoplanarBoxes : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::vector<testing::Shape> shapes = {
        testing::Shape::box({-0.5, -0.5, -0.02}, {0.5, 0.5, 0.0}),    // table top at z = 0
        testing::Shape::box({-0.13, -0.05, 0.0}, {-0.015, 0.05, 0.08}),  // box 1
        testing::Shape::box({0.015, -0.05, 0.0}, {0.13, 0.05, 0.08})};   // box 2, 3 cm gap
    Rng rng(52);
    const Eigen::Isometry3d X_WC = testing::lookAt({0.0, -0.6, 0.6}, {0.0, 0.0, 0.0});
    rendered_ = testing::render(shapes, CameraModel{}, X_WC, 0.001, rng);
    cloud_ = makeOrganizedCloud(rendered_.frame);
  }

  /// Pixels of each box's top face (normal +z, above the table).
  int topPixels(int shape) const {
    int n = 0;
    for (std::size_t i = 0; i < rendered_.shape_id.size(); ++i) {
      n += rendered_.shape_id[i] == shape && rendered_.normal_W[i].z() > 0.9 ? 1 : 0;
    }
    return n;
  }

  /// The extracted plane at the boxes' top height.
  static const ExtractedPlane* topPlane(const PlaneExtractionResult& res) {
    for (const auto& p : res.planes) {
      if (std::abs(p.plane.normal.z()) > 0.99 && std::abs(std::abs(p.plane.d) - 0.08) < 0.005) return &p;
    }
    return nullptr;
  }

  testing::Rendered rendered_;
  OrganizedCloud cloud_;
};

TEST_F(CoplanarBoxes, PlaneExtractionSplitsTheCoplanarTopsByPixelAdjacency) {
  Rng rng(53);
  const auto res = extractPlanes(cloud_, PlaneExtractionConfig{}, rng);
  const ExtractedPlane* top = topPlane(res);
  ASSERT_NE(top, nullptr) << res.planes.size() << " planes";
  ASSERT_EQ(top->clusters.size(), 2u) << "one plane, two objects";
  // Each cluster is one box's top: its points lie on one side of the gap (x < 0 or x > 0).
  const int n1 = topPixels(1), n2 = topPixels(2);
  for (const auto& cl : top->clusters) {
    const float side = cloud_.cloud.points_W[cl.front()].x();
    for (const int i : cl) EXPECT_EQ(cloud_.cloud.points_W[i].x() > 0, side > 0);
    const int expected = side > 0 ? n2 : n1;
    EXPECT_NEAR(static_cast<double>(cl.size()), expected, 0.1 * expected);
  }
}

TEST_F(CoplanarBoxes, KdTreeAndPixelAdjacencyAgree) {
  Rng rng(54);
  const auto res = extractPlanes(cloud_.cloud, PlaneExtractionConfig{}, rng);
  const ExtractedPlane* top = topPlane(res);
  ASSERT_NE(top, nullptr);
  ASSERT_EQ(top->clusters.size(), 2u);
  const auto organized = euclideanClustersOrganized(cloud_, top->inliers, ClusterConfig{});
  ASSERT_EQ(organized.size(), 2u);
  EXPECT_EQ(organized[0], top->clusters[0]);
  EXPECT_EQ(organized[1], top->clusters[1]);

  // Without splitting, the two tops are one hypothesis.
  PlaneExtractionConfig no_split;
  no_split.split_clusters = false;
  Rng rng2(54);
  const auto merged = extractPlanes(cloud_.cloud, no_split, rng2);
  const ExtractedPlane* top2 = topPlane(merged);
  ASSERT_NE(top2, nullptr);
  EXPECT_TRUE(top2->clusters.empty());
  EXPECT_EQ(top2->inliers, top->inliers);
}

TEST_F(CoplanarBoxes, OrganizedClusteringRejectsBadInput) {
  ClusterConfig bad;
  bad.neighbor_radius_cells = 0;
  const std::vector<int> idx = {0};
  EXPECT_THROW(euclideanClustersOrganized(cloud_, idx, bad), Error);
  const std::vector<int> outside = {-1};
  EXPECT_THROW(euclideanClustersOrganized(cloud_, outside, ClusterConfig{}), Error);
  EXPECT_TRUE(euclideanClustersOrganized(cloud_, std::vector<int>{}, ClusterConfig{}).empty());
}

}  // namespace
}  // namespace nudge
