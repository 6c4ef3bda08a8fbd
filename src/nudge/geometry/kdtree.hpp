#pragma once
// A 3-D KD-tree over float points (nanoflann behind a pimpl, as Open3D's KDTreeFlann keeps
// nanoflann out of its header; STYLE.md §6). Built once, queried many times (§9); used for the
// nearest-neighbour step of ICP (thesis §3.3.2), k-NN normals (§3.1.2, Gaussian image) and
// Euclidean clustering (§3.1.2, planes).

#include <Eigen/Core>
#include <memory>
#include <vector>

namespace nudge {

/// One neighbour found by a KdTree3f query.
struct KdNeighbor {
  int index = -1;        ///< index into the tree's points; -1 if none was found
  float sq_dist = 0.0f;  ///< squared Euclidean distance to the query [m^2]
};

/// Immutable KD-tree over a set of 3-D points. All queries are const and safe to call from many
/// threads at once; each call uses only its own result buffer.
class KdTree3f {
 public:
  /// Builds the tree over `points` (the tree keeps its own copy; move the vector in to avoid it).
  /// `leaf_size`: points per leaf; 10 is nanoflann's default and the fastest for 3-D queries of
  /// small k in its benchmarks (larger leaves build faster but query slower).
  explicit KdTree3f(std::vector<Eigen::Vector3f> points, int leaf_size = 10);
  ~KdTree3f();
  /// Movable (a moved-from tree is empty), not copyable.
  KdTree3f(KdTree3f&&) noexcept;
  KdTree3f& operator=(KdTree3f&&) noexcept;
  KdTree3f(const KdTree3f&) = delete;
  KdTree3f& operator=(const KdTree3f&) = delete;

  std::size_t size() const;                   ///< number of indexed points
  bool empty() const { return size() == 0; }  ///< no points
  /// The indexed points (indices returned by the queries refer to this vector).
  const std::vector<Eigen::Vector3f>& points() const;

  /// Nearest point to q; index -1 when the tree is empty.
  KdNeighbor nearest(const Eigen::Vector3f& q) const;

  /// The min(k, size()) nearest points to q, nearest first.
  std::vector<KdNeighbor> knn(const Eigen::Vector3f& q, int k) const;
  /// As knn(q, k), writing into `out` (resized; reuse it across calls to avoid allocations).
  void knn(const Eigen::Vector3f& q, int k, std::vector<KdNeighbor>& out) const;

  /// All points with |p - q| <= radius_m, nearest first if `sorted`.
  std::vector<KdNeighbor> radius(const Eigen::Vector3f& q, float radius_m,
                                 bool sorted = true) const;
  /// As radius(q, r, sorted), writing into `out` (cleared first; reuse it across calls).
  void radius(const Eigen::Vector3f& q, float radius_m, std::vector<KdNeighbor>& out,
              bool sorted = true) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace nudge
