#include "nudge/segmentation/relocalizer.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/geometry/kdtree.hpp"
#include "nudge/geometry/parallel.hpp"
#include "nudge/segmentation/verification.hpp"

namespace nudge {
namespace {

/// Histogram bin of an RGB colour: hue x saturation for coloured pixels, brightness bins after
/// them for grey or dark ones (whose hue is noise).
int colorBin(const Rgb8& rgb, const RelocalizerConfig& c) {
  const double r = rgb[0] / 255.0, g = rgb[1] / 255.0, b = rgb[2] / 255.0;
  const double v = std::max({r, g, b});
  const double mn = std::min({r, g, b});
  const double s = v > 0.0 ? (v - mn) / v : 0.0;
  if (v < c.min_value || s < c.min_saturation) {
    const int k = std::min(c.grey_bins - 1, static_cast<int>(v * c.grey_bins));
    return c.hue_bins * c.saturation_bins + k;
  }
  double h;  // hue in [0, 6)
  const double d = v - mn;
  if (v == r)
    h = std::fmod((g - b) / d + 6.0, 6.0);
  else if (v == g)
    h = (b - r) / d + 2.0;
  else
    h = (r - g) / d + 4.0;
  const int hb = std::min(c.hue_bins - 1, static_cast<int>(h / 6.0 * c.hue_bins));
  const double s01 = (s - c.min_saturation) / (1.0 - c.min_saturation);
  const int sb = std::clamp(static_cast<int>(s01 * c.saturation_bins), 0, c.saturation_bins - 1);
  return hb * c.saturation_bins + sb;
}

/// One candidate window of the global search.
struct Window {
  double score = -1.0;
  double u = 0.0, v = 0.0;  ///< centre [full-resolution px]
  double half_size_px = 0.0;
  Eigen::Vector3d center_W = Eigen::Vector3d::Zero();
};

/// Rotation by `angle` about the world z axis through `pivot`, then the pivot moved to `to`.
Eigen::Isometry3d startPose(const Eigen::Vector3d& pivot, const Eigen::Vector3d& to, double angle) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  X.translation() = to - X.linear() * pivot;
  return X;
}

}  // namespace

