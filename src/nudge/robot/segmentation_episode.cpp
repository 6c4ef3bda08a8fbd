#include "nudge/robot/segmentation_episode.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/geometry/kdtree.hpp"

namespace nudge::robot {
namespace {

/// The candidates to push, best first (never an excluded one): the selected tracked hypothesis
/// (the object being segmented), then the other tracked ones by confirmed points (§3.4.2), then those without confirmed points (new from changed
/// regions) as the push planner would rank initial hypotheses.
std::vector<ObjectHypothesis> pushCandidates(const InteractiveSegmenter& segmenter,
                                             std::vector<std::string>* labels) {
  std::vector<const TrackedHypothesis*> tracks;
  for (const TrackedHypothesis& t : segmenter.hypotheses())
    if (!segmenter.isExcluded(t)) tracks.push_back(&t);
  const TrackedHypothesis* selected = segmenter.selected();
  std::stable_sort(tracks.begin(), tracks.end(), [&](const auto* a, const auto* b) {
    if ((a == selected) != (b == selected)) return a == selected;
    if (a->num_confirmed != b->num_confirmed) return a->num_confirmed > b->num_confirmed;
    return a->points.size() > b->points.size();
  });
  std::vector<ObjectHypothesis> out;
  for (const TrackedHypothesis* t : tracks) {
    out.push_back(InteractiveSegmenter::toObjectHypothesis(*t));
    labels->push_back("tracked " + std::to_string(t->id));
  }
  return out;
}

/// Scene points in the box the hand occupies at the push's start: along the push within the
/// hand's reach ahead and behind, across it within the hand's half width plus 1 cm, above the
/// fingertips' height minus 1 cm (table points are lower).
int startObstruction(const PushPlan& plan, const PointCloud& scene,
                     const PushPlannerConfig& config) {
  const Eigen::Vector3d d = plan.direction_W;
  const Eigen::Vector3d across(-d.y(), d.x(), 0.0);
  const double along_max = pushHandHalfSizeM(config.hand, config.push_tilt_rad) + 0.01;
  const double across_max = config.hand.palm_half_m.y() + 0.01;
  int n = 0;
  for (const Eigen::Vector3f& p : scene.points_W) {
    const Eigen::Vector3d q = p.cast<double>() - plan.start_W;
    if (q.z() < -0.01) continue;
    if (std::abs(q.dot(d)) <= along_max && std::abs(q.dot(across)) <= across_max) ++n;
  }
  return n;
}

/// The push of `h` whose start is least obstructed in `scene` (§3.2.2 retries a blocked descent;
/// starting where nothing is in the way avoids most of them): the planner's direction towards the
/// central point first, then the directions 45, 90 and 135 deg to either side and the opposite
/// one; each further 45 deg costs as much as `kPointsPer45Deg` obstructing points, so that the
/// central direction wins unless it is clearly blocked.
/// `failed` holds the directions of earlier pushes of the same object that did not move it
/// (blocked by the heap, or the hand stopped by the force limit): a direction within 60 deg of
/// one costs as much as kFailedCost obstructing points, so the next push comes from elsewhere.
PushPlan planClearPush(const ObjectHypothesis& h, const PointCloud& scene,
                       const PushPlannerConfig& config,
                       const std::vector<Eigen::Vector3d>& failed) {
  constexpr double kPointsPer45Deg = 15.0;
  constexpr double kFailedCost = 1000.0;
  const Eigen::Vector3d d0 = defaultPushDirection(h, config);
  PushPlan best;
  double best_cost = std::numeric_limits<double>::infinity();
  for (int step : {0, 1, -1, 2, -2, 3, -3, 4}) {
    if (best.valid && best_cost == 0.0) break;
    const double a = step * M_PI / 4.0;
    const Eigen::Vector3d d(std::cos(a) * d0.x() - std::sin(a) * d0.y(),
                            std::sin(a) * d0.x() + std::cos(a) * d0.y(), 0.0);
    PushPlan plan = step == 0 ? planPush(h, config) : planPushAlong(h, d, config);
    if (!plan.valid) {
      if (!best.valid && best.reason.empty()) best = std::move(plan);  // keep a reason
      continue;
    }
    double cost = startObstruction(plan, scene, config) + kPointsPer45Deg * std::abs(step);
    for (const Eigen::Vector3d& f : failed)
      if (f.dot(plan.direction_W) > 0.5) cost += kFailedCost;
    if (!best.valid || cost < best_cost) {
      best = std::move(plan);
      best_cost = cost;
    }
  }
  return best;
}

}  // namespace

std::string EpisodeConfig::validate() const {
  std::ostringstream e;
  if (num_pushes < 1)
    e << "num_pushes = " << num_pushes << " must be >= 1";
  else if (background_frames < 1)
    e << "background_frames = " << background_frames << " must be >= 1";
  else if (!(settle_s >= 0.0))
    e << "settle_s = " << settle_s << " must be >= 0";
  else if (max_restarts < 0)
    e << "max_restarts = " << max_restarts << " must be >= 0";
  else if (const std::string s0 = hypotheses.validate(); !s0.empty())
    e << "hypotheses." << s0;
  else if (const std::string s1 = segmenter.validate(); !s1.empty())
    e << "segmenter." << s1;
  else if (const std::string s2 = planner.validate(); !s2.empty())
    e << "planner." << s2;
  else if (!(initial_max_object_radius_m >= 0.0))
    e << "initial_max_object_radius_m = " << initial_max_object_radius_m << " must be >= 0";
  else if (!(excluded_radius_m > 0.0 && excluded_radius_m <= 0.2))
    e << "excluded_radius_m = " << excluded_radius_m << " must be in (0, 0.2]";
  else if (!(excluded_share > 0.0 && excluded_share <= 1.0))
    e << "excluded_share = " << excluded_share << " must be in (0, 1]";
  else if (!(max_object_width_m >= 0.0))
    e << "max_object_width_m = " << max_object_width_m << " must be >= 0";
  else if (!(min_object_height_m >= 0.0 && min_object_height_m <= 0.1))
    e << "min_object_height_m = " << min_object_height_m << " must be in [0, 0.1]";
  else if (max_abandoned_pushes < 0)
    e << "max_abandoned_pushes = " << max_abandoned_pushes << " must be >= 0";
  else if (const std::string s3 = executor.validate(); !s3.empty())
    e << "executor." << s3;
  return e.str();
}

namespace {

/// The initial hypotheses not lying on the excluded objects (EpisodeConfig::excluded_W and those
/// abandoned since).
std::vector<ObjectHypothesis> withoutExcluded(const std::vector<ObjectHypothesis>& hypotheses,
                                              const InteractiveSegmenter& segmenter) {
  std::vector<ObjectHypothesis> kept;
  for (const ObjectHypothesis& h : hypotheses)
    if (!segmenter.isExcluded(h.points.points_W)) kept.push_back(h);
  return kept;
}

/// The perception side of an episode: the initial hypotheses (§3.1), each push's analysis
/// (§3.3-3.4) and the restarts with new hypotheses (§3.3.1). The live episode and the replay of
/// a recording both go through it, so that a recording analysed offline takes exactly the steps
/// the live episode took; only the choice and execution of the pushes stay with the live one.
class EpisodeAnalysis {
 public:
  explicit EpisodeAnalysis(const EpisodeConfig& config)
      : config_(config), segmenter_(config.segmenter) {
    segmenter_.setExcluded(config.excluded_W, config.excluded_radius_m, config.excluded_share);
  }

