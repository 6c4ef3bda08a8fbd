#include "nudge/recognition/localizer.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/geometry/normals.hpp"
#include "nudge/geometry/parallel.hpp"
#include "nudge/hypotheses/height_filter.hpp"
#include "nudge/segmentation/verification.hpp"

namespace nudge {
namespace {

/// Mean of the points of a non-empty cloud.
Eigen::Vector3d centroid(const PointCloud& points) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : points.points_W) c += p.cast<double>();
  return c / static_cast<double>(points.size());
}

/// The resting states to try view `k` in (header, LocalizerConfig::try_resting_states): the
/// rigid maps of its points (learning W) to where they were at view j, X_MV_j^-1 X_MV_k, for every
/// view j with a known transform, identity first; states whose up direction (world z pulled back
/// into the view) lies within min_resting_state_tilt_rad of one already listed are the same state
/// turned about the vertical, which the search covers.
std::vector<Eigen::Isometry3d> restingStates(const ObjectModel& model, int k,
                                             const LocalizerConfig& config) {
  std::vector<Eigen::Isometry3d> states{Eigen::Isometry3d::Identity()};
  const ObjectView& vk = model.views[static_cast<std::size_t>(k)];
  if (!config.try_resting_states || !vk.transform_known) return states;
  std::vector<Eigen::Vector3d> ups{Eigen::Vector3d::UnitZ()};
  for (const ObjectView& vj : model.views) {
    if (!vj.transform_known) continue;
    const Eigen::Isometry3d X = vj.X_MV.inverse() * vk.X_MV;
    const Eigen::Vector3d up = X.linear().transpose() * Eigen::Vector3d::UnitZ();
    bool known = false;
    for (const Eigen::Vector3d& u : ups)
      known = known || std::acos(std::clamp(u.dot(up), -1.0, 1.0)) < config.min_resting_state_tilt_rad;
    if (known) continue;
    ups.push_back(up);
    states.push_back(X);
  }
  return states;
}

/// The view `points` tipped onto a side: turned by +-90 deg about each of its horizontal
/// principal axes, through its centroid (header, LocalizerConfig::try_tipped_states).
std::vector<Eigen::Isometry3d> tippedStates(const PointCloud& points) {
  const Eigen::Vector3d c = centroid(points);
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& p : points.points_W) {
    const Eigen::Vector2d d = p.cast<double>().head<2>() - c.head<2>();
    cov += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
  std::vector<Eigen::Isometry3d> out;
  for (int a = 0; a < 2; ++a) {
    const Eigen::Vector3d axis(eig.eigenvectors()(0, a), eig.eigenvectors()(1, a), 0.0);
    for (double angle : {M_PI / 2, -M_PI / 2}) {
      Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
      X.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
      X.translation() = c - X.linear() * c;
      out.push_back(X);
    }
  }
  return out;
}

}  // namespace

std::string LocalizerConfig::validate() const {
  std::ostringstream e;
  if (std::string c = cloud.validate(); !c.empty())
    e << "cloud." << c;
  else if (std::string s = search.validate(); !s.empty())
    e << "search." << s;
  else if (!(max_match_distance_m > 0.0))
    e << "max_match_distance_m = " << max_match_distance_m << " must be > 0";
  else if (!(match_brightness_distance_m >= 0.0))
    e << "match_brightness_distance_m = " << match_brightness_distance_m << " must be >= 0";
  else if (!(occlusion_margin_m > 0.0))
    e << "occlusion_margin_m = " << occlusion_margin_m << " must be > 0";
  else if (!(min_visible_fraction >= 0.0 && min_visible_fraction <= 1.0))
    e << "min_visible_fraction = " << min_visible_fraction << " must be in [0, 1]";
  else if (std::isnan(below_support_margin_m))
    e << "below_support_margin_m must not be NaN (negative disables the support test)";
  else if (!(inside_depth_m >= 0.0 && inside_depth_m <= 0.1))
    e << "inside_depth_m = " << inside_depth_m << " must be in [0, 0.1]";
  else if (!(back_facing_cos >= -1.0 && back_facing_cos <= 1.0))
    e << "back_facing_cos = " << back_facing_cos << " must be in [-1, 1]";
  else if (!(accept_max_error_m >= 0.0))
    e << "accept_max_error_m = " << accept_max_error_m << " must be >= 0";
  else if (!(min_resting_state_tilt_rad > 0.0 && min_resting_state_tilt_rad <= M_PI))
    e << "min_resting_state_tilt_rad = " << min_resting_state_tilt_rad << " must be in (0, pi]";
  else if (tipped_windows < 1)
    e << "tipped_windows = " << tipped_windows << " must be >= 1";
  else if (max_view_points < min_view_points)
    e << "max_view_points = " << max_view_points << " must be >= min_view_points ("
      << min_view_points << ")";
  else if (min_view_points < 3)
    e << "min_view_points = " << min_view_points << " must be >= 3";
  return e.str();
}

