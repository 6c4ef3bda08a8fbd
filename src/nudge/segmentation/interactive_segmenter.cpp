#include "nudge/segmentation/interactive_segmenter.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>
#include <unordered_set>

#include "nudge/core/check.hpp"
#include "nudge/geometry/colored_icp.hpp"
#include "nudge/geometry/kdtree.hpp"

namespace nudge {
namespace {

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

/// Fraction of the points whose pixel is flagged in `mask`; points without a pixel count as
/// unchanged.
double changedFractionOfPoints(const PointCloud& points, const cv::Mat& mask) {
  if (points.empty()) return 0.0;
  int changed = 0;
  for (const Eigen::Vector2i& px : points.pixels) {
    if (px.x() < 0 || px.y() < 0 || px.x() >= mask.cols || px.y() >= mask.rows) continue;
    changed += mask.at<unsigned char>(px.y(), px.x()) != 0 ? 1 : 0;
  }
  return static_cast<double>(changed) / static_cast<double>(points.size());
}

/// The points of `t` the motion is estimated from: the confirmed ones once there are any
/// (§3.4.1), all points of an initial hypothesis; evenly thinned to at most max_points.
PointCloud motionSource(const TrackedHypothesis& t, int max_points) {
  const int n = t.num_confirmed > 0 ? t.num_confirmed : static_cast<int>(t.points.size());
  // An even subsample of at most max_points (every k-th point, deterministic).
  const int step = std::max(1, (n + max_points - 1) / max_points);
  std::vector<int> idx;
  idx.reserve(static_cast<std::size_t>(n / step + 1));
  for (int i = 0; i < n; i += step) idx.push_back(i);
  return t.points.subset(idx);
}

/// Indices of the scene points in pixels flagged by `mask` whose nearest point of `surface_W` lies within
/// `radius_m` with a colour distance of at most config.match_max_color_error; ascending.
std::vector<int> resampleOnScene(const PointCloud& surface_W, const OrganizedCloud& scene,
                                 const cv::Mat& mask, double radius_m,
                                 const VerificationConfig& config, int num_threads) {
  std::vector<int> out;
  if (surface_W.empty()) return out;
  Eigen::Vector3f lo = surface_W.points_W[0], hi = lo;
  for (const auto& p : surface_W.points_W) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  lo.array() -= static_cast<float>(radius_m);
  hi.array() += static_cast<float>(radius_m);
  std::vector<int> query;
  for (int i = 0; i < static_cast<int>(scene.cloud.size()); ++i) {
    const Eigen::Vector3f& p = scene.cloud.points_W[i];
    if ((p.array() < lo.array()).any() || (p.array() > hi.array()).any()) continue;
    const Eigen::Vector2i px = scene.cloud.pixels[i];
    if (mask.at<unsigned char>(px.y(), px.x()) == 0) continue;
    query.push_back(i);
  }
  const KdTree3f tree(surface_W.points_W);
  const std::vector<PointMatch> m =
      matchToScene(scene.cloud.subset(query), surface_W, tree, radius_m, config, num_threads);
  for (std::size_t k = 0; k < query.size(); ++k)
    if (m[k].cartesian_m <= radius_m && m[k].color <= config.match_max_color_error)
      out.push_back(query[k]);
  return out;
}

/// Extension candidates of §3.4.1 grown over the surface: breadth-first over the organized
/// grid from the confirmed cells `seeds`, across 8-neighbour links no longer than max_step_m
/// (a depth jump between objects breaks the link), up to a path length of reach_m. A reached
/// cell is a candidate when it is not taken yet, lies in a changed pixel, and its old position
/// X_new_old^-1 p projects (camera_old, X_WC_old) into a changed pixel too. Cells failing the
/// change tests are not crossed. Ascending scene indices.
std::vector<int> growCandidates(const OrganizedCloud& scene, const std::vector<int>& seeds,
                                const std::unordered_set<int>& taken,
                                const Eigen::Isometry3d& X_new_old, const cv::Mat& changed,
                                const CameraModel& camera_old, const Eigen::Isometry3d& X_WC_old,
                                double reach_m, double max_step_m) {
  const Eigen::Isometry3d X_C_old_new = X_WC_old.inverse() * X_new_old.inverse();
  const auto n = static_cast<std::size_t>(scene.cloud.size());
  std::vector<float> dist(n, std::numeric_limits<float>::infinity());
  std::vector<int> queue;
  for (int i : seeds) {
    dist[static_cast<std::size_t>(i)] = 0.0f;
    queue.push_back(i);
  }
  auto changedAt = [&](const cv::Mat& mask, int u, int v) {
    return u >= 0 && v >= 0 && u < mask.cols && v < mask.rows && mask.at<unsigned char>(v, u) != 0;
  };
  std::vector<int> out;
  const auto step2 = static_cast<float>(max_step_m * max_step_m);
  for (std::size_t head = 0; head < queue.size(); ++head) {
    const int i = queue[head];
    const Eigen::Vector3f& p = scene.cloud.points_W[static_cast<std::size_t>(i)];
    scene.forEachGridNeighbour(i, [&](int j) {
      const auto sj = static_cast<std::size_t>(j);
      const Eigen::Vector3f& q = scene.cloud.points_W[sj];
      const float d2 = (q - p).squaredNorm();
      if (d2 > step2) return;
      const float d = dist[static_cast<std::size_t>(i)] + std::sqrt(d2);
      if (d > reach_m || d >= dist[sj]) return;
      const bool first_visit = std::isinf(dist[sj]);
      dist[sj] = d;
      if (!first_visit) return;  // already tested (and queued if it passed)
      const Eigen::Vector2i px = scene.cloud.pixels[sj];
      if (!changedAt(changed, px.x(), px.y())) return;
      const auto uv = camera_old.project(X_C_old_new * q.cast<double>());
      if (!uv || !changedAt(changed, static_cast<int>(std::lround(uv->x())),
                            static_cast<int>(std::lround(uv->y()))))
        return;
      queue.push_back(j);
      if (!taken.count(j)) out.push_back(j);
    });
  }
  std::sort(out.begin(), out.end());
  return out;
}

/// True when `frame` sees the point p_W: it projects into the image, the depth there is valid
/// and not more than tol_m in front of the point (nothing hides it).
bool seenIn(const RgbdFrame& frame, const Eigen::Isometry3d& X_CW, const Eigen::Vector3f& p_W,
            double tol_m) {
  const Eigen::Vector3d p_C = X_CW * p_W.cast<double>();
  const auto uv = frame.camera.project(p_C);
  if (!uv) return false;
  const int u = static_cast<int>(std::lround(uv->x()));
  const int v = static_cast<int>(std::lround(uv->y()));
  if (u < 0 || v < 0 || u >= frame.depth_m.cols || v >= frame.depth_m.rows) return false;
  const float d = frame.depth_m.at<float>(v, u);
  return d > 0.0f && d >= p_C.z() - tol_m;
}

/// True when two motions move the points `at` alike: their centroid lands within 1 cm and the
/// rotations differ by less than 5 deg.
bool sameMotion(const Eigen::Isometry3d& A, const Eigen::Isometry3d& B, const PointCloud& at) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : at.points_W) c += p.cast<double>();
  if (!at.empty()) c /= static_cast<double>(at.size());
  const double dt = (A * c - B * c).norm();
  const double da = Eigen::AngleAxisd(A.linear().transpose() * B.linear()).angle();
  return dt < 0.01 && da < 5.0 * M_PI / 180.0;
}

}  // namespace

