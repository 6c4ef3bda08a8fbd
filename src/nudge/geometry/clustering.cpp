#include "nudge/geometry/clustering.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/geometry/kdtree.hpp"

namespace nudge {
namespace {

/// Union-find with path halving and union by size.
class DisjointSets {
 public:
  explicit DisjointSets(int n) : parent_(n), size_(n, 1) {
    std::iota(parent_.begin(), parent_.end(), 0);
  }
  int find(int x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];
      x = parent_[x];
    }
    return x;
  }
  void unite(int a, int b) {
    a = find(a);
    b = find(b);
    if (a == b) return;
    if (size_[a] < size_[b]) std::swap(a, b);
    parent_[b] = a;
    size_[a] += size_[b];
  }

 private:
  std::vector<int> parent_;
  std::vector<int> size_;
};

/// Sorts members ascending, drops small components, orders largest first (ties: first index).
std::vector<std::vector<int>> finish(std::vector<std::vector<int>> clusters, int min_size) {
  std::vector<std::vector<int>> out;
  for (auto& c : clusters) {
    if (static_cast<int>(c.size()) < min_size) continue;
    std::sort(c.begin(), c.end());
    out.push_back(std::move(c));
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) {
    return a.size() > b.size() || (a.size() == b.size() && a.front() < b.front());
  });
  return out;
}

void checkIndices(std::span<const int> indices, std::size_t n, const char* where) {
  for (const int i : indices) {
    NUDGE_CHECK(i >= 0 && static_cast<std::size_t>(i) < n, where, ": index ", i,
                " outside [0, ", n, ")");
  }
}

}  // namespace

std::string ClusterConfig::validate() const {
  std::ostringstream os;
  if (!(std::isfinite(tolerance_m) && tolerance_m > 0.0)) {
    os << "ClusterConfig.tolerance_m = " << tolerance_m << " must be finite and > 0";
  } else if (min_size < 1) {
    os << "ClusterConfig.min_size = " << min_size << " must be >= 1";
  } else if (neighbor_radius_cells < 1 || neighbor_radius_cells > 10) {
    os << "ClusterConfig.neighbor_radius_cells = " << neighbor_radius_cells
       << " must be within 1..10";
  }
  return os.str();
}

std::vector<std::vector<int>> euclideanClusters(const PointCloud& cloud,
                                                std::span<const int> indices,
                                                const ClusterConfig& config) {
  if (const std::string e = config.validate(); !e.empty()) NUDGE_FAIL("euclideanClusters: ", e);
  checkIndices(indices, cloud.size(), "euclideanClusters");
  // Local copy of the selected points: the tree's indices are then positions in `indices`.
  std::vector<Eigen::Vector3f> pts;
  pts.reserve(indices.size());
  for (const int i : indices) pts.push_back(cloud.points_W[i]);
  const KdTree3f tree(std::move(pts));

  // Region growing: breadth-first over radius neighbours.
  const int n = static_cast<int>(indices.size());
  std::vector<char> visited(n, 0);
  std::vector<std::vector<int>> clusters;
  std::vector<KdNeighbor> nb;
  std::vector<int> queue;
  const auto radius = static_cast<float>(config.tolerance_m);
  for (int seed = 0; seed < n; ++seed) {
    if (visited[seed]) continue;
    visited[seed] = 1;
    queue.assign(1, seed);
    for (std::size_t head = 0; head < queue.size(); ++head) {
      tree.radius(tree.points()[queue[head]], radius, nb, /*sorted=*/false);
      for (const KdNeighbor& m : nb) {
        if (!visited[m.index]) {
          visited[m.index] = 1;
          queue.push_back(m.index);
        }
      }
    }
    std::vector<int> members;
    members.reserve(queue.size());
    for (const int k : queue) members.push_back(indices[k]);
    clusters.push_back(std::move(members));
  }
  return finish(std::move(clusters), config.min_size);
}

std::vector<std::vector<int>> euclideanClusters(const PointCloud& cloud,
                                                const ClusterConfig& config) {
  std::vector<int> all(cloud.size());
  std::iota(all.begin(), all.end(), 0);
  return euclideanClusters(cloud, all, config);
}

std::vector<std::vector<int>> euclideanClustersOrganized(const OrganizedCloud& cloud,
                                                         std::span<const int> indices,
                                                         const ClusterConfig& config) {
  if (const std::string e = config.validate(); !e.empty()) {
    NUDGE_FAIL("euclideanClustersOrganized: ", e);
  }
  const std::size_t n_points = cloud.cloud.size();
  checkIndices(indices, n_points, "euclideanClustersOrganized");
  const int gw = cloud.width, gh = cloud.height;
  NUDGE_CHECK(cloud.index.size() == static_cast<std::size_t>(gw) * gh,
              "euclideanClustersOrganized: grid ", gw, "x", gh, " does not match its ",
              cloud.index.size(), " index entries");

  // Grid of positions in `indices` (-1 where the cell is not selected).
  std::vector<int> cell_member(cloud.index.size(), -1);
  const int n = static_cast<int>(indices.size());
  std::vector<int> cell_of(n, -1);
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector2i& px = cloud.cloud.pixels[indices[k]];
    const int col = px.x() / cloud.stride, row = px.y() / cloud.stride;
    NUDGE_CHECK(px.x() >= 0 && px.y() >= 0 && col < gw && row < gh,
                "euclideanClustersOrganized: point ", indices[k], " has pixel (", px.x(), ", ",
                px.y(), ") outside the grid");
    const std::size_t cell = static_cast<std::size_t>(row) * gw + col;
    cell_member[cell] = k;
    cell_of[k] = static_cast<int>(cell);
  }

  // Link each cell to the forward half of its window (the other half links back to it).
  DisjointSets sets(n);
  const float tol2 = static_cast<float>(config.tolerance_m * config.tolerance_m);
  const int R = config.neighbor_radius_cells;
  for (int k = 0; k < n; ++k) {
    if (cell_member[cell_of[k]] != k) {  // a repeated index joins the copy that owns the cell
      sets.unite(k, cell_member[cell_of[k]]);
      continue;
    }
    const int row = cell_of[k] / gw, col = cell_of[k] % gw;
    const Eigen::Vector3f& p = cloud.cloud.points_W[indices[k]];
    for (int dr = 0; dr <= R; ++dr) {
      const int r2 = row + dr;
      if (r2 >= gh) break;
      for (int dc = -R; dc <= R; ++dc) {
        if (dr == 0 && dc <= 0) continue;
        const int c2 = col + dc;
        if (c2 < 0 || c2 >= gw) continue;
        const int other = cell_member[static_cast<std::size_t>(r2) * gw + c2];
        if (other < 0) continue;
        if ((cloud.cloud.points_W[indices[other]] - p).squaredNorm() <= tol2) sets.unite(k, other);
      }
    }
  }

  std::vector<int> label(n, -1);
  std::vector<std::vector<int>> clusters;
  for (int k = 0; k < n; ++k) {
    const int root = sets.find(k);
    if (label[root] < 0) {
      label[root] = static_cast<int>(clusters.size());
      clusters.emplace_back();
    }
    clusters[label[root]].push_back(indices[k]);
  }
  return finish(std::move(clusters), config.min_size);
}

}  // namespace nudge
