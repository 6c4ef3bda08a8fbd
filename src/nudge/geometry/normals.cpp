#include "nudge/geometry/normals.hpp"

#include <array>
#include <cmath>
#include <memory>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/geometry/eigen33.hpp"
#include "nudge/geometry/kdtree.hpp"
#include "nudge/geometry/parallel.hpp"

namespace nudge {
namespace {

/// A neighbourhood whose second eigenvalue is below this fraction of the largest is a line (or a
/// point), whose normal is undefined: 1e-6 is a width ratio of 1/1000.
constexpr double kMinPlanarity = 1e-6;

/// The normal of a neighbourhood with covariance C at point offset q (from the viewpoint):
/// false if degenerate. Writes the unit normal facing the viewpoint and the surface variation.
template <typename S>
inline bool normalFromCovariance(const Eigen::Matrix<S, 3, 3>& C, const Eigen::Matrix<S, 3, 1>& q_view,
                                 Eigen::Vector3f& normal, float& curvature) {
  const detail::SmallestEigen3<S> e = detail::smallestEigen3(C);
  if (!e.ok || !(e.eigenvalues[1] > S(kMinPlanarity) * e.eigenvalues[2])) return false;
  Eigen::Matrix<S, 3, 1> n = e.v0;
  if (n.dot(q_view) > S(0)) n = -n;  // face the viewpoint: n . (viewpoint - p) > 0
  normal = n.template cast<float>();
  const S sum = e.eigenvalues.sum();
  curvature = sum > S(0) ? static_cast<float>(std::max(S(0), e.eigenvalues[0]) / sum) : 0.0f;
  return true;
}

/// Moments of one grid cell: sum of q (3), sum of q q^T (upper triangle, 6). No count: windows
/// never contain an invalid cell (those are borders), so a window's count is its area.
using Moments = std::array<double, 9>;

}  // namespace

std::string OrganizedNormalConfig::validate() const {
  std::ostringstream os;
  if (!(std::isfinite(radius_m) && radius_m > 0.0)) {
    os << "OrganizedNormalConfig.radius_m = " << radius_m << " must be finite and > 0";
  } else if (max_half_window < 1 || max_half_window > 200) {
    os << "OrganizedNormalConfig.max_half_window = " << max_half_window << " must be within 1..200";
  } else if (min_half_window < 1 || min_half_window > max_half_window) {
    os << "OrganizedNormalConfig.min_half_window = " << min_half_window
       << " must be within 1..max_half_window = " << max_half_window;
  } else if (!(std::isfinite(max_depth_slope) && max_depth_slope > 0.0)) {
    os << "OrganizedNormalConfig.max_depth_slope = " << max_depth_slope
       << " must be finite and > 0";
  } else if (!(std::isfinite(depth_noise_m_at_1m) && depth_noise_m_at_1m >= 0.0)) {
    os << "OrganizedNormalConfig.depth_noise_m_at_1m = " << depth_noise_m_at_1m
       << " must be finite and >= 0";
  } else if (min_points < 3) {
    os << "OrganizedNormalConfig.min_points = " << min_points << " must be >= 3";
  }
  return os.str();
}

NormalResult estimateOrganizedNormals(const OrganizedCloud& cloud,
                                      const OrganizedNormalConfig& config) {
  if (const std::string e = config.validate(); !e.empty()) {
    NUDGE_FAIL("estimateOrganizedNormals: ", e);
  }
  const int gw = cloud.width;
  const int gh = cloud.height;
  NUDGE_CHECK(gw >= 0 && gh >= 0 && cloud.index.size() == static_cast<std::size_t>(gw) * gh,
              "estimateOrganizedNormals: grid ", gw, "x", gh, " does not match its ",
              cloud.index.size(), " index entries");
  const std::size_t n_points = cloud.cloud.size();
  NormalResult result;
  result.normals_W.assign(n_points, Eigen::Vector3f::Zero());
  result.curvature.assign(n_points, 0.0f);
  if (n_points == 0) return result;

  // Points are used relative to the camera centre (a covariance does not depend on the frame's
  // rotation, and offsets of ~1 m keep the integral sums accurate); z is the depth, 0 = invalid.
  const Eigen::Vector3f origin_W = cloud.cameraOrigin_W().cast<float>();
  const Eigen::Vector3f axis_W = cloud.X_WC.linear().col(2).cast<float>();
  const std::size_t cells = static_cast<std::size_t>(gw) * gh;
  auto offset = [&](std::size_t cell) { return cloud.cloud.points_W[cloud.index[cell]] - origin_W; };
  std::vector<float> depths(cells);
  for (std::size_t c = 0; c < cells; ++c) {
    depths[c] = cloud.index[c] >= 0 ? std::max(offset(c).dot(axis_W), 1e-6f) : 0.0f;
  }
  auto depth = [&](std::size_t cell) { return depths[cell]; };

  // Border cells: invalid, or a depth jump to a 4-neighbour. Their Chebyshev distance transform
  // (two raster passes over the 8-neighbourhood, exact for that metric; capped at one more than
  // the largest window, all that matters) bounds each window so that it contains no border cell.
  const double px_per_m = cloud.camera.fx / cloud.stride;  // grid cells per metre at z = 1 m
  const auto slope_per_m = static_cast<float>(config.max_depth_slope / px_per_m);
  const auto noise = static_cast<float>(config.depth_noise_m_at_1m);
  const auto cap = static_cast<std::uint8_t>(config.max_half_window + 1);
  std::vector<std::uint8_t> dist(cells, cap);
  auto jump = [&](float za, float zb) {
    const float zm = 0.5f * (za + zb);
    return std::abs(za - zb) > slope_per_m * zm + noise * zm * zm;
  };
  for (int r = 0; r < gh; ++r) {
    const float* zr = &depths[static_cast<std::size_t>(r) * gw];
    const float* zn = zr + gw;  // the next row (read only if r + 1 < gh)
    for (int c = 0; c < gw; ++c) {
      const std::size_t a = static_cast<std::size_t>(r) * gw + c;
      if (zr[c] <= 0.0f) {
        dist[a] = 0;
        continue;
      }
      if (c + 1 < gw && zr[c + 1] > 0.0f && jump(zr[c], zr[c + 1])) dist[a] = dist[a + 1] = 0;
      if (r + 1 < gh && zn[c] > 0.0f && jump(zr[c], zn[c])) dist[a] = dist[a + gw] = 0;
    }
  }
  auto relax = [](std::uint8_t& d, std::uint8_t n) {
    if (n + 1 < d) d = static_cast<std::uint8_t>(n + 1);
  };
  for (int r = 0; r < gh; ++r) {  // forward: neighbours above and to the left
    std::uint8_t* row = &dist[static_cast<std::size_t>(r) * gw];
    const std::uint8_t* up = r > 0 ? row - gw : nullptr;
    for (int c = 0; c < gw; ++c) {
      if (c > 0) relax(row[c], row[c - 1]);
      if (up != nullptr) {
        relax(row[c], up[c]);
        if (c > 0) relax(row[c], up[c - 1]);
        if (c + 1 < gw) relax(row[c], up[c + 1]);
      }
    }
  }
  for (int r = gh - 1; r >= 0; --r) {  // backward: neighbours below and to the right
    std::uint8_t* row = &dist[static_cast<std::size_t>(r) * gw];
    const std::uint8_t* down = r + 1 < gh ? row + gw : nullptr;
    for (int c = gw - 1; c >= 0; --c) {
      if (c + 1 < gw) relax(row[c], row[c + 1]);
      if (down != nullptr) {
        relax(row[c], down[c]);
        if (c > 0) relax(row[c], down[c - 1]);
        if (c + 1 < gw) relax(row[c], down[c + 1]);
      }
    }
  }

  // Integral images of the moments, in double. A window never reaches more than max_half_window
  // rows above or below its cell, so only a ring of 2 * max_half_window + 2 integral rows is kept
  // (1.6 MB instead of 25 MB at 640x480: it stays in cache and is not page-faulted in per call).
  // Integral row k (k = 0..gh, row 0 zero) sums grid rows 0..k-1 and lives in slot k % ring.
  const int iw = gw + 1;
  const int ring = 2 * config.max_half_window + 2;
  std::vector<Moments> integral(static_cast<std::size_t>(ring) * iw);
  auto integral_row = [&](int k) { return &integral[static_cast<std::size_t>(k % ring) * iw]; };
  std::fill_n(integral_row(0), iw, Moments{});
  int rows_built = 1;  // integral rows 0 .. rows_built-1 are in the ring
  auto build_row = [&](int k) {  // integral row k from row k-1 and grid row k-1
    const Moments* above = integral_row(k - 1);
    Moments* out = integral_row(k);
    Moments row_sum{};
    out[0] = Moments{};
    const std::size_t base = static_cast<std::size_t>(k - 1) * gw;
    for (int c = 0; c < gw; ++c) {
      if (cloud.index[base + c] >= 0) {
        const Eigen::Vector3f p = offset(base + c);
        const double x = p.x(), y = p.y(), w = p.z();
        row_sum[0] += x;
        row_sum[1] += y;
        row_sum[2] += w;
        row_sum[3] += x * x;
        row_sum[4] += x * y;
        row_sum[5] += x * w;
        row_sum[6] += y * y;
        row_sum[7] += y * w;
        row_sum[8] += w * w;
      }
      for (int m = 0; m < 9; ++m) out[c + 1][m] = above[c + 1][m] + row_sum[m];
    }
  };

  // Eigen-solver batches: the covariances of up to kBatch cells are solved together with SIMD;
  // the few unreliable ones (corners, near-isotropic windows) again by the scalar solver.
  constexpr int kBatch = 64;
  detail::Eigen3Batch<kBatch> batch;
  std::array<std::size_t, kBatch> batch_cell{};
  int batch_size = 0;
  auto flush = [&]() {
    for (int k = batch_size; k < kBatch; ++k) {  // unused slots: zero matrices (degenerate)
      batch.c00[k] = batch.c01[k] = batch.c02[k] = batch.c11[k] = batch.c12[k] = batch.c22[k] = 0;
    }
    detail::smallestEigen3Batch(batch);
    for (int k = 0; k < batch_size; ++k) {
      const std::size_t a = batch_cell[k];
      const int i = cloud.index[a];
      if (batch.status[k] == 2.0f) continue;  // degenerate: no normal
      const Eigen::Vector3f q = offset(a);
      if (batch.status[k] == 1.0f) {
        Eigen::Matrix3f C;
        C << batch.c00[k], batch.c01[k], batch.c02[k], batch.c01[k], batch.c11[k], batch.c12[k],
            batch.c02[k], batch.c12[k], batch.c22[k];
        if (normalFromCovariance(C, q, result.normals_W[i], result.curvature[i])) ++result.num_valid;
        continue;
      }
      Eigen::Vector3f n(batch.nx[k], batch.ny[k], batch.nz[k]);
      if (n.dot(q) > 0.0f) n = -n;  // face the camera: n . (c_W - p_W) > 0
      result.normals_W[i] = n;
      result.curvature[i] = std::max(0.0f, batch.variation[k]);
      ++result.num_valid;
    }
    batch_size = 0;
  };

  // Per cell: window half-width from the metric radius and the border distance, covariance from
  // four integral look-ups (in double: it cancels ~1 m^2 moments down to ~1e-5 m^2).
  const auto cells_at_1m = static_cast<float>(config.radius_m * px_per_m);
  for (int r = 0; r < gh; ++r) {
    const int needed = std::min(gh, r + config.max_half_window + 1);
    while (rows_built <= needed) build_row(rows_built++);
    const std::uint8_t* dist_row = &dist[static_cast<std::size_t>(r) * gw];
    for (int c = 0; c < gw; ++c) {
      const std::size_t a = static_cast<std::size_t>(r) * gw + c;
      if (dist_row[c] < 2) continue;  // a border (invalid, jump) or next to one: h would be < 1
      const int h_metric =
          std::clamp(static_cast<int>(cells_at_1m / depth(a) + 0.5f), 1, config.max_half_window);
      const int h = std::min(h_metric, static_cast<int>(dist_row[c]) - 1);
      if (h < std::min(config.min_half_window, h_metric)) continue;
      const int r0 = std::max(0, r - h), r1 = std::min(gh, r + h + 1);
      const int c0 = std::max(0, c - h), c1 = std::min(gw, c + h + 1);
      const int count = (r1 - r0) * (c1 - c0);  // every cell of the window is valid
      if (count < config.min_points) continue;
      const Moments* top = integral_row(r0);
      const Moments* bottom = integral_row(r1);
      Moments s;
      for (int m = 0; m < 9; ++m) s[m] = bottom[c1][m] - top[c1][m] - bottom[c0][m] + top[c0][m];
      const double inv_n = 1.0 / count;
      const double mx = s[0] * inv_n, my = s[1] * inv_n, mz = s[2] * inv_n;
      const int k = batch_size++;
      batch_cell[k] = a;
      batch.c00[k] = static_cast<float>(s[3] * inv_n - mx * mx);
      batch.c01[k] = static_cast<float>(s[4] * inv_n - mx * my);
      batch.c02[k] = static_cast<float>(s[5] * inv_n - mx * mz);
      batch.c11[k] = static_cast<float>(s[6] * inv_n - my * my);
      batch.c12[k] = static_cast<float>(s[7] * inv_n - my * mz);
      batch.c22[k] = static_cast<float>(s[8] * inv_n - mz * mz);
      if (batch_size == kBatch) flush();
    }
  }
  flush();
  return result;
}

std::string KnnNormalConfig::validate() const {
  std::ostringstream os;
  if (k < 3 || k > 1000) {
    os << "KnnNormalConfig.k = " << k << " must be within 3..1000";
  } else if (!(std::isfinite(max_radius_m) && max_radius_m >= 0.0)) {
    os << "KnnNormalConfig.max_radius_m = " << max_radius_m << " must be finite and >= 0";
  } else if (viewpoint_W && !viewpoint_W->allFinite()) {
    os << "KnnNormalConfig.viewpoint_W = (" << viewpoint_W->transpose() << ") must be finite";
  } else if (num_threads < 0) {
    os << "KnnNormalConfig.num_threads = " << num_threads << " must be >= 0";
  }
  return os.str();
}

NormalResult estimateKnnNormals(const PointCloud& cloud, const KnnNormalConfig& config) {
  if (const std::string e = config.validate(); !e.empty()) NUDGE_FAIL("estimateKnnNormals: ", e);
  const int n = static_cast<int>(cloud.size());
  NormalResult result;
  result.normals_W.assign(n, Eigen::Vector3f::Zero());
  result.curvature.assign(n, 0.0f);
  if (n == 0) return result;

  const KdTree3f tree(cloud.points_W);
  const float max_sq = config.max_radius_m > 0.0
                           ? static_cast<float>(config.max_radius_m * config.max_radius_m)
                           : std::numeric_limits<float>::infinity();
  std::vector<int> valid_per_chunk(detail::resolveThreads(config.num_threads), 0);
  // Each point's normal depends only on its neighbours, so the chunking cannot change results.
  detail::parallelFor(n, config.num_threads, 2000, [&](int begin, int end, int chunk) {
    std::vector<KdNeighbor> nb;
    int valid = 0;
    for (int i = begin; i < end; ++i) {
      const Eigen::Vector3f& p = cloud.points_W[i];
      tree.knn(p, config.k, nb);
      // Covariance about the neighbourhood mean, accumulated relative to p for accuracy.
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      Eigen::Matrix3d sum_sq = Eigen::Matrix3d::Zero();
      int count = 0;
      for (const KdNeighbor& m : nb) {
        if (m.sq_dist > max_sq) break;  // sorted, nearest first
        const Eigen::Vector3d d = (cloud.points_W[m.index] - p).cast<double>();
        sum += d;
        sum_sq.noalias() += d * d.transpose();
        ++count;
      }
      if (count < 3) continue;
      const Eigen::Vector3d mean = sum / count;
      const Eigen::Matrix3d C = sum_sq / count - mean * mean.transpose();
      const Eigen::Vector3d q_view =
          config.viewpoint_W ? Eigen::Vector3d(p.cast<double>() - *config.viewpoint_W)
                             : Eigen::Vector3d::Zero();
      if (normalFromCovariance(C, q_view, result.normals_W[i], result.curvature[i])) ++valid;
    }
    valid_per_chunk[chunk] = valid;
  });
  for (const int v : valid_per_chunk) result.num_valid += v;
  return result;
}

}  // namespace nudge