const char* toString(HypothesisUpdate::Status status) {
  switch (status) {
    case HypothesisUpdate::Status::kMoved: return "moved";
    case HypothesisUpdate::Status::kNotInChange: return "not_in_change";
    case HypothesisUpdate::Status::kNotFound: return "not_found";
    case HypothesisUpdate::Status::kRejected: return "rejected";
    case HypothesisUpdate::Status::kTooFewPoints: return "too_few_points";
    case HypothesisUpdate::Status::kOverlapped: return "overlapped";
  }
  return "unknown";
}

std::string SegmenterConfig::validate() const {
  std::ostringstream e;
  if (const std::string s0 = cloud.validate(); !s0.empty())
    e << "cloud." << s0;
  else if (const std::string s1 = change.validate(); !s1.empty())
    e << "change." << s1;
  else if (const std::string s2 = relocalizer.validate(); !s2.empty())
    e << "relocalizer." << s2;
  else if (const std::string s3 = verification.validate(); !s3.empty())
    e << "verification." << s3;
  else if (const std::string s4 = new_hypothesis_clustering.validate(); !s4.empty())
    e << "new_hypothesis_clustering." << s4;
  else if (!(min_changed_fraction >= 0.0 && min_changed_fraction <= 1.0))
    e << "min_changed_fraction = " << min_changed_fraction << " must be in [0, 1]";
  else if (!(extension_reach_m >= 0.0))
    e << "extension_reach_m = " << extension_reach_m << " must be >= 0";
  else if (!(extension_max_step_m > 0.0))
    e << "extension_max_step_m = " << extension_max_step_m << " must be > 0";
  else if (backward_verification_rounds < 0)
    e << "backward_verification_rounds = " << backward_verification_rounds << " must be >= 0";
  else if (!(merge_overlap > 0.0 && merge_overlap <= 1.0))
    e << "merge_overlap = " << merge_overlap << " must be in (0, 1]";
  else if (min_confirmed_points < 3)
    e << "min_confirmed_points = " << min_confirmed_points << " must be >= 3";
  else if (!(new_hypothesis_min_extent_m >= 0.0 &&
             new_hypothesis_max_extent_m > new_hypothesis_min_extent_m))
    e << "new_hypothesis_max_extent_m = " << new_hypothesis_max_extent_m
      << " must be > new_hypothesis_min_extent_m = " << new_hypothesis_min_extent_m << " >= 0";
  else if (!(static_match_max_cartesian_m > 0.0))
    e << "static_match_max_cartesian_m = " << static_match_max_cartesian_m << " must be > 0";
  else if (!(resample_radius_m > 0.0))
    e << "resample_radius_m = " << resample_radius_m << " must be > 0";
  else if (!(tracked_min_changed_fraction >= 0.0 && tracked_min_changed_fraction <= 1.0))
    e << "tracked_min_changed_fraction = " << tracked_min_changed_fraction << " must be in [0, 1]";
  else if (max_motion_points < 100)
    e << "max_motion_points = " << max_motion_points << " must be >= 100";
  else if (max_global_searches < 0)
    e << "max_global_searches = " << max_global_searches << " must be >= 0";
  else if (max_new_hypotheses < 0)
    e << "max_new_hypotheses = " << max_new_hypotheses << " must be >= 0";
  else if (num_threads < 0)
    e << "num_threads = " << num_threads << " must be >= 0";
  else if (!(support_inside_depth_m >= 0.0))
    e << "support_inside_depth_m = " << support_inside_depth_m << " must be >= 0";
  else if (std::isnan(support_margin_m))
    e << "support_margin_m must not be NaN (negative disables the support test)";
  else if (!(max_into_support_fraction >= 0.0 && max_into_support_fraction <= 1.0))
    e << "max_into_support_fraction = " << max_into_support_fraction << " must be in [0, 1]";
  return e.str();
}

PointCloud TrackedHypothesis::confirmed() const {
  std::vector<int> idx(static_cast<std::size_t>(std::max(0, num_confirmed)));
  for (int i = 0; i < num_confirmed; ++i) idx[static_cast<std::size_t>(i)] = i;
  return points.subset(idx);
}

InteractiveSegmenter::InteractiveSegmenter(const SegmenterConfig& config)
    : config_(config), detector_(config.change), rng_(config.seed) {
  const std::string err = config.validate();
  NUDGE_CHECK(err.empty(), "SegmenterConfig: ", err);
}

void InteractiveSegmenter::setInitialHypotheses(const std::vector<ObjectHypothesis>& hypotheses) {
  tracks_.clear();
  focus_id_ = -1;
  for (const ObjectHypothesis& h : hypotheses) {
    if (h.points.empty()) continue;
    TrackedHypothesis t;
    t.id = next_id_++;
    t.origin = toString(h.cue);
    t.initial_id = h.id;
    t.points = h.points;
    tracks_.push_back(std::move(t));
  }
}

