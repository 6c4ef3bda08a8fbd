#include "nudge/geometry/colored_icp.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <nanoflann.hpp>
#include <sstream>
#include <utility>
#include <vector>

#include "nudge/core/check.hpp"
#include "nudge/geometry/parallel.hpp"
#include "nudge/geometry/rigid_fit.hpp"

namespace nudge {
namespace {

constexpr int kDim = 7;  // x, y, z, w_c r_n, w_c g_n, w_c b_n, w_b I
using Feature = Eigen::Matrix<float, kDim, 1>;
using ColorFeature = Eigen::Matrix<float, 4, 1>;

/// The weighted colour part of the joint feature (see colored_icp.hpp).
ColorFeature colorFeature(const Rgb8& rgb, double color_distance_m, double brightness_distance_m) {
  // +10 per channel: a dark pixel's chromaticity tends to grey instead of amplifying noise.
  constexpr float kRegularizer = 10.0f;
  const float r = rgb[0], g = rgb[1], b = rgb[2];
  const float sum = r + g + b;
  const auto w_c = static_cast<float>(color_distance_m / std::sqrt(2.0));
  const auto w_b = static_cast<float>(brightness_distance_m);
  const float scale = w_c / (sum + 3.0f * kRegularizer);
  // Element-wise: GCC 12 warns (-Warray-bounds, a false positive) on Eigen's vectorized
  // comma-initialization of a Vector4f from a Vector3f expression.
  return ColorFeature(scale * (r + kRegularizer), scale * (g + kRegularizer),
                      scale * (b + kRegularizer), w_b * (sum / 765.0f));
}

/// nanoflann's dataset interface over the joint features.
struct FeatureAdaptor {
  const std::vector<Feature>* features = nullptr;
  std::size_t kdtree_get_point_count() const { return features->size(); }
  float kdtree_get_pt(std::size_t i, std::size_t dim) const {
    return (*features)[i][static_cast<Eigen::Index>(dim)];
  }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;  // let nanoflann compute the bounding box
  }
};

using Index = std::uint32_t;
using Tree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, FeatureAdaptor>,
                                        FeatureAdaptor, kDim, Index>;

/// nanoflann result set for the single nearest neighbour closer than a bound: the search skips
/// every branch that cannot hold a point closer than sq_dist. Unbounded (infinity) by default.
struct NearestBelow {
  Index index = 0;
  float sq_dist = std::numeric_limits<float>::infinity();
  float worstDist() const { return sq_dist; }
  bool addPoint(float sq, Index i) {
    if (sq < sq_dist) {
      sq_dist = sq;
      index = i;
    }
    return true;  // go on searching
  }
  bool full() const { return true; }
};

/// Leaf size 10: nanoflann's default, a good query/build trade-off in 3-7 dimensions.
constexpr int kLeafSize = 10;

}  // namespace

std::string ColoredIcpConfig::validate() const {
  std::ostringstream os;
  auto bad = [&](const char* field, double value, const char* constraint) {
    if (os.tellp() == 0)
      os << "ColoredIcpConfig." << field << " = " << value << " must be " << constraint;
  };
  auto finiteNonNeg = [](double x) { return std::isfinite(x) && x >= 0.0; };
  if (!finiteNonNeg(color_distance_m)) bad("color_distance_m", color_distance_m, "finite and >= 0");
  if (!finiteNonNeg(brightness_distance_m))
    bad("brightness_distance_m", brightness_distance_m, "finite and >= 0");
  if (max_iterations < 1) bad("max_iterations", max_iterations, ">= 1");
  if (!finiteNonNeg(rotation_eps_rad)) bad("rotation_eps_rad", rotation_eps_rad, "finite and >= 0");
  if (!finiteNonNeg(translation_eps_m))
    bad("translation_eps_m", translation_eps_m, "finite and >= 0");
  if (!finiteNonNeg(min_error_decrease_m))
    bad("min_error_decrease_m", min_error_decrease_m, "finite and >= 0");
  if (!(trim_fraction > 0.0 && trim_fraction <= 1.0))
    bad("trim_fraction", trim_fraction, "in (0, 1]");
  if (!finiteNonNeg(max_correspondence_distance_m)) {
    bad("max_correspondence_distance_m", max_correspondence_distance_m,
        "finite and >= 0 (0 = no limit)");
  }
  if (!finiteNonNeg(nn_eps)) bad("nn_eps", nn_eps, "finite and >= 0 (0 = exact)");
  if (num_threads < 0) bad("num_threads", num_threads, ">= 0 (0 = all hardware threads)");
  return os.str();
}