std::string RelocalizerConfig::validate() const {
  std::ostringstream e;
  const std::string icp_err = icp.validate();
  if (!icp_err.empty())
    e << "icp." << icp_err;
  else if (search_max_iterations < 1)
    e << "search_max_iterations = " << search_max_iterations << " must be >= 1";
  else if (!(rotation_prior_m_per_rad >= 0.0))
    e << "rotation_prior_m_per_rad = " << rotation_prior_m_per_rad << " must be >= 0";
  else if (search_coarse_iterations < 1)
    e << "search_coarse_iterations = " << search_coarse_iterations << " must be >= 1";
  else if (search_keep < 1)
    e << "search_keep = " << search_keep << " must be >= 1";
  else if (search_max_points < 3)
    e << "search_max_points = " << search_max_points << " must be >= 3";
  else if (search_coarse_stride < 1)
    e << "search_coarse_stride = " << search_coarse_stride << " must be >= 1";
  else if (!(static_max_cartesian_error_m >= 0.0))
    e << "static_max_cartesian_error_m = " << static_max_cartesian_error_m << " must be >= 0";
  else if (!(static_max_color_error >= 0.0))
    e << "static_max_color_error = " << static_max_color_error << " must be >= 0";
  else if (!(static_max_motion_m >= 0.0))
    e << "static_max_motion_m = " << static_max_motion_m << " must be >= 0";
  else if (hue_bins < 1)
    e << "hue_bins = " << hue_bins << " must be >= 1";
  else if (saturation_bins < 1)
    e << "saturation_bins = " << saturation_bins << " must be >= 1";
  else if (grey_bins < 1)
    e << "grey_bins = " << grey_bins << " must be >= 1";
  else if (!(min_saturation >= 0.0 && min_saturation < 1.0))
    e << "min_saturation = " << min_saturation << " must be in [0, 1)";
  else if (!(min_value >= 0.0 && min_value < 1.0))
    e << "min_value = " << min_value << " must be in [0, 1)";
  else if (window_scales.empty())
    e << "window_scales must not be empty";
  else if (std::any_of(window_scales.begin(), window_scales.end(),
                       [](double s) { return !(s > 0.0); }))
    e << "window_scales must all be > 0";
  else if (!(window_step_fraction > 0.0 && window_step_fraction <= 1.0))
    e << "window_step_fraction = " << window_step_fraction << " must be in (0, 1]";
  else if (!(min_window_valid_fraction >= 0.0 && min_window_valid_fraction <= 1.0))
    e << "min_window_valid_fraction = " << min_window_valid_fraction << " must be in [0, 1]";
  else if (!(unchanged_window_weight >= 0.0 && unchanged_window_weight <= 1.0))
    e << "unchanged_window_weight = " << unchanged_window_weight << " must be in [0, 1]";
  else if (max_windows < 0)
    e << "max_windows = " << max_windows << " must be >= 0";
  else if (num_orientations < 1)
    e << "num_orientations = " << num_orientations << " must be >= 1";
  else if (std::any_of(push_offsets_m.begin(), push_offsets_m.end(),
                       [](double d) { return !std::isfinite(d); }))
    e << "push_offsets_m must be finite";
  else if (!(refine_max_distance_m > 0.0))
    e << "refine_max_distance_m = " << refine_max_distance_m << " must be > 0";
  else if (!(refine_trim_fraction > 0.0 && refine_trim_fraction <= 1.0))
    e << "refine_trim_fraction = " << refine_trim_fraction << " must be in (0, 1]";
  else if (refine_rounds < 0)
    e << "refine_rounds = " << refine_rounds << " must be >= 0";
  else if (!(search_coarse_nn_eps >= 0.0 && std::isfinite(search_coarse_nn_eps)))
    e << "search_coarse_nn_eps = " << search_coarse_nn_eps << " must be finite and >= 0";
  else if (num_finalists < 1)
    e << "num_finalists = " << num_finalists << " must be >= 1";
  else if (min_inliers < 3)
    e << "min_inliers = " << min_inliers << " must be >= 3";
  else if (num_threads < 0)
    e << "num_threads = " << num_threads << " must be >= 0";
  return e.str();
}

