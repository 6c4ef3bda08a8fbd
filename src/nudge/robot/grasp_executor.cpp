#include "nudge/robot/grasp_executor.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/geometry/kdtree.hpp"
#include "nudge/geometry/point_cloud.hpp"

namespace nudge::robot {
namespace {

/// A point's depth along the view of `frame` and the depth seen at its pixel, for the object
/// checks (contradictedShare, checkLift); nullopt when it is not in view or the pixel has none.
struct DepthPair {
  double own = 0, seen = 0;
};
std::optional<DepthPair> depthAt(const RgbdFrame& frame, const Eigen::Isometry3d& X_CW,
                                 const Eigen::Vector3d& p_W) {
  const Eigen::Vector3d p_C = X_CW * p_W;
  const auto uv = frame.camera.project(p_C);
  if (!uv) return std::nullopt;
  const int u = static_cast<int>(std::lround(uv->x())), v = static_cast<int>(std::lround(uv->y()));
  if (u < 0 || v < 0 || u >= frame.depth_m.cols || v >= frame.depth_m.rows) return std::nullopt;
  const float z = frame.depth_m.at<float>(v, u);
  if (!(z > 0.0f)) return std::nullopt;
  return DepthPair{p_C.z(), z};
}

/// The tracked frames a measured calibration error is averaged over: the last half second
/// before the hand stopped, when the tracker has converged and the hand is nearest the object.
constexpr std::size_t kTrackedFrames = 15;

/// The calibration error the tracker measured (tracked^-1 * believed) over the last
/// kTrackedFrames of `measured` (not empty), and how many frames that was.
Eigen::Isometry3d trackedCalibration(const std::vector<Eigen::Isometry3d>& measured, int* frames) {
  const std::size_t n = std::min(measured.size(), kTrackedFrames);
  *frames = static_cast<int>(n);
  return meanPose({measured.end() - static_cast<std::ptrdiff_t>(n), measured.end()});
}

template <typename T>
std::string fault(const char* type, const char* field, const T& value,
                  const std::string& constraint) {
  std::ostringstream os;
  os << type << '.' << field << " = " << value << " must be " << constraint;
  return os.str();
}

bool positive(double v) { return std::isfinite(v) && v > 0; }
bool nonNegative(double v) { return std::isfinite(v) && v >= 0; }

double deg2rad(double deg) { return deg * M_PI / 180.0; }

/// Rotation by `angle` about `axis_G` (unit, in G) through the point (0, 0, pivot_z) of G.
Eigen::Isometry3d rotationAboutPivot(const Eigen::Vector3d& axis_G, double angle, double pivot_z) {
  const Eigen::Vector3d pivot(0, 0, pivot_z);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(angle, axis_G).toRotationMatrix();
  X.translation() = pivot - X.linear() * pivot;
  return X;
}

/// +1 for the finger jaw (+y of G), -1 for the thumb (-y).
double jawSign(int jaw) { return jaw == 1 ? 1.0 : -1.0; }

/// The pose reached from `from` by moving d along its approach axis z (negative: back).
Eigen::Isometry3d alongApproach(const Eigen::Isometry3d& from, double d) {
  Eigen::Isometry3d X = from;
  X.translation() += d * from.linear().col(2);
  return X;
}

/// Shortest-path blend of two poses (t in [0, 1]).
Eigen::Isometry3d interpolate(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double t) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = (1 - t) * a.translation() + t * b.translation();
  X.linear() = Eigen::Quaterniond(a.linear()).slerp(t, Eigen::Quaterniond(b.linear()))
                   .toRotationMatrix();
  return X;
}

std::string mm(double m) {
  std::ostringstream os;
  os.precision(1);
  os << std::fixed << m * 1000.0 << " mm";
  return os.str();
}

}  // namespace

const char* toString(ReactionStrategy strategy) {
  switch (strategy) {
    case ReactionStrategy::kRandomRotation: return "random";
    case ReactionStrategy::kTranslate: return "translate";
    case ReactionStrategy::kRotate: return "rotate";
    case ReactionStrategy::kCombined: return "combined";
    case ReactionStrategy::kTracked: return "tracked";
  }
  return "?";
}

ReactionStrategy parseReactionStrategy(const std::string& name) {
  for (ReactionStrategy s : {ReactionStrategy::kRandomRotation, ReactionStrategy::kTranslate,
                             ReactionStrategy::kRotate, ReactionStrategy::kCombined,
                             ReactionStrategy::kTracked}) {
    if (name == toString(s)) return s;
  }
  throw Error("unknown reaction strategy '" + name +
              "' (expected random, translate, rotate, combined or tracked)");
}

const char* toString(GraspExecutionResult::Outcome outcome) {
  switch (outcome) {
    case GraspExecutionResult::Outcome::kHeld: return "held";
    case GraspExecutionResult::Outcome::kClosedOnNothing: return "closed_on_nothing";
    case GraspExecutionResult::Outcome::kDropped: return "dropped";
    case GraspExecutionResult::Outcome::kGaveUp: return "gave_up";
    case GraspExecutionResult::Outcome::kObjectLost: return "object_lost";
    case GraspExecutionResult::Outcome::kNotLifted: return "not_lifted";
  }
  return "?";
}