  /// §3.1 on the episode's first frame (taken with the hand out of view).
  void begin(const RgbdFrame& frame) {
    result_.initial_frame = frame;
    if (config_.min_object_height_m > 0.0 || config_.segmenter.support_margin_m >= 0.0) {
      const SupportPlaneFit fit = frameSupportPlane(frame, config_.hypotheses.height);
      if (fit.valid) support_W_ = fit.plane_W;
    }
    segmenter_.setSupportPlane(support_W_);
    result_.initial = generateHypotheses(frame, config_.hypotheses);
    initial_ = result_.initial.hypotheses;
    segmenter_.setInitialHypotheses(initial_);
    fresh_ = true;
  }

  /// Nothing tracked could be pushed: start again with new hypotheses from `latest`, unless the
  /// restart budget is spent or the hypotheses are new ones already. Returns whether it did.
  bool restartBeforePush(const RgbdFrame& latest) {
    if (result_.restarts >= config_.max_restarts || fresh_) return false;
    ++result_.restarts;
    result_.initial = generateHypotheses(latest, config_.hypotheses);
    initial_ = result_.initial.hypotheses;
    segmenter_.setInitialHypotheses(initial_);
    fresh_ = true;
    return true;
  }

  /// A frame recorded before the next push (§3.3.1).
  void addBackground(const RgbdFrame& frame) { segmenter_.addBackground(frame); }