void InteractiveSegmenter::addBackground(const RgbdFrame& frame) {
  NUDGE_CHECK(frame.pose_known, "InteractiveSegmenter::addBackground: the frame has no camera pose ",
              "X_WC (segmentation works in the world frame)");
  if (detector_.numBackgroundFrames() == 0) {
    background_camera_ = frame.camera;
    background_X_WC_ = frame.X_WC;
  }
  detector_.addBackground(frame);
  if (config_.backward_verification_rounds > 0) {  // only the backward test needs it
    last_background_ = frame;
    last_background_.color = frame.color.clone();
    last_background_.depth_m = frame.depth_m.clone();
  }
}

void InteractiveSegmenter::setExcluded(const std::vector<Eigen::Vector3f>& points_W,
                                       double radius_m, double share) {
  NUDGE_CHECK(radius_m > 0.0 && share > 0.0 && share <= 1.0,
              "setExcluded: radius must be > 0 and share in (0, 1]");
  excluded_points_W_ = points_W;
  excluded_ = points_W.empty() ? nullptr : std::make_shared<const KdTree3f>(points_W);
  excluded_radius_m_ = radius_m;
  excluded_share_ = share;
}

void InteractiveSegmenter::exclude(int id) {
  NUDGE_CHECK(excluded_radius_m_ > 0.0, "exclude: call setExcluded() first");
  for (const TrackedHypothesis& t : tracks_) {
    if (t.id != id) continue;
    const Eigen::Isometry3f X_first_now = t.X_now_first.inverse().cast<float>();
    for (const Eigen::Vector3f& p : t.points.points_W) {
      excluded_points_W_.push_back(p);
      excluded_points_W_.push_back(X_first_now * p);
    }
    excluded_ = std::make_shared<const KdTree3f>(excluded_points_W_);
  }
  if (focus_id_ == id) focus_id_ = -1;
}

namespace {

bool onExcluded(const KdTree3f* excluded, double radius_m, double share,
                const std::vector<Eigen::Vector3f>& points_W, const Eigen::Isometry3f& X) {
  if (excluded == nullptr || points_W.empty()) return false;
  const float r2 = static_cast<float>(radius_m * radius_m);
  int near = 0;
  for (const Eigen::Vector3f& p : points_W) near += excluded->nearest(X * p).sq_dist <= r2 ? 1 : 0;
  return near >= share * static_cast<double>(points_W.size());
}

/// The motion matched well but moved the points less than the motion threshold (§3.3.4): the
/// object stayed, or moved by the noise.
bool smallMotion(const VerificationResult& v, const VerificationConfig& vc) {
  return v.motion_m < vc.min_motion_m && v.matched_fraction >= vc.min_matched_fraction &&
         v.mean_cartesian_error_m <= vc.max_mean_cartesian_error_m &&
         v.mean_color_error <= vc.max_mean_color_error;
}

}  // namespace

bool InteractiveSegmenter::isExcluded(const TrackedHypothesis& t) const {
  return onExcluded(excluded_.get(), excluded_radius_m_, excluded_share_, t.points.points_W,
                    t.X_now_first.inverse().cast<float>());
}

bool InteractiveSegmenter::isExcluded(const std::vector<Eigen::Vector3f>& points_W) const {
  return onExcluded(excluded_.get(), excluded_radius_m_, excluded_share_, points_W,
                    Eigen::Isometry3f::Identity());
}

const TrackedHypothesis* InteractiveSegmenter::selected() const {
  const TrackedHypothesis* best = nullptr;
  for (const TrackedHypothesis& t : tracks_)
    if (t.id == focus_id_ && t.num_confirmed > 0 && !isExcluded(t)) return &t;
  for (const TrackedHypothesis& t : tracks_) {
    if (t.num_confirmed <= 0 || isExcluded(t)) continue;
    if (best == nullptr || t.num_confirmed > best->num_confirmed) best = &t;
  }
  return best;
}

ObjectHypothesis InteractiveSegmenter::toObjectHypothesis(const TrackedHypothesis& t) {
  ObjectHypothesis h;
  h.id = t.id;
  h.points = t.points;
  updateHypothesisSummary(h);
  return h;
}