LocalizationScene::LocalizationScene(const RgbdFrame& frame, const LocalizerConfig& config) {
  const std::string err = config.validate();
  NUDGE_CHECK(err.empty(), "LocalizerConfig: ", err);
  cloud_ = makeOrganizedCloud(frame, config.cloud);
  target_ = std::make_unique<ColoredIcpTarget>(cloud_.cloud, config.search.icp);
  tree_ = std::make_unique<KdTree3f>(cloud_.cloud.points_W);
  // Camera-frame depth per grid cell, for the occlusion test of matchError().
  depth_.assign(static_cast<std::size_t>(cloud_.width) * cloud_.height, 0.0f);
  const Eigen::Isometry3f X_CW = cloud_.X_WC.inverse().cast<float>();
  for (std::size_t k = 0; k < depth_.size(); ++k)
    if (cloud_.index[k] >= 0) depth_[k] = (X_CW * cloud_.cloud.points_W[cloud_.index[k]]).z();
  if (config.below_support_margin_m >= 0.0) {
    const SupportPlaneFit support = frameSupportPlane(frame);
    if (support.valid) support_plane_W_ = support.plane_W;
  }
}

double matchError(const PointCloud& points_W, const LocalizationScene& scene,
                  const LocalizerConfig& config, double* visible_fraction) {
  const std::size_t n = points_W.size();
  if (visible_fraction) *visible_fraction = 0.0;
  if (n == 0 || scene.cloud().cloud.empty()) return config.max_match_distance_m;
  const OrganizedCloud& oc = scene.cloud();
  VerificationConfig match_config;
  match_config.color_distance_m = config.search.icp.color_distance_m;
  match_config.brightness_distance_m = config.match_brightness_distance_m;
  const std::vector<PointMatch> m =
      matchToScene(points_W, oc.cloud, scene.tree(), config.max_match_distance_m, match_config,
                   config.search.num_threads);
  const Eigen::Isometry3d X_CW = oc.X_WC.inverse();
  const Eigen::Vector3d camera_W = oc.X_WC.translation();
  const Eigen::Vector4d& support = scene.supportPlane();
  const bool test_support = config.below_support_margin_m >= 0.0 && !support.isZero();
  double cost = 0.0;
  std::size_t counted = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p_W = points_W.points_W[i].cast<double>();
    Eigen::Vector3d inside_W = p_W;
    if (points_W.hasNormals())
      inside_W -= config.inside_depth_m * points_W.normals_W[i].cast<double>();
    if (test_support &&
        support.head<3>().dot(inside_W) + support[3] < -config.below_support_margin_m) {
      ++counted;  // inside the table: contradiction, seen or not
      cost += config.max_match_distance_m;
      continue;
    }
    const Eigen::Vector3d p_C = X_CW * p_W;
    const auto uv = oc.camera.project(p_C);
    if (!uv || !oc.camera.contains(*uv)) continue;  // outside the new image: unknown
    const int col = std::clamp(static_cast<int>(std::lround(uv->x() / oc.stride)), 0, oc.width - 1);
    const int row =
        std::clamp(static_cast<int>(std::lround(uv->y() / oc.stride)), 0, oc.height - 1);
    const double z_scene = scene.depthAt(col, row);
    if (z_scene <= 0.0) continue;                                 // no depth there: unknown
    if (p_C.z() > z_scene + config.occlusion_margin_m) continue;  // hidden
    if (p_C.z() < z_scene - config.occlusion_margin_m) {  // in free space: contradiction
      ++counted;
      cost += config.max_match_distance_m;
      continue;
    }
    if (points_W.hasNormals()) {  // facing away: hidden by the object's own body
      const Eigen::Vector3d to_camera = (camera_W - p_W).normalized();
      if (points_W.normals_W[i].cast<double>().dot(to_camera) < config.back_facing_cos) continue;
    }
    ++counted;
    cost += std::min(m[i].joint_m, config.max_match_distance_m);
  }
  const double fraction = static_cast<double>(counted) / n;
  if (visible_fraction) *visible_fraction = fraction;
  if (counted == 0 || fraction < config.min_visible_fraction) return config.max_match_distance_m;
  return cost / counted;
}