  /// Analyses `rec.after`, the frame after the push along `rec.plan.direction_W`: sets
  /// rec.update, rec.selected_id, rec.restarted and rec.hypotheses.
  void analyse(PushRecord& rec) {
    rec.update = segmenter_.update(rec.after, rec.plan.direction_W);
    fresh_ = false;
    const TrackedHypothesis* selected = segmenter_.selected();
    rec.selected_id = selected != nullptr ? selected->id : -1;
    if (selected == nullptr) {
      // §3.3.1: the push failed to move anything (or what moved was not recognised) and nothing
      // is being segmented yet: start again with new hypotheses from the frame after it. (With an
      // object already segmented, a push that moved nothing is tried again from another
      // direction instead, keeping what the earlier pushes confirmed.)
      rec.restarted = true;
      if (result_.restarts < config_.max_restarts) {
        ++result_.restarts;
        result_.initial = generateHypotheses(rec.after, config_.hypotheses);
        // Keep hypotheses made from changed regions: they are where something did move.
        std::vector<ObjectHypothesis> merged = result_.initial.hypotheses;
        for (const TrackedHypothesis& t : segmenter_.hypotheses()) {
          ObjectHypothesis h = InteractiveSegmenter::toObjectHypothesis(t);
          h.id = static_cast<int>(merged.size());
          merged.push_back(std::move(h));
        }
        initial_ = std::move(merged);
        segmenter_.setInitialHypotheses(initial_);
        fresh_ = true;
      }
    }
    abandonIfNoObject(rec);
    rec.hypotheses = segmenter_.hypotheses();
  }

  /// EpisodeConfig::min_object_height_m and max_object_width_m: abandons the selected
  /// hypothesis while its confirmed points lie flat on the support or are too wide already, and
  /// selects the next.
  void abandonIfNoObject(PushRecord& rec) {
    for (;;) {
      const TrackedHypothesis* selected = segmenter_.selected();
      if (selected == nullptr) return;
      const std::vector<Eigen::Vector3f>& confirmed = selected->confirmed().points_W;
      std::ostringstream why;
      why.precision(3);
      const double height = support_W_.isZero() || config_.min_object_height_m <= 0.0
                                ? std::numeric_limits<double>::quiet_NaN()
                                                : heightQuantile(confirmed, support_W_, 0.9);
      // The width only when the height passed (narrowestHorizontalWidth sorts 36 projections).
      const double width = height < config_.min_object_height_m || config_.max_object_width_m <= 0.0
                               ? 0.0
                               : narrowestHorizontalWidth(confirmed);
      if (height < config_.min_object_height_m)
        why << "hypothesis " << selected->id << " lies flat on the support (90 % of it below "
            << 100.0 * height << " cm), not an object";
      else if (width > config_.max_object_width_m)
        why << "hypothesis " << selected->id << " is " << 100.0 * width
            << " cm wide at its narrowest, more than " << 100.0 * config_.max_object_width_m << " cm";
      else
        return;
      if (rec.abandoned_id < 0) {  // the first one is reported
        rec.abandoned_id = selected->id;
        rec.abandoned_reason = why.str();
      }
      segmenter_.exclude(selected->id);
      const TrackedHypothesis* next = segmenter_.selected();
      rec.selected_id = next != nullptr ? next->id : -1;
    }
  }

  /// The tracked hypotheses are initial ones (nothing pushed since they were made).
  bool fresh() const { return fresh_; }
  /// The hypotheses given to the segmenter when it last started.
  const std::vector<ObjectHypothesis>& initialHypotheses() const { return initial_; }
  const InteractiveSegmenter& segmenter() const { return segmenter_; }
  const RgbdFrame& initialFrame() const { return result_.initial_frame; }

  /// The episode's result: `pushes` in order, the final segmentation, a one-line message with
  /// `end_reason` (why the episode ended before its push budget; empty if it did not).
  EpisodeResult finish(std::vector<PushRecord> pushes, const std::string& end_reason) {
    EpisodeResult result = std::move(result_);
    result.pushes = std::move(pushes);
    const PushRecord* last = result.pushes.empty() ? nullptr : &result.pushes.back();
    if (last != nullptr && last->selected_id >= 0) {
      for (const TrackedHypothesis& t : last->hypotheses) {
        if (t.id == last->selected_id) result.segmentation = t;
      }
      result.segmented = result.segmentation.num_confirmed > 0;
    }
    std::ostringstream msg;
    msg << result.pushes.size() << " pushes, " << result.restarts << " restarts; ";
    if (result.segmented)
      msg << "segmented hypothesis " << result.segmentation.id << " with "
          << result.segmentation.num_confirmed << " confirmed points";
    else
      msg << "no object segmented";
    if (!end_reason.empty()) msg << "; ended " << end_reason;
    result.message = msg.str();
    return result;
  }