std::string ReactionConfig::validate() const {
  const char* t = "ReactionConfig";
  if (!(nonNegative(random_rotation_deg) && random_rotation_deg <= 90))
    return fault(t, "random_rotation_deg", random_rotation_deg, "in [0, 90]");
  if (!nonNegative(translate_m)) return fault(t, "translate_m", translate_m, ">= 0 and finite");
  if (!(nonNegative(rotate_deg) && rotate_deg <= 90))
    return fault(t, "rotate_deg", rotate_deg, "in [0, 90]");
  if (!(nonNegative(combined_deg) && combined_deg <= 90))
    return fault(t, "combined_deg", combined_deg, "in [0, 90]");
  if (!nonNegative(combined_m)) return fault(t, "combined_m", combined_m, ">= 0 and finite");
  if (!std::isfinite(pivot_z_m)) return fault(t, "pivot_z_m", pivot_z_m, "finite");
  if (!(reversal_scale > 0 && reversal_scale <= 1))
    return fault(t, "reversal_scale", reversal_scale, "in (0, 1]");
  if (!nonNegative(tracked_step_m)) return fault(t, "tracked_step_m", tracked_step_m, ">= 0 and finite");
  return {};
}

Eigen::Isometry3d correctiveOffset(ReactionStrategy strategy, int colliding_jaw,
                                   const ReactionConfig& config, Rng& rng) {
  const std::string error = config.validate();
  NUDGE_CHECK(error.empty(), error);
  NUDGE_CHECK(colliding_jaw >= -1 && colliding_jaw <= 1, "correctiveOffset: colliding_jaw ",
              colliding_jaw, " must be -1, 0 or 1");
  if (strategy == ReactionStrategy::kRandomRotation) {
    const double phi = rng.uniform(0.0, 2.0 * M_PI);
    const Eigen::Vector3d axis(std::cos(phi), std::sin(phi), 0.0);
    return rotationAboutPivot(axis, deg2rad(config.random_rotation_deg), config.pivot_z_m);
  }
  const int jaw = colliding_jaw >= 0 ? colliding_jaw : static_cast<int>(rng.index(2));
  const double s = jawSign(jaw);
  // Translation towards the colliding jaw: along s * y_G (perpendicular to the approach z_G).
  auto translation = [&](double d) {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = Eigen::Vector3d(0, s * d, 0);
    return X;
  };
  // Rotation about x_G through the pivot behind the grasp centre: a positive angle about x turns
  // z towards -y, i.e. the fingertips (ahead of the pivot) towards -y. The colliding jaw's
  // fingertip should swing outwards, towards its own side s: angle = -s * |angle|.
  auto rotation = [&](double deg) {
    return rotationAboutPivot(Eigen::Vector3d::UnitX(), -s * deg2rad(deg), config.pivot_z_m);
  };
  switch (strategy) {
    case ReactionStrategy::kTranslate: return translation(config.translate_m);
    case ReactionStrategy::kTracked: return translation(config.tracked_step_m);
    case ReactionStrategy::kRotate: return rotation(config.rotate_deg);
    case ReactionStrategy::kCombined:
      return translation(config.combined_m) * rotation(config.combined_deg);
    case ReactionStrategy::kRandomRotation: break;
  }
  return Eigen::Isometry3d::Identity();
}

grasp::GripperModel toGripperModel(const HandGeometry& hand) {
  grasp::GripperModel g;
  g.max_width_m = hand.max_width_m;
  g.pad_half_m = hand.fingertip_half_m;
  g.pad_center_z_m = hand.fingertip_center_z_m;
  g.finger_half_m = hand.finger_half_m;
  g.finger_center_z_m = hand.finger_center_z_m;
  g.palm_half_m = hand.palm_half_m;
  g.palm_center_z_m = hand.palm_center_z_m;
  g.forearm_radius_m = hand.forearm_radius_m;
  g.forearm_length_m = hand.forearm_length_m;
  g.grip_force_n = hand.grip_force_n;
  g.pad_friction = hand.pad_friction;
  g.pad_torsional_friction_m = hand.pad_torsional_friction_m;
  return g;
}

GraspTarget GraspTarget::fromCandidate(const grasp::GraspCandidate& c,
                                       const std::vector<Eigen::Vector3f>& object_W,
                                       const grasp::GripperModel& gripper) {
  GraspTarget t;
  t.X_WG = c.X_WG;
  t.X_WG_pregrasp = c.X_WG_pregrasp;
  t.width_m = c.width_m;
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max()), hi = -lo;
  const Eigen::Isometry3d X_GW = c.X_WG.inverse();
  // The gripper's envelope across the approach (palm and open jaws), widened by 1 cm.
  const double half_x = std::max(gripper.palm_half_m.x(), gripper.pad_half_m.x()) + 0.01;
  const double half_y = std::max(gripper.palm_half_m.y(),
                                 0.5 * c.width_m + 2.0 * gripper.pad_half_m.y()) + 0.01;
  const double front_z = gripper.pad_center_z_m + gripper.pad_half_m.z();
  double first = 0;
  for (const Eigen::Vector3f& p : object_W) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
    const Eigen::Vector3d q = X_GW * p.cast<double>();
    if (std::abs(q.x()) <= half_x && std::abs(q.y()) <= half_y)
      first = std::max(first, front_z - q.z());  // travel left when the front reaches q
  }
  t.object_extent_m = object_W.empty() ? 0.12 : static_cast<double>((hi - lo).maxCoeff());
  t.first_contact_m = first;
  t.object_W = object_W;
  return t;
}