ViewMatch localizeView(const ObjectModel& model, int view, const LocalizationScene& scene,
                       const LocalizerConfig& config) {
  const std::string err = config.validate();
  NUDGE_CHECK(err.empty(), "LocalizerConfig: ", err);
  NUDGE_CHECK(view >= 0 && view < static_cast<int>(model.views.size()), "localizeView: view ", view,
              " out of range (model has ", model.views.size(), ")");
  const ObjectView& v = model.views[view];
  ViewMatch out;
  out.view = view;
  out.error_m = config.max_match_distance_m;
  if (static_cast<int>(v.points_W.size()) < config.min_view_points) {
    out.message = "view has " + std::to_string(v.points_W.size()) + " points, fewer than " +
                  std::to_string(config.min_view_points);
    return out;
  }
  // One search per resting state of the object seen while learning (restingStates()) and per
  // tipped state (tippedStates(), in fewer windows); the least match error wins.
  const cv::Mat all_changed(scene.cloud().camera.height, scene.cloud().camera.width, CV_8UC1,
                            cv::Scalar(255));
  // The view's normals, facing its camera, for the test against the support (matchError()).
  PointCloud view_points = v.points_W;
  if (config.view_normals) {
    KnnNormalConfig normal_config;
    normal_config.viewpoint_W = v.X_WC.translation();
    normal_config.max_radius_m = 0.02;
    normal_config.num_threads = config.search.num_threads;
    view_points.normals_W = estimateKnnNormals(view_points, normal_config).normals_W;
  }
  std::vector<Eigen::Isometry3d> states = restingStates(model, view, config);
  const std::size_t num_resting = states.size();
  if (config.try_tipped_states)
    for (const Eigen::Isometry3d& X : tippedStates(v.points_W)) states.push_back(X);
  RelocalizerConfig tipped_search = config.search;
  tipped_search.max_windows = std::min(tipped_search.max_windows, config.tipped_windows);
  // Fewer windows, fewer starts: keep the same share of them after the coarse iterations (16 of
  // 64 starts in 8 windows -> 4 of 16 in 2), else every tipped start runs all its iterations;
  // and refine one finalist. localizer_bench 2.23 -> 1.83 s per view on one thread; the eval's
  // frames give the same F1 with 3-5 views (0.873), 0.860 -> 0.854 with one.
  tipped_search.search_keep = std::max(
      1, config.search.search_keep * tipped_search.max_windows / config.search.max_windows);
  tipped_search.num_finalists = 1;
  // The states are searched in parallel, each on one thread, taken by whichever thread is free
  // (the upright search has 4x the starts of a tipped one), and compared in their fixed order.
  const bool parallel_states = states.size() > 1;
  LocalizerConfig state_config = config;
  if (parallel_states) {
    state_config.search.num_threads = 1;
    tipped_search.num_threads = 1;
  }
  struct StateMatch {
    RelocalizationResult r;
    Eigen::Isometry3d X_W_V = Eigen::Isometry3d::Identity();
    double error = 0.0, visible = 0.0;
  };
  std::vector<StateMatch> matches(states.size());
  detail::parallelForDynamic(
      static_cast<int>(states.size()), parallel_states ? config.search.num_threads : 1,
      [&](int si) {
        const Eigen::Isometry3d& X_state = states[static_cast<std::size_t>(si)];
        // Place the view in front of the new camera as it lay in front of its own (a
        // translation only, so that "vertical" stays vertical for the starts about world z).
        const PointCloud turned = v.points_W.transformed(X_state);
        const Eigen::Vector3d c = centroid(turned);
        const Eigen::Vector3d c_new = scene.cloud().X_WC * (v.X_WC.inverse() * c);
        Eigen::Isometry3d X_pre = Eigen::Isometry3d::Identity();
        X_pre.translation() = c_new - c;
        PointCloud placed = turned.transformed(X_pre);
        if (static_cast<int>(placed.size()) > config.max_view_points) {
          const int n = static_cast<int>(placed.size());
          const int step = (n + config.max_view_points - 1) / config.max_view_points;
          std::vector<int> keep;
          for (int i = 0; i < n; i += step) keep.push_back(i);
          placed = placed.subset(keep);
        }
        // The relocalization of §3.3.3 without a prior: everything "changed", no push
        // direction. One generator per view (seed and view index), so a view's result does not
        // depend on others.
        Rng rng(config.seed * 0x9E3779B97F4A7C15ULL + static_cast<std::uint64_t>(view) + 1);
        StateMatch& m = matches[static_cast<std::size_t>(si)];
        m.r = relocalize(placed, scene.cloud(), scene.target(), all_changed,
                         Eigen::Vector3d::Zero(),
                         static_cast<std::size_t>(si) < num_resting ? state_config.search
                                                                     : tipped_search,
                         rng, &scene.tree());
        if (!m.r.found) return;
        m.X_W_V = m.r.X_new_old * X_pre * X_state;
        m.error = matchError(view_points.transformed(m.X_W_V), scene, state_config, &m.visible);
      });
  for (std::size_t si = 0; si < matches.size(); ++si) {
    const StateMatch& m = matches[si];
    if (si == 0) out.message = m.r.message;
    if (!m.r.found || (out.aligned && m.error >= out.error_m)) continue;
    out.aligned = true;
    out.message = m.r.message;
    out.icp_cartesian_error_m = m.r.mean_cartesian_error_m;
    out.icp_color_error = m.r.mean_color_error;
    out.icp_inliers = m.r.num_inliers;
    out.X_W_V = m.X_W_V;
    out.error_m = m.error;
    out.visible_fraction = m.visible;
  }
  return out;
}