 private:
  const EpisodeConfig& config_;
  InteractiveSegmenter segmenter_;
  EpisodeResult result_;  // initial frame and hypotheses, restarts
  std::vector<ObjectHypothesis> initial_;
  bool fresh_ = true;
  /// The support plane of the first frame (zero if none was found, or neither min_object_height_m
  /// nor the segmenter's support test needs it).
  Eigen::Vector4d support_W_ = Eigen::Vector4d::Zero();
};

double secondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

double heightQuantile(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector4d& support_W,
                      double share) {
  NUDGE_CHECK(share >= 0.0 && share <= 1.0, "heightQuantile: share ", share, " not in [0, 1]");
  if (points.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::vector<double> h;
  h.reserve(points.size());
  for (const Eigen::Vector3f& p : points) h.push_back(support_W.head<3>().dot(p.cast<double>()) + support_W.w());
  const std::size_t k = std::min(h.size() - 1, static_cast<std::size_t>(share * static_cast<double>(h.size())));
  std::nth_element(h.begin(), h.begin() + static_cast<std::ptrdiff_t>(k), h.end());
  return h[k];
}

double narrowestHorizontalWidth(const std::vector<Eigen::Vector3f>& points) {
  if (points.size() < 10) return 0.0;
  std::vector<float> s(points.size());
  double narrowest = std::numeric_limits<double>::infinity();
  const std::size_t lo = points.size() / 50, hi = points.size() - 1 - points.size() / 50;
  for (int k = 0; k < 36; ++k) {
    const float c = static_cast<float>(std::cos(k * M_PI / 36)), n = static_cast<float>(std::sin(k * M_PI / 36));
    for (std::size_t i = 0; i < points.size(); ++i) s[i] = c * points[i].x() + n * points[i].y();
    std::nth_element(s.begin(), s.begin() + static_cast<std::ptrdiff_t>(lo), s.end());
    const float a = s[lo];
    std::nth_element(s.begin(), s.begin() + static_cast<std::ptrdiff_t>(hi), s.end());
    narrowest = std::min(narrowest, static_cast<double>(s[hi] - a));
  }
  return narrowest;
}

EpisodeResult runSegmentationEpisode(Robot& robot, Camera& camera, const EpisodeConfig& config,
                                     const PushObserver& observer) {
  if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL("EpisodeConfig: ", e);
  EpisodeAnalysis analysis(config);
  std::vector<PushRecord> pushes;
  std::string end_reason;  // why the episode ended before its push budget, if it did

  // §3.1 on a frame with the hand out of view.
  robot.park();
  analysis.begin(camera.capture());

  RgbdFrame latest = analysis.initialFrame();
  // Pushes that did not move what they pushed, by where it was: hypothesis ids change with every
  // restart, while an object that did not move is still where it was (the power drill, seen
  // anew after each restart, was pushed along the same blocked direction every time).
  struct FailedPush {
    Eigen::Vector3d center_W;
    Eigen::Vector3d direction_W;
  };
  std::vector<FailedPush> failed_pushes;
  // The directions of failed pushes of an object within kSameObjectM of `center_W` (horizontally:
  // less than the 2 cm noise threshold of §3.3.4 plus the centroid shift of a hypothesis made
  // anew from another part of the same object).
  constexpr double kSameObjectM = 0.04;
  const auto failedDirections = [&](const Eigen::Vector3d& center_W) {
    std::vector<Eigen::Vector3d> out;
    for (const FailedPush& f : failed_pushes)
      if ((f.center_W - center_W).head<2>().norm() < kSameObjectM) out.push_back(f.direction_W);
    return out;
  };
  bool restarted_before = false;  // new hypotheses were made since the last push
  // Pushes spent on objects abandoned as too wide are given back, up to max_abandoned_pushes.
  int given_back = 0, since_abandoned = 0;
  for (int push = 0; push < config.num_pushes + given_back; ++push) {
    const auto t0 = std::chrono::steady_clock::now();
    PushRecord rec;
    rec.index = push;
    rec.new_hypotheses_before = restarted_before;

    // What to push: the planner's choice among initial hypotheses, else the tracked ranking.
    std::vector<ObjectHypothesis> candidates;
    std::vector<std::string> labels;
    if (analysis.fresh()) {
      const std::vector<ObjectHypothesis>& initial = analysis.initialHypotheses();
      PushPlannerConfig initial_planner = config.planner;
      if (config.initial_max_object_radius_m > 0.0)
        initial_planner.max_object_radius_m =
            std::min(initial_planner.max_object_radius_m, config.initial_max_object_radius_m);
      const std::vector<ObjectHypothesis> allowed = withoutExcluded(initial, analysis.segmenter());
      const int i = choosePushHypothesis(allowed, initial_planner);
      if (i >= 0) {
        candidates.push_back(allowed[static_cast<std::size_t>(i)]);
        labels.push_back("initial " + std::to_string(allowed[static_cast<std::size_t>(i)].id));
      }
    } else {
      candidates = pushCandidates(analysis.segmenter(), &labels);
    }
    const OrganizedCloud scene_now = makeOrganizedCloud(latest, config.segmenter.cloud);
    for (std::size_t c = 0; c < candidates.size() && !rec.plan.valid; ++c) {
      rec.plan = planClearPush(candidates[c], scene_now.cloud, config.planner,
                               failedDirections(candidates[c].centroid_W));
      rec.target = labels[c];
      if (!rec.plan.valid) rec.skipped.push_back(labels[c] + ": " + rec.plan.reason);
    }
    if (!rec.plan.valid) {
      end_reason = "before push " + std::to_string(push + 1) + ": nothing pushable (" +
                   (candidates.empty() ? std::string("no hypotheses") : rec.plan.reason) + ")";
      // Start again from the current frame (a restart is not a push).
      if (!analysis.restartBeforePush(latest)) break;
      end_reason.clear();
      restarted_before = true;
      --push;
      continue;
    }
    restarted_before = false;

    // §3.3.1: n frames before the push (the hand is parked, out of view).
    robot.park();
    for (int f = 0; f < config.background_frames; ++f) {
      RgbdFrame frame = camera.capture();
      if (f == 0) rec.before = frame;
      analysis.addBackground(frame);
      rec.background.push_back(std::move(frame));  // shares the pixels, no copy
    }

    rec.execution = executePush(robot, rec.plan, config.executor);
    robot.wait(config.settle_s);
    rec.after = camera.capture();
    latest = rec.after;
    analysis.analyse(rec);
    // Remember a direction that did not move the pushed hypothesis (initial or tracked).
    {
      bool moved = false;
      for (const HypothesisUpdate& u : rec.update.updates)
        moved = moved ||
                (u.id == rec.plan.hypothesis_id && u.status == HypothesisUpdate::Status::kMoved);
      if (!moved) failed_pushes.push_back({rec.plan.object_center_W, rec.plan.direction_W});
    }
    ++since_abandoned;
    if (rec.abandoned_id >= 0) {
      given_back += std::min(since_abandoned, config.max_abandoned_pushes - given_back);
      since_abandoned = 0;
    }
    rec.seconds = secondsSince(t0);
    pushes.push_back(std::move(rec));
    if (observer) observer(pushes.back());
    // The observer has seen (and perhaps recorded) the background frames; only the first is kept.
    pushes.back().background.clear();
    pushes.back().background.shrink_to_fit();
  }
  return analysis.finish(std::move(pushes), end_reason);
}

EpisodeResult replaySegmentationEpisode(const std::vector<ExecutedPush>& pushes,
                                        const RecordedFrameLoader& load,
                                        const EpisodeConfig& config,
                                        const PushObserver& observer) {
  if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL("EpisodeConfig: ", e);
  EpisodeAnalysis analysis(config);
  std::vector<PushRecord> records;
  analysis.begin(load(-1, 0));
  RgbdFrame latest = analysis.initialFrame();
  for (std::size_t p = 0; p < pushes.size(); ++p) {
    const auto t0 = std::chrono::steady_clock::now();
    const ExecutedPush& executed = pushes[p];
    const int push = static_cast<int>(p);
    PushRecord rec;
    rec.index = push;
    rec.target = executed.target;
    rec.plan = executed.plan;
    rec.execution = executed.execution;
    rec.new_hypotheses_before = executed.new_hypotheses_before;
    // As the live episode did when nothing tracked was pushable (it does nothing if the live
    // one could not have either: budget spent, or new hypotheses already).
    if (executed.new_hypotheses_before) analysis.restartBeforePush(latest);
    for (int f = 0; f < executed.num_background_frames; ++f) {
      RgbdFrame frame = load(push, f);
      if (f == 0) rec.before = frame;
      analysis.addBackground(frame);
    }
    rec.after = load(push, executed.num_background_frames);
    latest = rec.after;
    analysis.analyse(rec);
    rec.seconds = secondsSince(t0);
    records.push_back(std::move(rec));
    if (observer) observer(records.back());
  }
  return analysis.finish(std::move(records), "");
}

}  // namespace nudge::robot