CorrectionSequence::CorrectionSequence(ReactionStrategy strategy, const ReactionConfig& config,
                                       std::uint64_t seed)
    : strategy_(strategy), config_(config), rng_(std::make_unique<Rng>(seed)) {
  const std::string error = config.validate();
  NUDGE_CHECK(error.empty(), error);
}

CorrectionSequence::~CorrectionSequence() = default;

Eigen::Isometry3d CorrectionSequence::next(int colliding_jaw) {
  const Eigen::Isometry3d full = correctiveOffset(strategy_, colliding_jaw, config_, *rng_);
  if (strategy_ != ReactionStrategy::kRandomRotation && colliding_jaw >= 0 && last_jaw_ >= 0 &&
      colliding_jaw != last_jaw_)
    scale_ *= config_.reversal_scale;
  if (colliding_jaw >= 0) last_jaw_ = colliding_jaw;
  if (scale_ == 1.0) return full;
  // The same motion scaled: translation times scale, rotation angle times scale.
  const Eigen::AngleAxisd aa(full.linear());
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(scale_ * aa.angle(), aa.axis()).toRotationMatrix();
  // Keep the pivot fixed: a rotation about a point p is R x + (p - R p); scale that translation
  // part consistently by recomputing it for the scaled rotation, then add the scaled pure shift.
  const Eigen::Vector3d pivot(0, 0, config_.pivot_z_m);
  const Eigen::Vector3d rot_shift = pivot - full.linear() * pivot;
  const Eigen::Vector3d pure_shift = full.translation() - rot_shift;
  X.translation() = (pivot - X.linear() * pivot) + scale_ * pure_shift;
  return X;
}

double contradictedShare(const RgbdFrame& frame, const std::vector<Eigen::Vector3f>& object_W,
                         double gone_m) {
  if (frame.depth_m.empty() || frame.depth_m.type() != CV_32FC1) return -1;
  const Eigen::Isometry3d X_CW = frame.X_WC.inverse();
  int seen = 0, contradicted = 0;
  for (const Eigen::Vector3f& p : object_W) {
    const std::optional<DepthPair> d = depthAt(frame, X_CW, p.cast<double>());
    if (!d) continue;
    ++seen;
    if (d->seen > d->own + gone_m) ++contradicted;
  }
  return seen > 0 ? static_cast<double>(contradicted) / seen : -1.0;
}

LiftEvidence checkLift(const RgbdFrame& after, const std::vector<Eigen::Vector3f>& object_W,
                       const Eigen::Vector3d& lift_W, double fit_m, double gone_m,
                       double support_band_m) {
  LiftEvidence e;
  if (object_W.empty() || after.depth_m.empty() || after.depth_m.type() != CV_32FC1) return e;
  float lowest = object_W.front().z();
  for (const Eigen::Vector3f& p : object_W) lowest = std::min(lowest, p.z());
  const Eigen::Isometry3d X_CW = after.X_WC.inverse();
  enum class Seen { kFits, kGone, kNoEvidence };
  const auto test = [&](const Eigen::Vector3d& p_W) {
    const std::optional<DepthPair> d = depthAt(after, X_CW, p_W);
    if (!d) return Seen::kNoEvidence;
    if (std::abs(d->seen - d->own) <= fit_m) return Seen::kFits;
    return d->seen > d->own + gone_m ? Seen::kGone : Seen::kNoEvidence;
  };
  for (const Eigen::Vector3f& p : object_W) {
    if (p.z() < lowest + support_band_m) continue;
    const Seen where_it_was = test(p.cast<double>());
    if (where_it_was == Seen::kNoEvidence) continue;
    const Seen where_lifted = test(p.cast<double>() + lift_W);
    if (where_it_was == Seen::kFits && where_lifted == Seen::kGone) ++e.stayed;
    if (where_it_was == Seen::kGone && where_lifted == Seen::kFits) ++e.rose;
    if (where_it_was == Seen::kGone && where_lifted == Seen::kGone) ++e.lagged;
  }
  return e;
}

/// The held surface's low point is its kLowRank-th lowest cell (a few stray cells at its border
/// do not set it).
constexpr std::size_t kLowRank = 5;
/// The turns about the closing axis the contact test allows for, in steps of this [deg].
constexpr double kTurnStepDeg = 5.0;