struct ColoredIcpTarget::Impl {
  ColoredIcpConfig config;
  std::vector<Eigen::Vector3f> points;
  std::vector<Feature> features;
  FeatureAdaptor adaptor;
  std::unique_ptr<Tree> tree;
};

ColoredIcpTarget::ColoredIcpTarget(const PointCloud& target, const ColoredIcpConfig& config)
    : impl_(std::make_unique<Impl>()) {
  const std::string error = config.validate();
  NUDGE_CHECK(error.empty(), "ColoredIcpTarget: ", error);
  const std::string cloud_error = target.validate();
  NUDGE_CHECK(cloud_error.empty(), "ColoredIcpTarget: target cloud: ", cloud_error);
  NUDGE_CHECK(target.size() < std::numeric_limits<Index>::max() / 2,
              "ColoredIcpTarget: ", target.size(), " points exceed the 32-bit index range");
  impl_->config = config;
  impl_->points = target.points_W;
  impl_->features.resize(target.size());
  for (std::size_t i = 0; i < target.size(); ++i) {
    NUDGE_CHECK(target.points_W[i].allFinite(), "ColoredIcpTarget: target point ", i, " = (",
                target.points_W[i].transpose(), ") is not finite");
    impl_->features[i] << target.points_W[i],
        colorFeature(target.colors[i], config.color_distance_m, config.brightness_distance_m);
  }
  impl_->adaptor.features = &impl_->features;
  if (impl_->features.empty()) return;
    // GCC 12 reports a false "potential null pointer dereference" inside nanoflann's buildIndex()
    // (as in kdtree.cpp); the warning concerns third-party code only.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
  impl_->tree = std::make_unique<Tree>(kDim, impl_->adaptor,
                                       nanoflann::KDTreeSingleIndexAdaptorParams(kLeafSize));
#pragma GCC diagnostic pop
}

ColoredIcpTarget::~ColoredIcpTarget() = default;
ColoredIcpTarget::ColoredIcpTarget(ColoredIcpTarget&&) noexcept = default;
ColoredIcpTarget& ColoredIcpTarget::operator=(ColoredIcpTarget&&) noexcept = default;

std::size_t ColoredIcpTarget::size() const { return impl_ ? impl_->points.size() : 0; }

ColoredIcpResult ColoredIcpTarget::align(const PointCloud& source,
                                         const Eigen::Isometry3d& initial) const {
  NUDGE_CHECK(impl_ != nullptr, "ColoredIcpTarget::align: the target was moved from");
  return align(source, initial, impl_->config);
}