RelocalizationResult relocalize(const PointCloud& hypothesis_old, const OrganizedCloud& scene_new,
                                const ColoredIcpTarget& target_new, const cv::Mat& changed_mask,
                                const Eigen::Vector3d& push_direction_W,
                                const RelocalizerConfig& config, Rng& rng,
                                const KdTree3f* scene_tree_new,
                                const ColoredIcpResult* at_old_pose) {
  const std::string err = config.validate();
  NUDGE_CHECK(err.empty(), "RelocalizerConfig: ", err);
  NUDGE_CHECK(!hypothesis_old.empty(), "relocalize: empty hypothesis");
  NUDGE_CHECK(target_new.size() == scene_new.cloud.size(), "relocalize: target_new has ",
              target_new.size(), " points but scene_new.cloud ", scene_new.cloud.size(),
              " (build it from scene_new.cloud)");
  NUDGE_CHECK(!scene_tree_new || scene_tree_new->size() == scene_new.cloud.size(),
              "relocalize: scene_tree_new has ", scene_tree_new ? scene_tree_new->size() : 0,
              " points but scene_new.cloud ", scene_new.cloud.size());
  const CameraModel& cam = scene_new.camera;
  NUDGE_CHECK(changed_mask.type() == CV_8UC1 && changed_mask.cols == cam.width &&
                  changed_mask.rows == cam.height,
              "relocalize: changed_mask must be CV_8UC1 of ", cam.width, "x", cam.height, ", got ",
              changed_mask.cols, "x", changed_mask.rows, " type ", changed_mask.type());
  NUDGE_CHECK(push_direction_W.allFinite(), "relocalize: push_direction_W is not finite");

  RelocalizationResult out;
  const int n = static_cast<int>(hypothesis_old.size());
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : hypothesis_old.points_W) centroid += p.cast<double>();
  centroid /= n;

  // 1. ICP from the old pose (§3.3.3 "first the old object position is checked").
  ColoredIcpResult at_old;
  if (config.check_old_pose) {
    at_old = at_old_pose != nullptr
                 ? *at_old_pose
                 : target_new.align(hypothesis_old, Eigen::Isometry3d::Identity(), config.icp);
    out.starts_tried = 1;
  }
  const double old_motion = (at_old.X_target_source * centroid - centroid).norm();
  if (config.check_old_pose && at_old.num_inliers >= config.min_inliers &&
      at_old.mean_cartesian_error_m <= config.static_max_cartesian_error_m &&
      at_old.mean_color_error <= config.static_max_color_error &&
      old_motion <= config.static_max_motion_m) {
    out.found = true;
    out.X_new_old = at_old.X_target_source;
    out.mean_cartesian_error_m = at_old.mean_cartesian_error_m;
    out.mean_color_error = at_old.mean_color_error;
    out.num_inliers = at_old.num_inliers;
    std::ostringstream m;
    m << "good match at the old pose (moved " << old_motion << " m): the object did not move";
    out.message = m.str();
    return out;
  }

  // 2a. Colour histogram of the hypothesis (hue-saturation plus grey levels), normalized.
  const int num_bins = config.hue_bins * config.saturation_bins + config.grey_bins;
  std::vector<double> q(num_bins, 0.0);
  for (const Rgb8& c : hypothesis_old.colors) q[colorBin(c, config)] += 1.0;
  for (double& x : q) x /= n;
  const double q_max = *std::max_element(q.begin(), q.end());

  // 2b. Projected size of the hypothesis in the new camera: its 10-90 % pixel range (robust to a
  // few stray points).
  std::vector<double> us, vs;
  const Eigen::Isometry3d X_CW = scene_new.X_WC.inverse();
  for (const auto& p : hypothesis_old.points_W) {
    const auto uv = cam.project(X_CW * p.cast<double>());
    if (!uv) continue;
    us.push_back(uv->x());
    vs.push_back(uv->y());
  }
  std::vector<Window> windows;
  const int grid_w = scene_new.width, grid_h = scene_new.height, stride = scene_new.stride;
  if (us.size() >= 3 && config.max_windows > 0) {
    auto range = [](std::vector<double>& x) {
      std::sort(x.begin(), x.end());
      const auto at = [&](double f) { return x[static_cast<std::size_t>(f * (x.size() - 1))]; };
      return at(0.9) - at(0.1);
    };
    const double bw_px = std::max(8.0, range(us) / 0.8), bh_px = std::max(8.0, range(vs) / 0.8);

    // Per-cell bin and changed flag on the organized grid (-1 = no valid point).
    std::vector<int> cell_bin(static_cast<std::size_t>(grid_w) * grid_h, -1);
    std::vector<unsigned char> cell_changed(cell_bin.size(), 0);
    for (int row = 0; row < grid_h; ++row)
      for (int col = 0; col < grid_w; ++col) {
        const std::size_t k = static_cast<std::size_t>(row) * grid_w + col;
        const int idx = scene_new.index[k];
        if (idx < 0) continue;
        cell_bin[k] = colorBin(scene_new.cloud.colors[idx], config);
        cell_changed[k] = changed_mask.at<unsigned char>(std::min(row * stride, cam.height - 1),
                                                         std::min(col * stride, cam.width - 1))
                              ? 1
                              : 0;
      }

    // 2c. Regular windowing on several scales over the whole image; scores per window slot.
    struct Layout {
      int ww, wh, step, inner, nx, ny;
    };
    std::vector<Layout> layouts;
    std::vector<int> first_slot{0};
    for (double s : config.window_scales) {
      Layout L;
      L.ww = std::max(3, static_cast<int>(std::lround(s * bw_px / stride)));
      L.wh = std::max(3, static_cast<int>(std::lround(s * bh_px / stride)));
      L.ww = std::min(L.ww, grid_w);
      L.wh = std::min(L.wh, grid_h);
      L.step = std::max(1, static_cast<int>(config.window_step_fraction * std::min(L.ww, L.wh)));
      L.inner = std::max(1, std::min(L.ww, L.wh) / 24);  // <= ~24x24 samples per window
      L.nx = (grid_w - L.ww) / L.step + 1;
      L.ny = (grid_h - L.wh) / L.step + 1;
      layouts.push_back(L);
      first_slot.push_back(first_slot.back() + L.nx * L.ny);
    }
    std::vector<Window> all(static_cast<std::size_t>(first_slot.back()));
    detail::parallelFor(first_slot.back(), config.num_threads, 64, [&](int begin, int end, int) {
      std::vector<double> hist(num_bins);
      for (int slot = begin; slot < end; ++slot) {
        const int li = static_cast<int>(
            std::upper_bound(first_slot.begin(), first_slot.end(), slot) - first_slot.begin() - 1);
        const Layout& L = layouts[li];
        const int local = slot - first_slot[li];
        const int c0 = (local % L.nx) * L.step, r0 = (local / L.nx) * L.step;
        std::fill(hist.begin(), hist.end(), 0.0);
        int samples = 0, valid = 0, changed = 0;
        Eigen::Vector3d sum_p = Eigen::Vector3d::Zero();
        double sum_w = 0.0;
        for (int r = r0; r < r0 + L.wh; r += L.inner)
          for (int c = c0; c < c0 + L.ww; c += L.inner) {
            ++samples;
            const std::size_t k = static_cast<std::size_t>(r) * grid_w + c;
            if (cell_bin[k] < 0) continue;
            ++valid;
            hist[cell_bin[k]] += 1.0;
            changed += cell_changed[k];
            // Back-projected hypothesis histogram weights the 3-D centre towards the object.
            const double w =
                q[cell_bin[k]] / q_max * (cell_changed[k] ? 1.0 : config.unchanged_window_weight);
            sum_p += w * scene_new.cloud.points_W[scene_new.index[k]].cast<double>();
            sum_w += w;
          }
        Window& win = all[slot];
        if (valid < config.min_window_valid_fraction * samples || sum_w <= 0.0) continue;
        double bc = 0.0;  // Bhattacharyya coefficient of the normalized histograms
        for (int b = 0; b < num_bins; ++b) bc += std::sqrt(q[b] * hist[b] / valid);
        const double f_changed = static_cast<double>(changed) / valid;
        win.score = bc * (config.unchanged_window_weight +
                          (1.0 - config.unchanged_window_weight) * f_changed);
        win.u = (c0 + 0.5 * L.ww) * stride;
        win.v = (r0 + 0.5 * L.wh) * stride;
        win.half_size_px = 0.5 * std::min(L.ww, L.wh) * stride;
        win.center_W = sum_p / sum_w;
      }
    });

    // 2d. Best windows, non-maximum suppression (deterministic order: score, then slot).
    std::vector<int> order(all.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(),
                     [&](int a, int b) { return all[a].score > all[b].score; });
    for (int k : order) {
      if (all[k].score <= 0.0 || static_cast<int>(windows.size()) >= config.max_windows) break;
      const bool near = std::any_of(windows.begin(), windows.end(), [&](const Window& w) {
        return std::hypot(w.u - all[k].u, w.v - all[k].v) <
               std::max(w.half_size_px, all[k].half_size_px);
      });
      if (!near) windows.push_back(all[k]);
    }
  }

  // 2e. Start poses: window centres and push-biased positions, each in several orientations.
  std::vector<Eigen::Vector3d> positions;
  for (const Window& w : windows) positions.push_back(w.center_W);
  Eigen::Vector3d push_h(push_direction_W.x(), push_direction_W.y(), 0.0);
  if (push_h.norm() > 1e-9) {
    push_h.normalize();
    for (double d : config.push_offsets_m) positions.push_back(centroid + d * push_h);
  }
  std::vector<Eigen::Isometry3d> starts;
  for (const Eigen::Vector3d& to : positions)
    for (int k = 0; k < config.num_orientations; ++k)
      starts.push_back(startPose(centroid, to, 2.0 * M_PI * k / config.num_orientations));

  // Search subset drawn before the parallel loop (STYLE.md §8).
  PointCloud search_cloud = hypothesis_old;
  if (n > config.search_max_points) {
    std::vector<int> idx(n);
    std::iota(idx.begin(), idx.end(), 0);
    for (int i = 0; i < config.search_max_points; ++i)  // partial Fisher-Yates
      std::swap(idx[i], idx[i + static_cast<int>(rng.index(static_cast<std::uint64_t>(n - i)))]);
    idx.resize(config.search_max_points);
    std::sort(idx.begin(), idx.end());
    search_cloud = hypothesis_old.subset(idx);
  }
  ColoredIcpConfig search_icp = config.icp;
  search_icp.max_iterations = config.search_max_iterations;
  search_icp.num_threads = 1;

  // 2f. Parallel ICP over the starts, one result slot each; the old-pose result competes too.
  // Coarse to fine: every start runs search_coarse_iterations against the scene thinned to every
  // search_coarse_stride-th grid cell; the search_keep best distinct ones (by mean joint error,
  // ties by index) go on against the whole scene to search_max_iterations from where they
  // stopped. A start far from its object queries neighbours several cm away, and the KD-tree
  // search visits every cell within that distance: on the thinned scene there are ~stride^2 times
  // fewer, while the ranking of the starts stays (push_analysis_bench, YCB heap 1: the same
  // motions at 1/3 of the cost).
  std::optional<ColoredIcpTarget> thinned;
  if (config.search_coarse_stride > 1) {
    std::vector<int> cells;
    for (int row = 0; row < grid_h; row += config.search_coarse_stride)
      for (int col = 0; col < grid_w; col += config.search_coarse_stride)
        if (const int i = scene_new.at(col, row); i >= 0) cells.push_back(i);
    thinned.emplace(scene_new.cloud.subset(cells), config.icp);
  }
  const ColoredIcpTarget& coarse_target = thinned ? *thinned : target_new;
  // Two poses are the same when they place the centroid within 1 cm and differ by < 10 deg.
  auto samePose = [&](const Eigen::Isometry3d& A, const Eigen::Isometry3d& B) {
    return (A * centroid - B * centroid).norm() < 0.01 &&
           Eigen::AngleAxisd(A.linear().transpose() * B.linear()).angle() < 10.0 * M_PI / 180.0;
  };
  std::vector<ColoredIcpResult> results(starts.size());
  std::vector<int> alive(starts.size());
  std::iota(alive.begin(), alive.end(), 0);
  // Runs `icp` against `against` for every alive start, from its start pose or where it stopped.
  // Items of unequal cost (a start near its object converges early), hence dynamic scheduling;
  // each writes its own slot, so the result does not depend on the threads.
  auto runStage = [&](const ColoredIcpTarget& against, const ColoredIcpConfig& icp, bool from_start,
                      bool skip_converged) {
    detail::parallelForDynamic(static_cast<int>(alive.size()), config.num_threads, [&](int k) {
      const int s = alive[static_cast<std::size_t>(k)];
      if (skip_converged && results[s].converged) return;
      results[s] =
          against.align(search_cloud, from_start ? starts[s] : results[s].X_target_source, icp);
    });
  };
  ColoredIcpConfig coarse_icp = search_icp;
  coarse_icp.max_iterations = std::min(config.search_coarse_iterations, search_icp.max_iterations);
  if (coarse_icp.max_iterations < search_icp.max_iterations)
    coarse_icp.nn_eps = config.search_coarse_nn_eps;
  runStage(coarse_target, coarse_icp, true, false);
  if (coarse_icp.max_iterations < search_icp.max_iterations) {
    // The search_keep best; a start that ended within 1 cm and 10 deg of a better one would go
    // on to the same result, so the next distinct one takes its place.
    std::stable_sort(alive.begin(), alive.end(), [&](int a, int b) {
      const bool va = results[a].num_inliers >= 3, vb = results[b].num_inliers >= 3;
      if (va != vb) return va;
      return results[a].mean_joint_error_m < results[b].mean_joint_error_m;
    });
    std::vector<int> kept;
    for (int s : alive) {
      if (static_cast<int>(kept.size()) >= config.search_keep) break;
      if (std::none_of(kept.begin(), kept.end(), [&](int k) {
            return samePose(results[k].X_target_source, results[s].X_target_source);
          }))
        kept.push_back(s);
    }
    alive = std::move(kept);
    ColoredIcpConfig fine_icp = search_icp;
    fine_icp.max_iterations = search_icp.max_iterations - coarse_icp.max_iterations;
    // Converged on the thinned scene is not converged on the whole one.
    runStage(target_new, fine_icp, false, !thinned.has_value());
  }
  out.starts_tried += static_cast<int>(starts.size());
  // The old-pose start, scored on the same subset so that the errors compare (index -1).
  const ColoredIcpResult old_on_subset =
      config.check_old_pose ? target_new.align(search_cloud, at_old.X_target_source, search_icp)
                            : ColoredIcpResult{};
  struct Ranked {
    double error;
    int start;
    Eigen::Isometry3d X;
  };
  std::vector<Ranked> ranked;
  if (config.check_old_pose && old_on_subset.num_inliers >= 3)
    ranked.push_back({old_on_subset.mean_joint_error_m, -1, old_on_subset.X_target_source});
  const int min_pairs = std::min(config.min_inliers, static_cast<int>(search_cloud.size()));
  for (int s = 0; s < static_cast<int>(results.size()); ++s)
    if (results[s].num_inliers >= min_pairs)
      ranked.push_back({results[s].mean_joint_error_m, s, results[s].X_target_source});
  // Best by mean joint error; ties by start index (deterministic).
  std::sort(ranked.begin(), ranked.end(), [](const Ranked& a, const Ranked& b) {
    return a.error != b.error ? a.error < b.error : a.start < b.start;
  });
  // The best few distinct poses (centroids > 1 cm or rotations > 10 deg apart) go on.
  std::vector<Ranked> finalists;
  for (const Ranked& r : ranked) {
    if (static_cast<int>(finalists.size()) >= config.num_finalists) break;
    const bool same = std::any_of(finalists.begin(), finalists.end(),
                                  [&](const Ranked& f) { return samePose(r.X, f.X); });
    if (!same) finalists.push_back(r);
  }
  if (finalists.empty()) finalists.push_back({0.0, -1, at_old.X_target_source});

  // 3. Refinement of each finalist: drop points still far from a matching scene point, re-run
  // (trimmed) ICP on the rest. Finalists are compared on all hypothesis points by the mean joint
  // distance truncated at refine_max_distance_m, which is fair across different kept subsets.
  std::optional<KdTree3f> own_tree;
  if (!scene_tree_new) own_tree.emplace(scene_new.cloud.points_W);
  const KdTree3f& scene_tree = scene_tree_new ? *scene_tree_new : *own_tree;
  VerificationConfig match_config;
  match_config.color_distance_m = config.icp.color_distance_m;
  match_config.brightness_distance_m = config.icp.brightness_distance_m;
  ColoredIcpConfig refine_icp = config.icp;
  refine_icp.max_correspondence_distance_m = config.refine_max_distance_m;
  refine_icp.trim_fraction = config.refine_trim_fraction;
  // The finalists are refined one after the other, each on all threads (its matches and its
  // ICP's neighbour searches split over the points): 3 finalists on 2 threads, one each, left a
  // thread idle for a third of the refinement (docs/benchmarks.md, first push).
  refine_icp.num_threads = config.num_threads;
  auto truncatedCost = [&](const Eigen::Isometry3d& X, std::vector<int>* keep) {
    const std::vector<PointMatch> m =
        matchToScene(hypothesis_old.transformed(X), scene_new.cloud, scene_tree,
                     config.refine_max_distance_m, match_config, config.num_threads);
    double cost = 0.0;
    if (keep) keep->clear();
    for (int i = 0; i < n; ++i) {
      cost += std::min(m[i].joint_m, config.refine_max_distance_m);
      if (keep && m[i].joint_m <= config.refine_max_distance_m) keep->push_back(i);
    }
    return cost / n;
  };
  struct Refined {
    Eigen::Isometry3d X;
    ColoredIcpResult icp;
    std::size_t kept = 0;
    double cost = 0.0;
  };
  std::vector<Refined> refined(finalists.size());
  for (std::size_t k = 0; k < finalists.size(); ++k) {
    Refined& f = refined[k];
    f.X = finalists[k].X;
    std::vector<int> keep;
    for (int round = 0; round < config.refine_rounds; ++round) {
      truncatedCost(f.X, &keep);
      if (static_cast<int>(keep.size()) < config.min_inliers) break;
      const ColoredIcpResult r = target_new.align(hypothesis_old.subset(keep), f.X, refine_icp);
      if (r.num_inliers < config.min_inliers) break;
      f.icp = r;
      f.kept = keep.size();
      f.X = r.X_target_source;
    }
    // A weak prior against large turns: a nearly symmetric box matches almost as well turned
    // by 180 deg, and one push rarely turns an object that far.
    f.cost = truncatedCost(f.X, nullptr) +
             config.rotation_prior_m_per_rad * Eigen::AngleAxisd(f.X.linear()).angle();
  }
  double best_cost = std::numeric_limits<double>::infinity();
  Eigen::Isometry3d X = finalists.front().X;
  ColoredIcpResult final_icp;
  std::size_t kept_size = 0;
  int best_start = finalists.front().start;
  for (std::size_t k = 0; k < finalists.size(); ++k) {
    const Refined& f = refined[k];
    if (f.icp.num_inliers >= config.min_inliers && f.cost < best_cost) {
      best_cost = f.cost;
      X = f.X;
      final_icp = f.icp;
      kept_size = f.kept;
      best_start = finalists[k].start;
    }
  }

  out.X_new_old = X;
  out.mean_cartesian_error_m = final_icp.mean_cartesian_error_m;
  out.mean_color_error = final_icp.mean_color_error;
  out.num_inliers = final_icp.num_inliers;
  out.found = final_icp.num_inliers >= config.min_inliers;
  std::ostringstream m;
  if (out.found) {
    m << "best of " << out.starts_tried << " starts: "
      << (best_start < 0 ? std::string("old pose") : "start " + std::to_string(best_start)) << " ("
      << windows.size() << " histogram windows, " << finalists.size() << " finalists), refined on "
      << kept_size << " of " << n << " points";
  } else {
    m << "no alignment with >= " << config.min_inliers << " inliers in " << out.starts_tried
      << " starts" << (final_icp.message.empty() ? "" : ": " + final_icp.message);
  }
  out.message = m.str();
  return out;
}

}  // namespace nudge