LiftContact liftContact(const RgbdFrame& after, const RgbdFrame* before,
                        const std::vector<Eigen::Vector3f>& object_W, const Eigen::Vector3d& lift_W, const Eigen::Vector3d& jaws_W,
                        const Eigen::Vector3d& axis_W, double max_turn_deg, double member_m,
                        double seed_radius_m, double fit_m, double max_step_m, double reach_m,
                        double support_band_m) {
  LiftContact c;
  if (object_W.empty() || after.depth_m.empty() || after.depth_m.type() != CV_32FC1 ||
      !(axis_W.norm() > 0.0))
    return c;
  float lowest = object_W.front().z();
  std::vector<Eigen::Vector3f> lifted;
  lifted.reserve(object_W.size());
  for (const Eigen::Vector3f& p : object_W) {
    lowest = std::min(lowest, p.z());
    lifted.push_back(p + lift_W.cast<float>());
  }
  const float support_top = lowest + static_cast<float>(support_band_m);
  CloudConfig cloud_config;
  cloud_config.pixel_stride = 2;
  const OrganizedCloud scene = makeOrganizedCloud(after, cloud_config);
  const Eigen::Vector3f jaws = jaws_W.cast<float>();
  const KdTree3f model(std::move(lifted));
  const KdTree3f original(object_W);
  // The poses the held object can have taken: lifted, then turned about the closing axis
  // through the jaws by up to max_turn_deg either way.
  std::vector<Eigen::Matrix3f> turns_back;
  const Eigen::Vector3f axis = axis_W.normalized().cast<float>();
  const int steps = static_cast<int>(std::floor(max_turn_deg / kTurnStepDeg));
  for (int k = -steps; k <= steps; ++k)
    turns_back.push_back(
        Eigen::AngleAxisf(static_cast<float>(-k * kTurnStepDeg * M_PI / 180.0), axis).toRotationMatrix());
  const auto member2 = static_cast<float>(member_m * member_m);
  auto changedAt = [&](const Eigen::Vector2i& px) {
    if (before == nullptr || before->depth_m.size() != after.depth_m.size() ||
        before->depth_m.type() != CV_32FC1)
      return false;
    const float a = after.depth_m.at<float>(px.y(), px.x());
    const float b = before->depth_m.at<float>(px.y(), px.x());
    return a > 0.0f && b > 0.0f && std::abs(a - b) > static_cast<float>(fit_m);
  };
  const Eigen::Vector3f lift = lift_W.cast<float>();
  auto onSweptObject = [&](const Eigen::Vector3f& p) {
    for (const Eigen::Matrix3f& R : turns_back) {
      const KdNeighbor nb = original.nearest(jaws + R * (p - jaws) - lift);
      if (nb.index >= 0 && nb.sq_dist <= member2) return true;
    }
    return false;
  };
  const auto seed_r2 = static_cast<float>(seed_radius_m * seed_radius_m);
  const auto fit2 = static_cast<float>(fit_m * fit_m);
  const std::size_t n = scene.cloud.size();
  std::vector<float> dist(n, std::numeric_limits<float>::infinity());
  std::vector<int> queue;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f& p = scene.cloud.points_W[i];
    if ((p - jaws).squaredNorm() > seed_r2 || p.z() <= support_top) continue;
    const KdNeighbor nb = model.nearest(p);
    if (nb.index < 0 || nb.sq_dist > fit2) continue;
    dist[i] = 0.0f;
    queue.push_back(static_cast<int>(i));
  }
  c.seeds = static_cast<int>(queue.size());
  const auto step2 = static_cast<float>(max_step_m * max_step_m);
  for (std::size_t head = 0; head < queue.size(); ++head) {
    const auto i = static_cast<std::size_t>(queue[head]);
    ++c.grown;
    const Eigen::Vector3f& p = scene.cloud.points_W[i];
    if (p.z() <= support_top) {
      ++c.at_support;
      continue;
    }
    scene.forEachGridNeighbour(static_cast<int>(i), [&](int j) {
      const auto sj = static_cast<std::size_t>(j);
      const float d2 = (scene.cloud.points_W[sj] - p).squaredNorm();
      if (d2 > step2) return;
      const float d = dist[i] + std::sqrt(d2);
      if (d > reach_m || !std::isinf(dist[sj])) return;
      dist[sj] = d;
      // A cell the lift did not change that cannot be the object is a neighbour it touches.
      if (!changedAt(scene.cloud.pixels[sj]) && !onSweptObject(scene.cloud.points_W[sj])) return;
      queue.push_back(j);
    });
  }
  if (!queue.empty()) {
    std::vector<float> z;
    z.reserve(queue.size());
    for (int q : queue) z.push_back(scene.cloud.points_W[static_cast<std::size_t>(q)].z());
    const std::size_t k = std::min<std::size_t>(kLowRank, z.size() - 1);
    std::nth_element(z.begin(), z.begin() + static_cast<std::ptrdiff_t>(k), z.end());
    c.low_rise_m = static_cast<double>(z[k]) - static_cast<double>(lowest);
  }
  return c;
}

Eigen::Isometry3d meanPose(const std::vector<Eigen::Isometry3d>& poses) {
  Eigen::Isometry3d mean = Eigen::Isometry3d::Identity();
  if (poses.empty()) return mean;
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector4d q_sum = Eigen::Vector4d::Zero();
  const Eigen::Quaterniond q0(poses.front().linear());
  for (const Eigen::Isometry3d& X : poses) {
    t += X.translation();
    Eigen::Quaterniond q(X.linear());
    if (q.dot(q0) < 0) q.coeffs() = -q.coeffs();
    q_sum += q.coeffs();
  }
  mean.translation() = t / static_cast<double>(poses.size());
  mean.linear() = Eigen::Quaterniond(q_sum.normalized()).toRotationMatrix();
  return mean;
}