PushUpdate InteractiveSegmenter::update(const RgbdFrame& after,
                                        const Eigen::Vector3d& push_direction_W) {
  const auto t_start = std::chrono::steady_clock::now();
  NUDGE_CHECK(after.pose_known, "InteractiveSegmenter::update: the frame has no camera pose X_WC");
  NUDGE_CHECK(detector_.numBackgroundFrames() >= config_.change.min_background_frames,
              "InteractiveSegmenter::update: ", detector_.numBackgroundFrames(),
              " background frames < change.min_background_frames = ",
              config_.change.min_background_frames, " (add the frames recorded before the push)");
  NUDGE_CHECK(after.color.cols == background_camera_.width &&
                  after.color.rows == background_camera_.height,
              "InteractiveSegmenter::update: frame of ", after.color.cols, "x", after.color.rows,
              ", the background frames are ", background_camera_.width, "x",
              background_camera_.height);
  PushUpdate out;
  out.push_index = num_updates_++;
  const TrackedHypothesis* focus_before = selected();
  const int focus_id = focus_before != nullptr ? focus_before->id : -1;
  Rng rng = rng_.split();

  // §3.3.1: what changed.
  auto t0 = std::chrono::steady_clock::now();
  out.change = detector_.detect(after);
  detector_.reset();
  out.ms.change_ms = msSince(t0);
  out.scene_changed = out.change.scene_changed;
  if (!out.scene_changed) {
    out.message = "scene unchanged (" + out.change.message + "): the push moved nothing";
    const TrackedHypothesis* s = selected();
    out.selected_id = s != nullptr ? s->id : -1;
    out.ms.total_ms = msSince(t_start);
    return out;
  }
  const cv::Mat& changed = out.change.changed;

  t0 = std::chrono::steady_clock::now();
  const OrganizedCloud scene = makeOrganizedCloud(after, config_.cloud);
  const ColoredIcpTarget target(scene.cloud, config_.relocalizer.icp);
  const KdTree3f scene_tree(scene.cloud.points_W);
  out.ms.cloud_ms = msSince(t0);
  // §3.3.4, and the support test (SegmenterConfig::support_margin_m) on a motion that passes it.
  // Colour ICP can slide a top face along the camera ray onto a table of like colour, where it
  // looks the same from the camera (YCB heap 16: a wood block's top laid 8 cm down onto the
  // table, all 341 points "confirmed"). A motion that sinks the hypothesis is first refined as a
  // verified one is below -- ICP from it on the points it confirmed -- and that result is taken,
  // X_new_old replaced, when it verifies and stays out of the support; otherwise the motion is
  // rejected and the next way of placing the hypothesis is tried.
  const bool test_support = config_.support_margin_m >= 0.0 && !support_W_.isZero();
  const Eigen::Vector3d camera_W = background_X_WC_.translation();
  ColoredIcpConfig refine_icp = config_.relocalizer.icp;  // §3.4.1's re-estimation
  refine_icp.num_threads = config_.num_threads;
  // §3.4.1's re-estimation: ICP from X_new_old on the `confirmed` points of `source` alone.
  const auto refineOn = [&](const PointCloud& source, const std::vector<int>& confirmed,
                            const Eigen::Isometry3d& X_new_old) {
    return target.align(source.subset(confirmed), X_new_old, refine_icp).X_target_source;
  };
  const auto sinkage = [&](const PointCloud& source, const Eigen::Isometry3d& X_new_old) {
    return fractionMovedIntoSupport(source, X_new_old, support_W_, camera_W,
                                    config_.support_inside_depth_m, config_.support_margin_m);
  };
  const auto verify = [&](const PointCloud& source, Eigen::Isometry3d& X_new_old,
                          const VerificationConfig& vcfg) {
    VerificationResult v = verifyMotion(source, X_new_old, scene, scene_tree, changed, vcfg,
                                        config_.num_threads);
    if (!v.verified || !test_support) return v;
    const double into = sinkage(source, X_new_old);
    if (into <= config_.max_into_support_fraction) return v;
    if (static_cast<int>(v.confirmed.size()) >= config_.min_confirmed_points) {
      const Eigen::Isometry3d X_refined = refineOn(source, v.confirmed, X_new_old);
      VerificationResult repaired = verifyMotion(source, X_refined, scene, scene_tree, changed,
                                                 vcfg, config_.num_threads);
      if (repaired.verified && sinkage(source, X_refined) <= config_.max_into_support_fraction) {
        X_new_old = X_refined;
        return repaired;
      }
    }
    std::ostringstream why;
    why.precision(3);
    why << "moves " << 100.0 * into << " % of it more than " << 100.0 * config_.support_margin_m
        << " cm into the support (> " << 100.0 * config_.max_into_support_fraction << " %)";
    v.verified = false;
    v.reason = why.str();
    return v;
  };

  // Largest first: big hypotheses are relocalized most reliably and lend their motion to the
  // smaller ones on the same object.
  std::vector<int> order(tracks_.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return tracks_[a].points.size() > tracks_[b].points.size();
  });

  RelocalizerConfig reloc_config = config_.relocalizer;
  reloc_config.num_threads = config_.num_threads;
  ColoredIcpConfig hint_icp = config_.relocalizer.icp;
  hint_icp.max_iterations = config_.relocalizer.search_max_iterations;
  hint_icp.num_threads = config_.num_threads;

  struct Work {
    HypothesisUpdate u;
    bool moved = false;
    bool small_motion = false;  // matched well, but moved less than the motion threshold
    std::vector<int> confirmed_scene;  // snapped confirmed points (scene indices)
    std::vector<int> candidates;       // scene indices
  };
  std::vector<Work> work(tracks_.size());
  // A confirmed hypothesis whose search found no motion that verifies, while ICP from its old
  // pose (converged or not) ended on a small motion that matches well: it stayed, or moved by
  // less than the motion threshold. The search goes on from the old pose to the best match it
  // finds elsewhere in the scene -- in a heap often a place of like colour that did not change --
  // and its rejection would otherwise drop an object this push merely did not move.
  const auto stayedAtOld = [&](Work& w, const ColoredIcpResult& at_old,
                               const std::optional<VerificationResult>& at_old_v) {
    if (!at_old_v || !smallMotion(*at_old_v, config_.verification)) return;
    w.small_motion = true;
    w.u.X_new_old = at_old.X_target_source;
    w.u.translation_m = at_old_v->translation_m;
    w.u.rotation_deg = at_old_v->rotation_deg;
    w.u.reason += "; but ICP from the old pose matched it with a small motion (" +
                  std::to_string(at_old_v->motion_m) + " m)";
  };
  std::vector<Eigen::Isometry3d> motions;  // verified motions of this push, for the hints
  int searches = 0;                         // global searches spent on unconfirmed hypotheses
  double reloc_ms = 0.0, refine_ms = 0.0;

  for (int k : order) {
    TrackedHypothesis& t = tracks_[k];
    Work& w = work[k];
    w.u.id = t.id;
    w.u.changed_fraction = changedFractionOfPoints(t.points, changed);
    // The gate of §3.3.1 is for hypotheses nothing has confirmed yet. A confirmed one is always
    // relocalized (ICP at the old pose tells at once whether it stayed): a large uniformly
    // coloured object moved by less than its size changes only along its border, so fewer than
    // half of its points lie in changed pixels although it moved.
    if (t.num_confirmed <= 0 && w.u.changed_fraction < config_.min_changed_fraction) {
      w.u.status = HypothesisUpdate::Status::kNotInChange;
      std::ostringstream why;
      why << (t.times_moved > 0 ? "stopped moving" : "did not move") << ": "
          << w.u.changed_fraction << " of its points in changed pixels < "
          << config_.min_changed_fraction;
      w.u.reason = why.str();
      continue;
    }
    const PointCloud source = motionSource(t, config_.max_motion_points);
    // A confirmed hypothesis is an object seen moving before; like the gate above, its new place
    // need only partly lie in changed pixels.
    VerificationConfig vcfg = config_.verification;
    if (t.num_confirmed > 0)
      vcfg.min_changed_fraction =
          std::min(vcfg.min_changed_fraction, config_.tracked_min_changed_fraction);

    // §3.3.3: the motions other hypotheses of this push were verified with, then the search.
    auto r0 = std::chrono::steady_clock::now();
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    VerificationResult v;
    bool have = false;
    // A hint is verified as it is first: a hypothesis on the object it came from moved with
    // it exactly, and the re-estimation from the confirmed points below refines it. Only a hint
    // that does not fit as it is gets ICP.
    for (const Eigen::Isometry3d& hint : motions) {
      Eigen::Isometry3d X_hint = hint;
      VerificationResult vh = verify(source, X_hint, vcfg);
      if (!vh.verified) {
        X_hint = target.align(source, hint, hint_icp).X_target_source;
        vh = verify(source, X_hint, vcfg);
      }
      if (vh.verified) {
        X = X_hint;
        v = std::move(vh);
        have = true;
        w.u.from_previous_motion = true;
        break;
      }
    }
    if (!have && t.num_confirmed <= 0 && searches >= config_.max_global_searches) {
      reloc_ms += msSince(r0);
      w.u.status = HypothesisUpdate::Status::kNotFound;
      std::ostringstream why;
      why << "no motion of this push fits it, and the " << config_.max_global_searches
          << " global searches of the push went to larger hypotheses (max_global_searches)";
      w.u.reason = why.str();
      continue;
    }
    ColoredIcpResult at_old;
    // The old pose's verification, for a confirmed hypothesis whose search then finds no motion
    // that verifies: it tells whether the object stayed (stayedAtOld below).
    std::optional<VerificationResult> at_old_v;
    if (!have) {
      if (t.num_confirmed <= 0) ++searches;
      // §3.3.3 checks the old position first. From there ICP may land on the moved object
      // already (colour pulls it along a short push); a converged result that passes
      // verification is taken as a motion hint's is, and the global search is not needed. An
      // unconverged one is not: on YCB heap 1, 50 iterations from the old pose left a turned
      // box at 3 cm and 30 deg with 63 % of its points confirmed, where the search found 13 cm
      // and 73 deg with 88 %.
      ColoredIcpConfig old_icp = reloc_config.icp;
      old_icp.num_threads = config_.num_threads;
      at_old = target.align(source, Eigen::Isometry3d::Identity(), old_icp);
      if (at_old.converged || t.num_confirmed > 0) {
        VerificationResult vo = verify(source, at_old.X_target_source, vcfg);  // may repair it
        if (at_old.converged && vo.verified) {
          X = at_old.X_target_source;
          v = std::move(vo);
          have = true;
          w.u.from_old_pose = true;
        } else if (t.num_confirmed > 0) {
          at_old_v = std::move(vo);
        }
      }
    }
    if (!have) {
      const RelocalizationResult r = relocalize(source, scene, target, changed, push_direction_W,
                                                reloc_config, rng, &scene_tree, &at_old);
      if (r.found) {
        X = r.X_new_old;
        v = verify(source, X, vcfg);
      }
      if ((!r.found || !v.verified) && at_old_v && at_old_v->verified) {
        // A confirmed hypothesis the search could not place, where ICP from the old pose
        // verified without converging: its motion is taken rather than losing the object (an
        // unconverged one is not preferred to the search, see above, but beats nothing).
        X = at_old.X_target_source;
        v = *at_old_v;
        w.u.from_old_pose = true;
      } else if (!r.found) {
        reloc_ms += msSince(r0);
        w.u.status = HypothesisUpdate::Status::kNotFound;
        w.u.reason = "relocalization found nothing: " + r.message;
        stayedAtOld(w, at_old, at_old_v);
        continue;
      }
    }
    reloc_ms += msSince(r0);
    auto f0 = std::chrono::steady_clock::now();
    w.u.X_new_old = X;
    w.u.translation_m = v.translation_m;
    w.u.rotation_deg = v.rotation_deg;
    if (!v.verified) {
      refine_ms += msSince(f0);
      w.u.status = HypothesisUpdate::Status::kRejected;
      w.u.reason = v.reason;
      const VerificationConfig& vc = config_.verification;
      w.small_motion = smallMotion(v, vc);
      if (!w.small_motion) stayedAtOld(w, at_old, at_old_v);
      continue;
    }

    // §3.4.1: re-estimate the motion from the confirmed points only, then verify every point of
    // the hypothesis -- confirmed ones and the candidates of the last push -- with it. (Also for
    // a motion hint that fitted as it was: skipping it there, on the grounds that a larger
    // hypothesis's confirmed points had estimated it, merged more hypotheses into wrong ones and
    // cost 0.05-0.07 F1 after 2-3 pushes on YCB heaps 1-20.)
    if (static_cast<int>(v.confirmed.size()) >= config_.min_confirmed_points) {
      Eigen::Isometry3d X2 = refineOn(source, v.confirmed, X);
      const VerificationResult v2 = verify(source, X2, vcfg);
      if (v2.verified && v2.confirmed.size() >= v.confirmed.size() * 9 / 10) {
        X = X2;
        w.u.X_new_old = X;
        w.u.translation_m = v2.translation_m;
        w.u.rotation_deg = v2.rotation_deg;
      }
    }
    // §3.4.1, per point. A point new to the hypothesis (initial, or a candidate of the last push)
    // is confirmed when, moved by X, it matches the new scene well and lies in a changed pixel --
    // and, beyond the thesis, when it does not match equally well unmoved: support surface next
    // to the object (a table point carried along a horizontal motion lands on the table again,
    // inside the changed halo) or a part of a neighbour that did not move would match after any
    // motion along its own surface, while a point of the moved object has left its old place.
    // A point confirmed before stays confirmed when it matches well after the motion, changed
    // pixel or not: the middle of a uniformly coloured object moved by less than its size looks
    // the same before and after the push, and no change detector can flag it (§3.3.1).
    const VerificationConfig& vc = config_.verification;
    const PointCloud moved_all = t.points.transformed(X);
    const std::vector<PointMatch> after_move =
        matchToScene(moved_all, scene.cloud, scene_tree, vc.match_max_cartesian_m, vc,
                     config_.num_threads);
    const std::vector<PointMatch> unmoved =
        matchToScene(t.points, scene.cloud, scene_tree, vc.match_max_cartesian_m, vc,
                     config_.num_threads);
    const Eigen::Isometry3d X_CW_new = after.X_WC.inverse();
    std::vector<int> confirmed_old;  // indices into t.points
    std::vector<int> carried_old;    // of those, confirmed before and now in unchanged pixels
    for (int i = 0; i < static_cast<int>(t.points.size()); ++i) {
      const PointMatch& m = after_move[static_cast<std::size_t>(i)];
      if (m.cartesian_m > vc.match_max_cartesian_m || m.color > vc.match_max_color_error) continue;
      const auto uv = after.camera.project(X_CW_new * moved_all.points_W[i].cast<double>());
      if (!uv) continue;
      const int pu = static_cast<int>(std::lround(uv->x()));
      const int pv = static_cast<int>(std::lround(uv->y()));
      const bool in_changed = pu >= 0 && pv >= 0 && pu < changed.cols && pv < changed.rows &&
                              changed.at<unsigned char>(pv, pu) != 0;
      if (!in_changed) {
        if (i < t.num_confirmed) {
          confirmed_old.push_back(i);
          carried_old.push_back(i);
        }
        continue;
      }
      const PointMatch& o = unmoved[static_cast<std::size_t>(i)];
      const bool still_there = o.cartesian_m <= config_.static_match_max_cartesian_m &&
                               o.color <= vc.match_max_color_error;
      if (!still_there) confirmed_old.push_back(i);
    }
    // The confirmed surface in the new frame: every changed scene point that lies on the moved
    // confirmed points (within resample_radius_m, with a matching colour), plus the unchanged
    // scene points on the carried ones. Mapping each confirmed point to the one scene point it
    // matched instead would thin the hypothesis with every push (several old points share a
    // nearest new one, other new points get none). Unchanged scene points are taken only near
    // carried points, so the hypothesis cannot creep over a static surface it touches.
    std::unordered_set<int> taken;
    const cv::Mat unchanged = changed == 0;
    for (int i : resampleOnScene(moved_all.subset(confirmed_old), scene, changed,
                                 config_.resample_radius_m, vc, config_.num_threads))
      if (taken.insert(i).second) w.confirmed_scene.push_back(i);
    for (int i : resampleOnScene(moved_all.subset(carried_old), scene, unchanged,
                                 config_.resample_radius_m, vc, config_.num_threads))
      if (taken.insert(i).second) w.confirmed_scene.push_back(i);
    if (static_cast<int>(w.confirmed_scene.size()) < config_.min_confirmed_points) {
      refine_ms += msSince(f0);
      w.u.status = HypothesisUpdate::Status::kTooFewPoints;
      std::ostringstream why;
      why << "only " << w.confirmed_scene.size() << " points confirmed < min_confirmed_points "
          << config_.min_confirmed_points;
      w.u.reason = why.str();
      continue;
    }

    w.moved = true;
    w.u.status = HypothesisUpdate::Status::kMoved;
    // A hint ICP would refine to the same place adds only cost: many hypotheses lie on the
    // pushed object and move with it (sameMotion: within 1 cm and 5 deg at this hypothesis).
    if (std::none_of(motions.begin(), motions.end(),
                     [&](const Eigen::Isometry3d& m) { return sameMotion(m, X, t.points); }))
      motions.push_back(X);
    refine_ms += msSince(f0);
  }

  // §3.4.1: extension by candidates, grown over the surface from the confirmed points, once
  // every motion of the push is known. Those the push itself shows to have moved with the
  // hypothesis are confirmed at once (backward_verification_rounds) and the growth goes on from
  // them -- unless another motion of this push explains them as well: a neighbour pushed along
  // (a bowl the drill shoved, rotationally symmetric and of one colour) can match the drill's
  // motion by chance, and its own motion better.
  const VerificationConfig& vc = config_.verification;
  // The scene before the push, built when a backward verification first needs it.
  std::unique_ptr<const OrganizedCloud> before_scene;
  std::unique_ptr<const KdTree3f> before_tree;
  const Eigen::Isometry3d X_CW_after = after.X_WC.inverse();
  // Which of the scene points `idx` moved by M (W, old to new): moved back, they match the scene
  // before the push, and nothing matching is left at that old place now -- which the new frame
  // must see: a place hidden now behind the moved object (table behind a box pushed towards the
  // camera) tells nothing.
  auto movedBy = [&](const std::vector<int>& idx, const Eigen::Isometry3d& M) {
    if (idx.empty()) return std::vector<char>();
    if (!before_scene) {
      before_scene = std::make_unique<const OrganizedCloud>(
          makeOrganizedCloud(last_background_, config_.cloud));
      before_tree = std::make_unique<const KdTree3f>(before_scene->cloud.points_W);
    }
    const PointCloud back = scene.cloud.subset(idx).transformed(M.inverse());
    const std::vector<PointMatch> was_there = matchToScene(
        back, before_scene->cloud, *before_tree, vc.match_max_cartesian_m, vc, config_.num_threads);
    const std::vector<PointMatch> still_there =
        matchToScene(back, scene.cloud, scene_tree, config_.static_match_max_cartesian_m, vc,
                     config_.num_threads);
    std::vector<char> moved_by(idx.size(), 0);
    for (std::size_t g = 0; g < idx.size(); ++g) {
      const PointMatch& b = was_there[g];
      const PointMatch& st = still_there[g];
      moved_by[g] = b.cartesian_m <= vc.match_max_cartesian_m &&
                    b.color <= vc.match_max_color_error &&
                    !(st.cartesian_m <= config_.static_match_max_cartesian_m &&
                      st.color <= vc.match_max_color_error) &&
                    seenIn(after, X_CW_after, back.points_W[g], vc.match_max_cartesian_m);
    }
    return moved_by;
  };
  constexpr char kUnknown = 0, kNotMovedBy = 1, kMovedBy = 2;
  std::vector<std::vector<char>> by_motion(motions.size());  // per scene point, lazily
  // Most confirmed first, as the overlap test below ranks them. A hypothesis whose confirmed
  // points are already mostly a larger one's gets its candidates without the backward test: the
  // overlap test drops it anyway (on the first push, 10-20 hypotheses lie on the pushed object).
  std::vector<int> extend_order;
  for (int k : order)
    if (work[k].moved) extend_order.push_back(k);
  std::stable_sort(extend_order.begin(), extend_order.end(), [&](int a, int b) {
    return work[a].confirmed_scene.size() > work[b].confirmed_scene.size();
  });
  std::vector<char> claimed(scene.cloud.size(), 0);
  for (int k : extend_order) {
    Work& w = work[k];
    const auto f0 = std::chrono::steady_clock::now();
    std::size_t held = 0;
    for (int i : w.confirmed_scene) held += claimed[static_cast<std::size_t>(i)];
    const bool overlapped = static_cast<double>(held) >=
                            config_.merge_overlap * static_cast<double>(w.confirmed_scene.size());
    const int backward_rounds = overlapped ? 0 : config_.backward_verification_rounds;
    const Eigen::Isometry3d X = w.u.X_new_old;
    std::vector<std::size_t> others;  // indices into motions
    for (std::size_t m = 0; backward_rounds > 0 && m < motions.size(); ++m)
      if (!sameMotion(motions[m], X, tracks_[k].points)) others.push_back(m);
    std::unordered_set<int> taken(w.confirmed_scene.begin(), w.confirmed_scene.end());
    std::vector<int> seeds = w.confirmed_scene;
    const std::size_t confirmed_before = w.confirmed_scene.size();
    for (int round = 0; !seeds.empty(); ++round) {
      std::vector<int> grown;
      for (int c : growCandidates(scene, seeds, taken, X, changed, background_camera_,
                                  background_X_WC_, config_.extension_reach_m,
                                  config_.extension_max_step_m))
        if (taken.insert(c).second) grown.push_back(c);
      seeds.clear();
      if (round >= backward_rounds || grown.empty()) {
        w.candidates.insert(w.candidates.end(), grown.begin(), grown.end());
        continue;
      }
      const std::vector<char> by_x = movedBy(grown, X);
      std::vector<int> passed;
      for (std::size_t g = 0; g < grown.size(); ++g)
        (by_x[g] ? passed : w.candidates).push_back(grown[g]);
      std::vector<char> ambiguous(passed.size(), 0);
      for (std::size_t m : others) {
        // Many hypotheses lie on one object: each point is tested once per motion of the push.
        std::vector<char>& known = by_motion[m];
        if (known.empty()) known.assign(scene.cloud.size(), kUnknown);
        std::vector<int> ask;
        for (int i : passed)
          if (known[static_cast<std::size_t>(i)] == kUnknown) ask.push_back(i);
        const std::vector<char> by_m = movedBy(ask, motions[m]);
        for (std::size_t g = 0; g < ask.size(); ++g)
          known[static_cast<std::size_t>(ask[g])] = by_m[g] ? kMovedBy : kNotMovedBy;
        for (std::size_t g = 0; g < passed.size(); ++g)
          ambiguous[g] |= known[static_cast<std::size_t>(passed[g])] == kMovedBy ? 1 : 0;
      }
      for (std::size_t g = 0; g < passed.size(); ++g)
        if (!ambiguous[g]) seeds.push_back(passed[g]);
      w.confirmed_scene.insert(w.confirmed_scene.end(), seeds.begin(), seeds.end());
    }
    if (!overlapped)
      for (int i : w.confirmed_scene) claimed[static_cast<std::size_t>(i)] = 1;
    w.u.num_confirmed_backward = static_cast<int>(w.confirmed_scene.size() - confirmed_before);
    w.u.num_confirmed = static_cast<int>(w.confirmed_scene.size());
    w.u.num_candidates = static_cast<int>(w.candidates.size());
    std::ostringstream why;
    why << "moved " << w.u.translation_m << " m, " << w.u.rotation_deg << " deg"
        << (w.u.from_previous_motion ? " (motion of a larger hypothesis)" : "")
        << (w.u.from_old_pose ? " (ICP from the old pose)" : "") << "; " << w.u.num_confirmed
        << " confirmed";
    if (w.u.num_confirmed_backward > 0)
      why << " (" << w.u.num_confirmed_backward << " of them candidates the push verified)";
    why << ", " << w.u.num_candidates << " candidates";
    w.u.reason = why.str();
    refine_ms += msSince(f0);
  }

  // §3.4.2: of overlapping moved hypotheses only the one with the most confirmed points stays.
  auto f0 = std::chrono::steady_clock::now();
  std::vector<int> moved;
  for (int k : order)
    if (work[k].moved) moved.push_back(k);
  std::stable_sort(moved.begin(), moved.end(), [&](int a, int b) {
    return work[a].confirmed_scene.size() > work[b].confirmed_scene.size();
  });
  std::vector<int> owner(scene.cloud.size(), -1);
  std::vector<int> kept;
  for (int k : moved) {
    Work& w = work[k];
    std::size_t shared = 0;
    int with = -1;
    for (int s : w.confirmed_scene) {
      if (owner[s] >= 0) {
        ++shared;
        with = owner[s];
      }
    }
    int with_candidates = -1;  // for the message: a hypothesis only its candidates overlap
    for (int s : w.candidates) {
      if (owner[s] < 0) continue;
      ++shared;
      with_candidates = owner[s];
    }
    const std::size_t n = w.confirmed_scene.size() + w.candidates.size();
    if (static_cast<double>(shared) >= config_.merge_overlap * static_cast<double>(n)) {
      w.moved = false;
      w.u.status = HypothesisUpdate::Status::kOverlapped;
      std::ostringstream why;
      why << shared << " of its " << n << " points belong to hypothesis "
          << (with >= 0 ? tracks_[with].id : with_candidates >= 0 ? tracks_[with_candidates].id : -1)
          << " with more confirmed points";
      // Both on one object when they moved alike: its points not yet in the other join it, so
      // that what either confirmed is kept (the thesis drops the smaller one).
      if (with >= 0 && sameMotion(w.u.X_new_old, work[with].u.X_new_old, tracks_[k].points)) {
        int joined = 0;
        for (int sc : w.confirmed_scene) {
          if (owner[sc] >= 0) continue;
          owner[sc] = with;
          work[with].confirmed_scene.push_back(sc);
          ++joined;
        }
        for (int sc : w.candidates) {
          if (owner[sc] >= 0) continue;
          owner[sc] = with;
          work[with].candidates.push_back(sc);
        }
        why << "; merged into it (same motion), " << joined << " confirmed points joined";
      }
      w.u.reason = why.str();
      continue;
    }
    for (int s : w.confirmed_scene)
      if (owner[s] < 0) owner[s] = k;
    for (int s : w.candidates)
      if (owner[s] < 0) owner[s] = k;
    kept.push_back(k);
  }

  // The new state. Moved hypotheses take their confirmed points and candidates in the new frame.
  std::vector<TrackedHypothesis> next;
  bool any_moved = false;
  for (int k = 0; k < static_cast<int>(tracks_.size()); ++k) {
    Work& w = work[k];
    if (!w.moved) continue;
    any_moved = true;
    TrackedHypothesis t = tracks_[k];
    std::vector<int> idx = w.confirmed_scene;
    idx.insert(idx.end(), w.candidates.begin(), w.candidates.end());
    t.points = scene.cloud.subset(idx);
    t.num_confirmed = static_cast<int>(w.confirmed_scene.size());
    t.times_moved += 1;
    t.last_moved_push = out.push_index;
    t.X_now_first = w.u.X_new_old * t.X_now_first;
    next.push_back(std::move(t));
  }

  // §3.4.2 drops the hypotheses that stopped moving. Two exceptions keep a push that failed --
  // blocked by a neighbour, slid over its object, moved it less than the motion threshold --
  // from throwing away what the earlier pushes confirmed: the hypothesis being segmented (the
  // selected one) is kept when it stayed or moved too little; and when nothing at all moved,
  // every confirmed hypothesis that stayed is kept. A kept hypothesis keeps its confirmed points
  // only, moved by the small motion ICP found (pixels re-projected), unless a moved hypothesis
  // now holds most of them.
  for (int k = 0; k < static_cast<int>(tracks_.size()); ++k) {
    Work& w = work[k];
    const TrackedHypothesis& old = tracks_[k];
    if (w.moved || old.num_confirmed <= 0) continue;
    const bool stayed = w.u.status == HypothesisUpdate::Status::kNotInChange || w.small_motion;
    if (!stayed || (any_moved && old.id != focus_id)) continue;
    TrackedHypothesis t = old;
    const Eigen::Isometry3d X = w.small_motion ? w.u.X_new_old : Eigen::Isometry3d::Identity();
    t.points = old.confirmed().transformed(X);
    const Eigen::Isometry3d X_CW = after.X_WC.inverse();
    for (std::size_t i = 0; i < t.points.size(); ++i) {
      const auto uv = after.camera.project(X_CW * t.points.points_W[i].cast<double>());
      t.points.pixels[i] = uv ? Eigen::Vector2i(static_cast<int>(std::lround(uv->x())),
                                                static_cast<int>(std::lround(uv->y())))
                              : PointCloud::noPixel();
    }
    t.num_confirmed = static_cast<int>(t.points.size());
    t.X_now_first = X * t.X_now_first;
    std::size_t shared = 0;
    for (const Eigen::Vector2i& px : t.points.pixels) {
      if (px.x() < 0) continue;
      const int s_idx = scene.atPixel(px.x() / scene.stride * scene.stride,
                                      px.y() / scene.stride * scene.stride);
      shared += s_idx >= 0 && owner[s_idx] >= 0 ? 1 : 0;
    }
    if (static_cast<double>(shared) > config_.merge_overlap * static_cast<double>(t.points.size()))
      continue;
    w.u.reason += old.id == focus_id ? "; kept: the object being segmented did not move"
                                     : "; kept: nothing moved in this push";
    next.push_back(std::move(t));
  }
  for (const Work& w : work) out.updates.push_back(w.u);

  // §3.3.1: clusters of changed scene points no kept hypothesis explains become new hypotheses.
  std::vector<int> unexplained;
  for (int i = 0; i < static_cast<int>(scene.cloud.size()); ++i) {
    const Eigen::Vector2i px = scene.cloud.pixels[i];
    if (owner[i] >= 0 || changed.at<unsigned char>(px.y(), px.x()) == 0) continue;
    unexplained.push_back(i);
  }
  std::vector<std::vector<int>> clusters =
      euclideanClustersOrganized(scene, unexplained, config_.new_hypothesis_clustering);
  std::stable_sort(clusters.begin(), clusters.end(),
                   [](const auto& a, const auto& b) { return a.size() > b.size(); });
  for (const std::vector<int>& c : clusters) {
    if (out.num_new_hypotheses >= config_.max_new_hypotheses) break;
    Eigen::Vector3f lo = scene.cloud.points_W[c.front()], hi = lo;
    for (int i : c) {
      lo = lo.cwiseMin(scene.cloud.points_W[i]);
      hi = hi.cwiseMax(scene.cloud.points_W[i]);
    }
    const double extent = (hi - lo).maxCoeff();
    // A flat patch at one height is support surface the push uncovered, not an object.
    const bool flat = hi.z() - lo.z() < 0.01;
    if (flat || extent < config_.new_hypothesis_min_extent_m ||
        extent > config_.new_hypothesis_max_extent_m)
      continue;
    TrackedHypothesis t;
    t.id = next_id_++;
    t.origin = "changed_region";
    t.points = scene.cloud.subset(c);
    next.push_back(std::move(t));
    ++out.num_new_hypotheses;
  }
  tracks_ = std::move(next);
  refine_ms += msSince(f0);

  const TrackedHypothesis* s = selected();
  out.selected_id = s != nullptr ? s->id : -1;
  focus_id_ = out.selected_id;
  out.ms.relocalize_ms = reloc_ms;
  out.ms.refine_ms = refine_ms;
  out.ms.total_ms = msSince(t_start);
  int num_moved = 0;
  for (const HypothesisUpdate& u : out.updates)
    num_moved += u.status == HypothesisUpdate::Status::kMoved ? 1 : 0;
  std::ostringstream msg;
  msg << "push " << out.push_index + 1 << ": " << out.change.changed_fraction * 100.0
      << " % of the scene changed; " << num_moved << " of " << out.updates.size()
      << " hypotheses moved and verified, " << out.num_new_hypotheses
      << " new from changed regions; ";
  if (s != nullptr)
    msg << "selected " << s->id << " with " << s->num_confirmed << " confirmed points";
  else
    msg << "no confirmed hypothesis";
  out.message = msg.str();
  return out;
}

}  // namespace nudge
