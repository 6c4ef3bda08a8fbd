#pragma once
// Euclidean clustering: splitting a point set into connected components whose points are linked
// by chains of neighbours closer than a tolerance. Thesis §3.1.2 clusters each detected plane
// "to split them up if necessary" when coplanar surfaces of different objects fall into one plane.

#include <span>
#include <string>
#include <vector>

#include "nudge/geometry/point_cloud.hpp"

namespace nudge {

/// Options of euclideanClusters() and euclideanClustersOrganized().
struct ClusterConfig {
  /// Two points are neighbours if closer than this [m]. 1 cm: several times the point spacing of
  /// a 640x480 depth image at 1-2 m (2-4 mm), so a surface seen at a slant stays connected, but
  /// below the gaps between objects that stand apart.
  double tolerance_m = 0.01;
  /// Components with fewer points are dropped (noise specks, stray edge points). 50 points are
  /// a 1.5 cm square at 1 m in a full-resolution image.
  int min_size = 50;
  /// Organized clustering only: neighbours are searched in a (2 r + 1)^2 window of grid cells;
  /// r = 1 is the 8-neighbourhood, r = 2 also bridges single invalid pixels.
  int neighbor_radius_cells = 1;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// Connected components of the points `indices` of `cloud` under the tolerance, via KD-tree
/// radius searches (region growing). Returns the components with at least min_size points,
/// largest first (ties: smallest first index), each holding indices into `cloud` in ascending
/// order. Throws nudge::Error for an invalid config or an index out of range.
std::vector<std::vector<int>> euclideanClusters(const PointCloud& cloud,
                                                std::span<const int> indices,
                                                const ClusterConfig& config = {});

/// As euclideanClusters() for all points of the cloud.
std::vector<std::vector<int>> euclideanClusters(const PointCloud& cloud,
                                                const ClusterConfig& config = {});

/// Connected components by pixel adjacency: two points of `indices` (into cloud.cloud) are linked
/// if their grid cells are within neighbor_radius_cells and their 3-D distance is below the
/// tolerance. Much faster than the KD-tree version (union-find over the grid, no searches), but it
/// only links points that are near in the image: two pieces of one surface separated in the image
/// by an occluder stay apart. Same output conventions as euclideanClusters().
std::vector<std::vector<int>> euclideanClustersOrganized(const OrganizedCloud& cloud,
                                                         std::span<const int> indices,
                                                         const ClusterConfig& config = {});

}  // namespace nudge