int jawFromWrench(const Wrench& wrench, const Eigen::Isometry3d& X_WG, double min_torque_Nm) {
  const double torque_x = X_WG.linear().col(0).dot(wrench.torque_W_Nm);
  if (!(std::abs(torque_x) >= min_torque_Nm)) return -1;
  return torque_x < 0 ? 0 : 1;
}

std::string GraspExecutorConfig::validate() const {
  const char* t = "GraspExecutorConfig";
  if (std::string e = reaction.validate(); !e.empty()) return e;
  if (!(max_corrections >= 0 && max_corrections <= 50))
    return fault(t, "max_corrections", max_corrections, "in [0, 50]");
  if (!positive(transit_speed_m_per_s))
    return fault(t, "transit_speed_m_per_s", transit_speed_m_per_s, "> 0 and finite");
  if (!(transit_max_force_N > 0))
    return fault(t, "transit_max_force_N", transit_max_force_N, "> 0 (infinity disables)");
  if (!positive(approach_speed_m_per_s))
    return fault(t, "approach_speed_m_per_s", approach_speed_m_per_s, "> 0 and finite");
  if (!(approach_max_force_N > 0))
    return fault(t, "approach_max_force_N", approach_max_force_N, "> 0 (infinity disables)");
  if (!positive(retreat_m)) return fault(t, "retreat_m", retreat_m, "> 0 and finite");
  if (!positive(retreat_speed_m_per_s))
    return fault(t, "retreat_speed_m_per_s", retreat_speed_m_per_s, "> 0 and finite");
  if (!nonNegative(settle_s)) return fault(t, "settle_s", settle_s, ">= 0 and finite");
  if (!nonNegative(lift_m)) return fault(t, "lift_m", lift_m, ">= 0 and finite");
  if (!positive(lift_speed_m_per_s))
    return fault(t, "lift_speed_m_per_s", lift_speed_m_per_s, "> 0 and finite");
  if (!nonNegative(hold_s)) return fault(t, "hold_s", hold_s, ">= 0 and finite");
  if (!nonNegative(min_held_width_m))
    return fault(t, "min_held_width_m", min_held_width_m, ">= 0 and finite");
  if (!positive(lift_fit_m)) return fault(t, "lift_fit_m", lift_fit_m, "> 0 and finite");
  if (!(lift_gone_m >= lift_fit_m && std::isfinite(lift_gone_m)))
    return fault(t, "lift_gone_m", lift_gone_m, ">= lift_fit_m and finite");
  if (!nonNegative(lift_support_band_m))
    return fault(t, "lift_support_band_m", lift_support_band_m, ">= 0 and finite");
  if (!(lift_max_stayed_share >= 0 && lift_max_stayed_share < 1))
    return fault(t, "lift_max_stayed_share", lift_max_stayed_share, "in [0, 1)");
  if (!(lift_min_points >= 1)) return fault(t, "lift_min_points", lift_min_points, ">= 1");
  if (!positive(lift_contact_max_step_m))
    return fault(t, "lift_contact_max_step_m", lift_contact_max_step_m, "> 0 and finite");
  if (!(lift_contact_max_turn_deg >= 0 && lift_contact_max_turn_deg <= 180))
    return fault(t, "lift_contact_max_turn_deg", lift_contact_max_turn_deg, "in [0, 180]");
  if (!positive(lift_contact_member_m))
    return fault(t, "lift_contact_member_m", lift_contact_member_m, "> 0 and finite");
  if (!(lift_min_low_rise_fraction >= 0 && lift_min_low_rise_fraction <= 1))
    return fault(t, "lift_min_low_rise_fraction", lift_min_low_rise_fraction, "in [0, 1]");
  if (!positive(object_gone_m)) return fault(t, "object_gone_m", object_gone_m, "> 0 and finite");
  if (!(object_lost_share > 0 && object_lost_share <= 1))
    return fault(t, "object_lost_share", object_lost_share, "in (0, 1]");
  if (!nonNegative(position_uncertainty_m))
    return fault(t, "position_uncertainty_m", position_uncertainty_m, ">= 0 and finite");
  if (!(vision_confirm_frames >= 1 && vision_confirm_frames <= 30))
    return fault(t, "vision_confirm_frames", vision_confirm_frames, "in [1, 30]");
  if (!nonNegative(close_correction_min_m))
    return fault(t, "close_correction_min_m", close_correction_min_m, ">= 0 and finite");
  if (!nonNegative(close_correction_min_deg))
    return fault(t, "close_correction_min_deg", close_correction_min_deg, ">= 0 and finite");
  if (!nonNegative(tracked_step_below_m))
    return fault(t, "tracked_step_below_m", tracked_step_below_m, ">= 0 and finite");
  if (!nonNegative(tracked_step_below_deg))
    return fault(t, "tracked_step_below_deg", tracked_step_below_deg, ">= 0 and finite");
  if (!(close_correction_max_m > close_correction_min_m && std::isfinite(close_correction_max_m)))
    return fault(t, "close_correction_max_m", close_correction_max_m,
                 "> close_correction_min_m and finite");
  if (!positive(frame_period_s)) return fault(t, "frame_period_s", frame_period_s, "> 0");
  if (!positive(move_timeout_s)) return fault(t, "move_timeout_s", move_timeout_s, "> 0");
  return {};
}