ColoredIcpResult ColoredIcpTarget::align(const PointCloud& source, const Eigen::Isometry3d& initial,
                                         const ColoredIcpConfig& config) const {
  NUDGE_CHECK(impl_ != nullptr, "ColoredIcpTarget::align: the target was moved from");
  const std::string error = config.validate();
  NUDGE_CHECK(error.empty(), "ColoredIcpTarget::align: ", error);
  NUDGE_CHECK(config.color_distance_m == impl_->config.color_distance_m,
              "ColoredIcpTarget::align: config.color_distance_m = ", config.color_distance_m,
              " differs from the ", impl_->config.color_distance_m,
              " the target tree was built with");
  NUDGE_CHECK(
      config.brightness_distance_m == impl_->config.brightness_distance_m,
      "ColoredIcpTarget::align: config.brightness_distance_m = ", config.brightness_distance_m,
      " differs from the ", impl_->config.brightness_distance_m, " the target tree was built with");
  NUDGE_CHECK(initial.matrix().allFinite(), "ColoredIcpTarget::align: initial pose is not finite");
  const std::string cloud_error = source.validate();
  NUDGE_CHECK(cloud_error.empty(), "ColoredIcpTarget::align: source cloud: ", cloud_error);

  ColoredIcpResult result;
  result.X_target_source = initial;
  if (source.size() < 3) {
    result.message =
        "source cloud has " + std::to_string(source.size()) + " point(s), ICP needs >= 3";
    return result;
  }
  if (impl_->points.size() < 3) {
    result.message =
        "target cloud has " + std::to_string(impl_->points.size()) + " point(s), ICP needs >= 3";
    return result;
  }
  for (std::size_t i = 0; i < source.size(); ++i) {
    NUDGE_CHECK(source.points_W[i].allFinite(), "ColoredIcpTarget::align: source point ", i, " = (",
                source.points_W[i].transpose(), ") is not finite");
  }

  // Scratch buffers, allocated once per call (STYLE.md §9).
  const int n = static_cast<int>(source.size());
  std::vector<ColorFeature> src_color(source.size());
  for (std::size_t i = 0; i < source.size(); ++i) {
    src_color[i] =
        colorFeature(source.colors[i], config.color_distance_m, config.brightness_distance_m);
  }
  std::vector<Index> nn_index(source.size());
  std::vector<float> nn_sq_dist(source.size());
  std::vector<std::pair<float, int>> ranked;
  ranked.reserve(source.size());
  std::vector<Eigen::Vector3f> pair_target, pair_source;
  pair_target.reserve(source.size());
  pair_source.reserve(source.size());
  const double max_sq = config.max_correspondence_distance_m * config.max_correspondence_distance_m;

  // Nearest neighbours of the source at pose X in the joint space (per-item outputs: the result
  // does not depend on the thread count). From the second call on, each search starts bounded
  // by the distance to the point's previous neighbour (NearestBelow): the pose moves little
  // between iterations, so the bound is tight and prunes most of the tree. The neighbour found
  // is the same; only ties at exactly equal distance may resolve to the previous one. With
  // max_correspondence_distance_m the search looks no farther either (a point with no neighbour
  // that close is not paired anyway and keeps a distance above the limit).
  bool have_previous = false;
  // nanoflann's first argument (checks) is ignored by its KD-tree; eps prunes branches that
  // cannot hold a point (1 + eps) times closer in squared distance.
  const nanoflann::SearchParams search_params(32, static_cast<float>(config.nn_eps));
  const float bound_sq =
      max_sq > 0.0 ? std::nextafter(static_cast<float>(max_sq), std::numeric_limits<float>::max())
                   : std::numeric_limits<float>::infinity();
  auto findNeighbours = [&](const Eigen::Isometry3d& X) {
    const Eigen::Matrix3f R = X.linear().cast<float>();
    const Eigen::Vector3f t = X.translation().cast<float>();
    detail::parallelFor(n, config.num_threads, 256, [&](int begin, int end, int) {
      for (int i = begin; i < end; ++i) {
        const auto k = static_cast<std::size_t>(i);
        Feature q;
        q << R * source.points_W[k] + t, src_color[k];
        NearestBelow set;
        set.sq_dist = bound_sq;
        if (have_previous) {
          set.index = nn_index[k];
          set.sq_dist = std::min(set.sq_dist, (q - impl_->features[set.index]).squaredNorm());
        }
        impl_->tree->findNeighbors(set, q.data(), search_params);
        nn_index[k] = set.index;
        nn_sq_dist[k] = set.sq_dist;
      }
    });
    have_previous = true;
  };
  // Trimming: the trim_fraction closest pairs within max_correspondence_distance_m, ordered by
  // (distance, index) so that ties are deterministic. Returns the mean joint distance [m].
  auto selectPairs = [&]() {
    ranked.clear();
    for (int i = 0; i < n; ++i) {
      const float sq = nn_sq_dist[static_cast<std::size_t>(i)];
      if (max_sq > 0.0 && sq > max_sq) continue;
      ranked.emplace_back(sq, i);
    }
    const auto keep =
        std::min(ranked.size(), static_cast<std::size_t>(std::ceil(config.trim_fraction * n)));
    std::nth_element(ranked.begin(), ranked.begin() + static_cast<std::ptrdiff_t>(keep),
                     ranked.end());
    ranked.resize(keep);
    double sum = 0.0;
    for (const auto& [sq, i] : ranked) sum += std::sqrt(static_cast<double>(sq));
    return ranked.empty() ? 0.0 : sum / static_cast<double>(ranked.size());
  };

  // §3.3.2: alternate nearest neighbours and the closed-form rigid fit until the motion or the
  // error decrease is small. The fit maps the original source points, so no error accumulates.
  Eigen::Isometry3d X = initial;
  double previous_error = std::numeric_limits<double>::infinity();
  for (int iter = 0; iter < config.max_iterations; ++iter) {
    findNeighbours(X);
    const double mean_error_m = selectPairs();
    if (ranked.size() < 3) {
      result.message =
          "only " + std::to_string(ranked.size()) + " pair(s) within max_correspondence_distance_m";
      break;
    }
    if (config.min_error_decrease_m > 0.0 &&
        previous_error - mean_error_m < config.min_error_decrease_m) {
      result.converged = true;
      break;
    }
    previous_error = mean_error_m;
    pair_target.clear();
    pair_source.clear();
    for (const auto& [sq, i] : ranked) {
      pair_target.push_back(impl_->points[nn_index[static_cast<std::size_t>(i)]]);
      pair_source.push_back(source.points_W[static_cast<std::size_t>(i)]);
    }
    const RigidFitResult fit = fitRigidTransform(std::span<const Eigen::Vector3f>(pair_target),
                                                 std::span<const Eigen::Vector3f>(pair_source));
    if (!fit.valid) {
      result.message = "rigid fit failed: " + fit.message;
      break;
    }
    const Eigen::Isometry3d step = fit.X_AB * X.inverse();
    X = fit.X_AB;
    ++result.iterations;
    const double step_rad = Eigen::AngleAxisd(step.linear()).angle();
    if (step_rad < config.rotation_eps_rad &&
        step.translation().norm() < config.translation_eps_m) {
      result.converged = true;
      break;
    }
  }
  if (!result.converged && result.message.empty()) {
    result.message =
        "no convergence within max_iterations = " + std::to_string(config.max_iterations);
  }

  // Match statistics at the final pose (§3.3.4 checks them).
  result.X_target_source = X;
  findNeighbours(X);
  result.mean_joint_error_m = selectPairs();
  result.num_inliers = static_cast<int>(ranked.size());
  const double max_color_m = std::hypot(config.color_distance_m, config.brightness_distance_m);
  double sum_cart = 0.0, sum_color = 0.0;
  for (const auto& [sq, i] : ranked) {
    const Index j = nn_index[static_cast<std::size_t>(i)];
    const Eigen::Vector3f p =
        (X * source.points_W[static_cast<std::size_t>(i)].cast<double>()).cast<float>();
    sum_cart += (p - impl_->points[j]).norm();
    sum_color += (src_color[static_cast<std::size_t>(i)] - impl_->features[j].tail<4>()).norm();
  }
  if (!ranked.empty()) {
    result.mean_cartesian_error_m = sum_cart / static_cast<double>(ranked.size());
    result.mean_color_error =
        max_color_m > 0.0 ? sum_color / static_cast<double>(ranked.size()) / max_color_m : 0.0;
  }
  return result;
}

ColoredIcpResult alignColoredIcp(const PointCloud& source, const PointCloud& target,
                                 const Eigen::Isometry3d& initial, const ColoredIcpConfig& config) {
  const ColoredIcpTarget tree(target, config);
  return tree.align(source, initial, config);
}

}  // namespace nudge