LocalizationResult localize(const ObjectModel& model, const LocalizationScene& scene,
                            const LocalizerConfig& config, const std::vector<int>& views) {
  const std::string err = config.validate();
  NUDGE_CHECK(err.empty(), "LocalizerConfig: ", err);
  const std::string model_err = model.validate();
  NUDGE_CHECK(model_err.empty(), "localize: invalid model: ", model_err);
  std::vector<int> tried = views;
  if (tried.empty())
    for (int k = 0; k < static_cast<int>(model.views.size()); ++k) tried.push_back(k);
  LocalizationResult out;
  out.error_m = config.max_match_distance_m;
  for (int k : tried) {
    out.views.push_back(localizeView(model, k, scene, config));
    const ViewMatch& m = out.views.back();
    // Best view: least error; ties by order (deterministic).
    if (m.aligned && (out.best_view < 0 || m.error_m < out.error_m)) {
      out.best_view = k;
      out.error_m = m.error_m;
      out.X_W_V = m.X_W_V;
      const ObjectView& v = model.views[k];
      out.X_W_M = v.transform_known ? m.X_W_V * v.X_MV.inverse() : m.X_W_V;
    }
  }
  out.found = out.best_view >= 0 && out.error_m <= config.accept_max_error_m;
  std::ostringstream msg;
  if (out.best_view < 0)
    msg << "no alignment in " << tried.size() << " view(s)";
  else
    msg << (out.found ? "found" : "not found") << ": best view " << out.best_view << " error "
        << out.error_m * 1000.0 << " mm (threshold " << config.accept_max_error_m * 1000.0
        << " mm) of " << tried.size() << " view(s)";
  out.message = msg.str();
  return out;
}

}  // namespace nudge