GraspExecutionResult executeGrasp(Robot& robot, Camera& camera, const HandGeometry& hand,
                                  const GraspTarget& target, const GraspExecutorConfig& config,
                                  const CollisionMonitorConfig& monitor_config) {
  const std::string error = config.validate();
  NUDGE_CHECK(error.empty(), error);
  NUDGE_CHECK(target.X_WG.matrix().allFinite() && target.X_WG_pregrasp.matrix().allFinite() &&
                  std::isfinite(target.width_m) && std::isfinite(target.object_extent_m),
              "executeGrasp: the grasp target is not finite");
  CollisionMonitorConfig mc = monitor_config;
  mc.object_extent_m = target.object_extent_m;
  mc.track_hand = mc.track_hand && config.vision;
  CollisionMonitor monitor(hand, mc);
  CorrectionSequence corrections(config.strategy, config.reaction, config.seed);

  GraspExecutionResult result;
  double monitor_ms = 0;  // summed CollisionMonitor::update() times
  const double width = std::clamp(target.width_m, 0.0, robot.maxGripperWidth());
  auto move = [&](const Eigen::Isometry3d& X, double speed, double max_force,
                  const MoveObserver& observer = {}) {
    LinearMove m;
    m.X_WG_target = X;
    m.speed_m_per_s = speed;
    m.max_force_N = max_force;
    m.timeout_s = config.move_timeout_s;
    return robot.moveLinear(m, observer, config.frame_period_s);
  };
  // The failure exit: open, back off along the approach, up.
  auto abandon = [&](GraspExecutionResult::Outcome outcome, const std::string& why) {
    result.outcome = outcome;
    result.message = why;
    result.monitor_ms_mean = result.frames > 0 ? monitor_ms / result.frames : 0.0;
    robot.setGripper(width);
    const Proprioception p = robot.sense();
    Eigen::Isometry3d up = alongApproach(p.X_WG, -config.retreat_m * 2.0);
    up.translation().z() += 0.05;
    move(up, config.transit_speed_m_per_s, config.transit_max_force_N);
    return result;
  };

  // Pregrasp: the head looks at the grasp, the jaws open, the hand moves in from above.
  robot.lookAt(target.X_WG.translation());
  robot.setGripper(width);
  {
    Eigen::Isometry3d above = target.X_WG_pregrasp;
    above.translation().z() = std::max(above.translation().z(), robot.sense().X_WG.translation().z());
    MoveResult r = move(above, config.transit_speed_m_per_s, config.transit_max_force_N);
    if (r.status != MoveStatus::kReached)
      return abandon(GraspExecutionResult::Outcome::kGaveUp, "transit above the pregrasp pose: " + r.message);
    r = move(target.X_WG_pregrasp, config.transit_speed_m_per_s, config.transit_max_force_N);
    if (r.status != MoveStatus::kReached)
      return abandon(GraspExecutionResult::Outcome::kGaveUp, "move to the pregrasp pose: " + r.message);
  }

  Eigen::Isometry3d X_WG = target.X_WG;  // the grasp pose, corrected as collisions occur
  // kTracked: the steps taken where the calibration was not at fault, kept under every later
  // correction by the tracker: the hand is sent to target.X_WG * plan_shift * calibration.
  Eigen::Isometry3d plan_shift = Eigen::Isometry3d::Identity();
  for (int approach = 0;; ++approach) {
    monitor.reset();
    robot.wait(config.settle_s);
    MonitorResult fired;
    cv::Mat fired_frame;
    bool collided = false;
    std::vector<Eigen::Isometry3d> measured;  // tracked^-1 * believed per tracked frame
    int vision_streak = 0;                    // consecutive frames with a visual detection
    const MoveResult r = move(X_WG, config.approach_speed_m_per_s, config.approach_max_force_N,
                              [&](const Proprioception& p) {
                                RgbdFrame frame;
                                if (config.vision) frame = camera.capture();
                                MonitorResult m = monitor.update(frame, p);
                                ++result.frames;
                                const double left =
                                    (X_WG.translation() - p.X_WG.translation()).dot(X_WG.linear().col(2));
                                if (m.collision && m.source == collision::CollisionSource::kVision &&
                                    left > target.first_contact_m + config.position_uncertainty_m) {
                                  ++result.ignored_far;
                                  m.collision = false;
                                }
                                if (m.collision && m.source == collision::CollisionSource::kVision) {
                                  if (++vision_streak < config.vision_confirm_frames) {
                                    ++result.unconfirmed;
                                    m.collision = false;
                                  }
                                } else {
                                  vision_streak = 0;
                                }
                                if (m.tracker_status == collision::HandTrackStatus::kTracked &&
                                    m.status == MonitorStatus::kOk)
                                  measured.push_back(m.X_WG.inverse() * p.X_WG);
                                monitor_ms += m.ms.total_ms;
                                if (!m.collision) return true;
                                fired = std::move(m);
                                // Its images share the monitor's buffers, which the next
                                // approach overwrites: keep a copy for reports.
                                collision::CollisionInput& in = fired.detector_input;
                                in.flow = in.flow.clone();
                                in.ignore_mask = in.ignore_mask.clone();
                                in.valid_mask = in.valid_mask.clone();
                                fired_frame = frame.color;
                                collided = true;
                                return false;
                              });
    if (!collided && r.status == MoveStatus::kContact) {
      // The approach's own force limit stopped the hand between two frames.
      collided = true;
      fired = MonitorResult{};
      fired.collision = true;
      fired.source = collision::CollisionSource::kForceTorque;
      fired.wrist_force_n = r.peak_force_N;
    }
    if (!collided && r.status != MoveStatus::kReached)
      return abandon(GraspExecutionResult::Outcome::kGaveUp, "approach: " + r.message);
    if (!collided) {
      // GraspExecutorConfig::correct_before_close: the tracker's error, applied at the grasp.
      if (config.correct_before_close && config.strategy == ReactionStrategy::kTracked &&
          !measured.empty()) {
        int frames = 0;
        const Eigen::Isometry3d calibration = trackedCalibration(measured, &frames);
        const Eigen::Isometry3d fixed = target.X_WG * plan_shift * calibration;
        const Eigen::Isometry3d delta = X_WG.inverse() * fixed;
        const double shift = delta.translation().norm();
        const double turn_deg = Eigen::AngleAxisd(delta.linear()).angle() * 180.0 / M_PI;
        if ((shift > config.close_correction_min_m || turn_deg > config.close_correction_min_deg) &&
            shift <= config.close_correction_max_m) {
          move(fixed, config.approach_speed_m_per_s, config.approach_max_force_N);
          result.close_correction = delta;
          result.close_correction_frames = frames;
          X_WG = fixed;
        }
      }
      break;
    }

    // A collision (§5.2.2).
    GraspCollisionEvent& e = result.collisions.emplace_back();
    e.frame_bgr = fired_frame;
    e.approach = approach;
    e.source = fired.source;
    e.monitor = fired;
    e.wrist_force_n = fired.wrist_force_n;
    e.X_WG_believed = r.end.X_WG;
    e.jaw_from_vision = fired.colliding_jaw >= 0;
    e.colliding_jaw = e.jaw_from_vision ? fired.colliding_jaw
                                        : jawFromWrench(robot.sense().wrench, r.end.X_WG);
    if (result.corrections >= config.max_corrections) {
      result.X_WG_final = X_WG;
      std::ostringstream os;
      os << "gave up after " << result.corrections << " corrections (collision "
         << approach + 1 << ')';
      return abandon(GraspExecutionResult::Outcome::kGaveUp, os.str());
    }
    e.offset = corrections.next(e.colliding_jaw);
    e.offset_scale = corrections.scale();
    if (config.strategy == ReactionStrategy::kTracked) {
      const Eigen::Isometry3d step = e.offset;  // towards the colliding jaw, scaled on reversals
      e.stepped = measured.empty();
      if (!measured.empty()) {
        // The last frames (up to 15, half a second) before the collision: the tracker has
        // converged, and they are the frames nearest to the object.
        e.measured_error = trackedCalibration(measured, &e.measured_frames);
        e.offset = X_WG.inverse() * (target.X_WG * plan_shift * e.measured_error);
        e.offset_scale = 1.0;
        const double turn_deg = Eigen::AngleAxisd(e.offset.linear()).angle() * 180.0 / M_PI;
        if (e.offset.translation().norm() < config.tracked_step_below_m &&
            turn_deg < config.tracked_step_below_deg) {
          e.stepped = true;
          e.offset = X_WG.inverse() * (target.X_WG * plan_shift * step * e.measured_error);
        }
      }
      if (e.stepped) {
        plan_shift = plan_shift * step;
        e.offset_scale = corrections.scale();
      }
    }
    ++result.corrections;
    // 1. Straight back along the approach; 2. back again with half the offset applied.
    const Eigen::Isometry3d stop = robot.sense().X_WG;
    move(alongApproach(stop, -config.retreat_m), config.retreat_speed_m_per_s,
         config.transit_max_force_N);
    const Eigen::Isometry3d back = alongApproach(stop, -2.0 * config.retreat_m);
    const Eigen::Isometry3d corrected = X_WG * e.offset;
    // The half-corrected retreat pose: the stop pose moved by half the offset, as the grasp pose
    // is (X_WG * offset^(1/2) relative to the grasp, transported to the retreat point).
    const Eigen::Isometry3d half = interpolate(X_WG, corrected, 0.5);
    const Eigen::Isometry3d retreat2 = half * X_WG.inverse() * back;
    move(retreat2, config.retreat_speed_m_per_s, config.transit_max_force_N);
    // 3. The offset applies to the grasp pose from now on.
    X_WG = corrected;
    // Is the object still there? (Points behind the hand are occluded, not contradicted.)
    if (!target.object_W.empty() && config.vision) {
      robot.wait(config.settle_s);
      const double share = contradictedShare(camera.capture(), target.object_W, config.object_gone_m);
      if (share > config.object_lost_share) {
        result.X_WG_final = X_WG;
        std::ostringstream os;
        os.precision(2);
        os << "the object left the planned grasp after collision " << approach + 1 << " ("
           << share * 100.0 << " % of its points in view see through to a surface behind)";
        return abandon(GraspExecutionResult::Outcome::kObjectLost, os.str());
      }
    }
  }
  result.X_WG_final = X_WG;
  result.monitor_ms_mean = result.frames > 0 ? monitor_ms / result.frames : 0.0;

  // At the grasp pose: close, lift, hold.
  result.closed_width_m = robot.setGripper(0.0);
  if (result.closed_width_m <= config.min_held_width_m)
    return abandon(GraspExecutionResult::Outcome::kClosedOnNothing,
                   "the jaws closed on nothing (" + mm(result.closed_width_m) + ")");
  const Eigen::Isometry3d closed_at = robot.sense().X_WG;
  // The contact test compares the frame after the hold with this one.
  std::optional<RgbdFrame> closed_frame;
  if (config.verify_lift_contact && config.vision && !target.object_W.empty())
    closed_frame = camera.capture();
  Eigen::Isometry3d lifted = X_WG;
  lifted.translation().z() += config.lift_m;
  move(lifted, config.lift_speed_m_per_s, std::numeric_limits<double>::infinity());
  robot.wait(config.hold_s);
  const Proprioception after_hold = robot.sense();
  result.held_width_m = after_hold.gripper_width_m;
  if (result.held_width_m <= config.min_held_width_m)
    return abandon(GraspExecutionResult::Outcome::kDropped,
                   "the object slipped out during the lift (" + mm(result.held_width_m) + ")");
  // How far the hand rose with the object, for the lift check and the contact test.
  const Eigen::Vector3d lift_W = after_hold.X_WG.translation() - closed_at.translation();
  // The lift check: did the object rise with the hand?
  if (config.verify_lift && config.vision && !target.object_W.empty()) {
    const LiftEvidence e = checkLift(camera.capture(), target.object_W, lift_W, config.lift_fit_m,
                                     config.lift_gone_m, config.lift_support_band_m);
    result.lift_stayed_points = e.stayed;
    result.lift_rose_points = e.rose;
    result.lift_lagged_points = e.lagged;
    if (e.stayed + e.rose >= config.lift_min_points && e.stayedShare() > config.lift_max_stayed_share) {
      // Set it down where it was before letting go (force-limited: its low end is on the table).
      move(closed_at, config.lift_speed_m_per_s, config.transit_max_force_N);
      std::ostringstream os;
      os << "held at " << mm(result.held_width_m) << ", but the object did not rise with the hand: "
         << e.stayed << " of " << e.stayed + e.rose
         << " points that tell stayed from lifted stayed where they were; set down";
      return abandon(GraspExecutionResult::Outcome::kNotLifted, os.str());
    }
  }
  // The contact test: does the object still rest on its support somewhere?
  if (config.verify_lift_contact && config.vision && !target.object_W.empty()) {
    const LiftContact c = liftContact(
        camera.capture(), closed_frame ? &*closed_frame : nullptr, target.object_W, lift_W,
        after_hold.X_WG.translation(),
        after_hold.X_WG.linear().col(1), config.lift_contact_max_turn_deg,
        config.lift_contact_member_m, 0.5 * result.held_width_m + config.lift_gone_m, config.lift_fit_m,
        config.lift_contact_max_step_m, 2.0 * target.object_extent_m, config.lift_support_band_m);
    result.lift_contact_grown = c.grown;
    result.lift_contact_support = c.at_support;
    result.lift_low_rise_m = c.low_rise_m;
    const bool touches = c.at_support >= config.lift_min_points;
    const bool low = c.grown >= config.lift_min_points &&
                     c.low_rise_m < config.lift_min_low_rise_fraction * lift_W.z();
    if (touches || low) {
      move(closed_at, config.lift_speed_m_per_s, config.transit_max_force_N);
      std::ostringstream os;
      os << "held at " << mm(result.held_width_m) << ", but the object did not rise with the hand: "
         << "the surface grown from the jaws over " << c.grown << " cells ";
      if (touches)
        os << "reached its support at " << c.at_support;
      else
        os << "reaches down to " << mm(c.low_rise_m) << " above where the object stood (the hand rose "
           << mm(lift_W.z()) << ")";
      os << "; set down";
      return abandon(GraspExecutionResult::Outcome::kNotLifted, os.str());
    }
  }
  result.outcome = GraspExecutionResult::Outcome::kHeld;
  std::ostringstream os;
  os << "held at " << mm(result.held_width_m) << " after " << result.corrections
     << " correction(s)";
  if (result.close_correction_frames > 0)
    os << "; before closing, the tracker moved the hand "
       << mm(result.close_correction.translation().norm()) << " onto the grasp";
  if (result.lift_stayed_points >= 0)
    os << "; lift check: " << result.lift_rose_points << " points rose, " << result.lift_stayed_points
       << " stayed, " << result.lift_lagged_points << " lagged";
  if (result.lift_contact_grown >= 0)
    os << "; contact test: " << result.lift_contact_grown << " cells grown from the jaws, "
       << result.lift_contact_support << " at the support, its low point "
       << mm(result.lift_low_rise_m) << " above where the object stood";
  result.message = os.str();
  return result;
}

}  // namespace nudge::robot
