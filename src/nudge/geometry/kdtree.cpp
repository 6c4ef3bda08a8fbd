#include "nudge/geometry/kdtree.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <nanoflann.hpp>

#include "nudge/core/check.hpp"

namespace nudge {
namespace {

/// nanoflann's dataset interface over a vector of points.
struct PointsAdaptor {
  const std::vector<Eigen::Vector3f>* points = nullptr;
  std::size_t kdtree_get_point_count() const { return points->size(); }
  float kdtree_get_pt(std::size_t i, std::size_t dim) const { return (*points)[i][dim]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;  // let nanoflann compute the bounding box
  }
};

using Index = std::uint32_t;
using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, PointsAdaptor>,
                                                 PointsAdaptor, 3, Index>;

/// Radius result set that writes straight into a KdNeighbor vector (no pair vector, no copy) and
/// includes points exactly at the radius.
class RadiusCollector {
 public:
  RadiusCollector(float sq_radius, std::vector<KdNeighbor>& out)
      : worst_(std::nextafter(sq_radius, std::numeric_limits<float>::max())), out_(out) {}
  void init() { out_.clear(); }
  std::size_t size() const { return out_.size(); }
  bool full() const { return true; }
  bool addPoint(float sq_dist, Index index) {
    out_.push_back({static_cast<int>(index), sq_dist});
    return true;
  }
  float worstDist() const { return worst_; }

 private:
  float worst_;
  std::vector<KdNeighbor>& out_;
};

}  // namespace

struct KdTree3f::Impl {
  std::vector<Eigen::Vector3f> points;
  PointsAdaptor adaptor;
  std::unique_ptr<Tree> tree;
};

KdTree3f::KdTree3f(std::vector<Eigen::Vector3f> points, int leaf_size)
    : impl_(std::make_unique<Impl>()) {
  NUDGE_CHECK(leaf_size >= 1, "KdTree3f: leaf_size = ", leaf_size, " must be >= 1");
  NUDGE_CHECK(points.size() < std::numeric_limits<Index>::max() / 2, "KdTree3f: ", points.size(),
              " points exceed the 32-bit index range");
  for (std::size_t i = 0; i < points.size(); ++i) {
    NUDGE_CHECK(points[i].allFinite(), "KdTree3f: point ", i, " = (", points[i].transpose(),
                ") is not finite");
  }
  impl_->points = std::move(points);
  impl_->adaptor.points = &impl_->points;
  // GCC 12 reports a false "potential null pointer dereference" deep inside nanoflann's
  // buildIndex() once it is inlined here; the warning is about third-party code only.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
  impl_->tree = std::make_unique<Tree>(3, impl_->adaptor,
                                       nanoflann::KDTreeSingleIndexAdaptorParams(leaf_size));
#pragma GCC diagnostic pop
}

KdTree3f::~KdTree3f() = default;
KdTree3f::KdTree3f(KdTree3f&&) noexcept = default;
KdTree3f& KdTree3f::operator=(KdTree3f&&) noexcept = default;

std::size_t KdTree3f::size() const { return impl_ ? impl_->points.size() : 0; }

const std::vector<Eigen::Vector3f>& KdTree3f::points() const {
  static const std::vector<Eigen::Vector3f> kNone;  // a moved-from tree holds no points
  return impl_ ? impl_->points : kNone;
}

KdNeighbor KdTree3f::nearest(const Eigen::Vector3f& q) const {
  KdNeighbor result;
  if (size() == 0) return result;
  Index index = 0;
  float sq_dist = 0.0f;
  nanoflann::KNNResultSet<float, Index> set(1);
  set.init(&index, &sq_dist);
  impl_->tree->findNeighbors(set, q.data(), nanoflann::SearchParams());
  if (set.size() == 1) result = {static_cast<int>(index), sq_dist};
  return result;
}

std::vector<KdNeighbor> KdTree3f::knn(const Eigen::Vector3f& q, int k) const {
  std::vector<KdNeighbor> out;
  knn(q, k, out);
  return out;
}

void KdTree3f::knn(const Eigen::Vector3f& q, int k, std::vector<KdNeighbor>& out) const {
  NUDGE_CHECK(k >= 0, "KdTree3f::knn: k = ", k, " must be >= 0");
  const auto kk = static_cast<std::size_t>(std::min<std::size_t>(k, size()));
  out.clear();
  if (kk == 0) return;
  // Small stack buffers for the common k; heap beyond that.
  constexpr std::size_t kStack = 64;
  Index idx_stack[kStack];
  float dist_stack[kStack];
  std::vector<Index> idx_heap;
  std::vector<float> dist_heap;
  Index* idx = idx_stack;
  float* dist = dist_stack;
  if (kk > kStack) {
    idx_heap.resize(kk);
    dist_heap.resize(kk);
    idx = idx_heap.data();
    dist = dist_heap.data();
  }
  nanoflann::KNNResultSet<float, Index> set(kk);
  set.init(idx, dist);
  impl_->tree->findNeighbors(set, q.data(), nanoflann::SearchParams());
  out.resize(set.size());
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = {static_cast<int>(idx[i]), dist[i]};
}

std::vector<KdNeighbor> KdTree3f::radius(const Eigen::Vector3f& q, float radius_m,
                                         bool sorted) const {
  std::vector<KdNeighbor> out;
  radius(q, radius_m, out, sorted);
  return out;
}

void KdTree3f::radius(const Eigen::Vector3f& q, float radius_m, std::vector<KdNeighbor>& out,
                      bool sorted) const {
  NUDGE_CHECK(std::isfinite(radius_m) && radius_m >= 0.0f, "KdTree3f::radius: radius_m = ",
              radius_m, " must be finite and >= 0");
  out.clear();
  if (size() == 0) return;
  RadiusCollector set(radius_m * radius_m, out);
  impl_->tree->findNeighbors(set, q.data(), nanoflann::SearchParams());
  if (sorted) {
    std::sort(out.begin(), out.end(), [](const KdNeighbor& a, const KdNeighbor& b) {
      return a.sq_dist < b.sq_dist || (a.sq_dist == b.sq_dist && a.index < b.index);
    });
  }
}

}  // namespace nudge
