#include "nudge/robot/push_executor.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "nudge/core/check.hpp"

namespace nudge::robot {
namespace {

/// "field = value must be constraint" for validate().
template <typename T>
std::string fault(const char* field, const T& value, const std::string& constraint) {
  std::ostringstream os;
  os << "PushExecutorConfig." << field << " = " << value << " must be " << constraint;
  return os.str();
}

bool positive(double v) { return std::isfinite(v) && v > 0; }
bool nonNegative(double v) { return std::isfinite(v) && v >= 0; }
bool positiveOrInf(double v) { return !std::isnan(v) && v > 0; }

std::string mm(double m) {
  std::ostringstream os;
  os.precision(1);
  os << std::fixed << m * 1000.0 << " mm";
  return os.str();
}

/// The moves of one execution, with the bookkeeping every move shares: the hand orientation of
/// the push, the per-move timeout, trajectory sampling and the peak force.
class Mover {
 public:
  Mover(Robot& robot, const PushExecutorConfig& config, const Eigen::Matrix3d& R_WG,
        PushExecutionResult& result)
      : robot_(robot), config_(config), R_WG_(R_WG), result_(result) {}

  /// Straight line to p_W in the push orientation; `max_force_N` = infinity disables the check.
  /// The hand orientation of the following moves.
  void setOrientation(const Eigen::Matrix3d& R_WG) { R_WG_ = R_WG; }

  MoveResult to(const Eigen::Vector3d& p_W, double speed_m_per_s, double max_force_N) {
    LinearMove move;
    move.X_WG_target.linear() = R_WG_;
    move.X_WG_target.translation() = p_W;
    move.speed_m_per_s = speed_m_per_s;
    move.max_force_N = max_force_N;
    move.timeout_s = config_.move_timeout_s;
    auto record = [this](const Proprioception& p) {
      result_.trajectory_W.push_back(p.X_WG.translation());
      return true;
    };
    MoveResult r = robot_.moveLinear(move, record, config_.trajectory_period_s);
    result_.trajectory_W.push_back(r.end.X_WG.translation());
    result_.peak_force_N = std::max(result_.peak_force_N, r.peak_force_N);
    return r;
  }

 private:
  Robot& robot_;
  const PushExecutorConfig& config_;
  Eigen::Matrix3d R_WG_;
  PushExecutionResult& result_;
};

double horizontalDistance(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return (a - b).head<2>().norm();
}

}  // namespace

std::string PushExecutorConfig::validate() const {
  if (!positive(transit_speed_m_per_s))
    return fault("transit_speed_m_per_s", transit_speed_m_per_s, "> 0 and finite");
  if (!positiveOrInf(transit_max_force_N))
    return fault("transit_max_force_N", transit_max_force_N, "> 0 (infinity disables)");
  if (!positive(descent_speed_m_per_s))
    return fault("descent_speed_m_per_s", descent_speed_m_per_s, "> 0 and finite");
  if (!positive(descent_max_force_N))
    return fault("descent_max_force_N", descent_max_force_N,
                 "> 0 and finite (the descent must stop on contact)");
  if (!nonNegative(descent_contact_tolerance_m))
    return fault("descent_contact_tolerance_m", descent_contact_tolerance_m, ">= 0");
  if (!nonNegative(contact_lift_m)) return fault("contact_lift_m", contact_lift_m, ">= 0");
  if (!positive(retry_step_m)) return fault("retry_step_m", retry_step_m, "> 0 and finite");
  if (max_descent_retries < 0 || max_descent_retries > 100)
    return fault("max_descent_retries", max_descent_retries, "in [0, 100]");
  if (!nonNegative(slide_radius_m)) return fault("slide_radius_m", slide_radius_m, ">= 0");
  if (!positive(push_speed_m_per_s))
    return fault("push_speed_m_per_s", push_speed_m_per_s, "> 0 and finite");
  if (!positiveOrInf(push_max_force_N))
    return fault("push_max_force_N", push_max_force_N, "> 0 (infinity disables)");
  if (!nonNegative(slide_press_m)) return fault("slide_press_m", slide_press_m, ">= 0");
  if (!nonNegative(retreat_m)) return fault("retreat_m", retreat_m, ">= 0");
  if (!nonNegative(release_opening_m)) return fault("release_opening_m", release_opening_m, ">= 0");
  if (!positiveOrInf(slide_max_force_N))
    return fault("slide_max_force_N", slide_max_force_N, "> 0 (infinity disables)");
  if (!nonNegative(gripper_width_m)) return fault("gripper_width_m", gripper_width_m, ">= 0");
  if (!positive(trajectory_period_s))
    return fault("trajectory_period_s", trajectory_period_s, "> 0 and finite");
  if (!positive(move_timeout_s)) return fault("move_timeout_s", move_timeout_s, "> 0 and finite");
  return {};
}

const char* toString(PushExecutionResult::Outcome outcome) {
  switch (outcome) {
    case PushExecutionResult::Outcome::kPushed: return "pushed";
    case PushExecutionResult::Outcome::kSlid: return "slid";
    case PushExecutionResult::Outcome::kGaveUp: return "gave_up";
  }
  return "unknown";
}

PushExecutionResult executePush(Robot& robot, const PushPlan& plan,
                                const PushExecutorConfig& config) {
  if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL(e);
  constexpr double kNoLimit = std::numeric_limits<double>::infinity();
  PushExecutionResult result;
  std::ostringstream log;
  auto finish = [&](PushExecutionResult::Outcome outcome) {
    // Every path ends in the parking pose, outside the camera's view (§3.2.2).
    const MoveResult parked = robot.park();
    if (parked.status != MoveStatus::kReached) log << "; park: " << parked.message;
    result.outcome = outcome;
    result.message = log.str();
    return result;
  };

  try {
    // Start from the parking pose with the fingers closed into one pusher.
    robot.park();
    robot.setGripper(config.gripper_width_m);
    if (!plan.valid) {
      log << "invalid plan: " << plan.reason;
      return finish(PushExecutionResult::Outcome::kGaveUp);
    }
    Mover move(robot, config, plan.X_WG_push.linear(), result);
    const double above_z = plan.above_start_W.z();
    const Eigen::Vector3d& d = plan.direction_W;
    auto above = [&](const Eigen::Vector3d& p) { return Eigen::Vector3d(p.x(), p.y(), above_z); };

    // Key point 1: above the start point.
    MoveResult r = move.to(plan.above_start_W, config.transit_speed_m_per_s,
                           config.transit_max_force_N);
    if (r.status != MoveStatus::kReached) {
      log << "move above the start point stopped: " << r.message;
      move.to(above(r.end.X_WG.translation()), config.transit_speed_m_per_s, kNoLimit);
      return finish(PushExecutionResult::Outcome::kGaveUp);
    }

    // Key point 2: down to the start, retried closer to the object after each collision
    // (§3.2.2); bounded by max_descent_retries.
    Eigen::Vector3d point = plan.start_W;
    Eigen::Vector3d push_from = plan.start_W;
    bool slide = false;
    while (true) {
      if (horizontalDistance(point, plan.object_center_W) <= config.slide_radius_m) {
        log << "descent point " << mm(horizontalDistance(point, plan.object_center_W))
            << " from the centre, probably above the object; ";
        slide = true;
        break;
      }
      if (result.descent_retries > config.max_descent_retries) {
        log << "still colliding after " << config.max_descent_retries << " retries; ";
        slide = true;
        break;
      }
      r = move.to(point, config.descent_speed_m_per_s, config.descent_max_force_N);
      const double stopped_above = r.end.X_WG.translation().z() - point.z();
      if (r.status == MoveStatus::kReached) {
        push_from = point;
        break;
      }
      if (r.status == MoveStatus::kContact && stopped_above <= config.descent_contact_tolerance_m) {
        // The support or the object's base, not an obstacle: push from just above it.
        push_from = point;
        push_from.z() = r.end.X_WG.translation().z() + config.contact_lift_m;
        move.to(push_from, config.descent_speed_m_per_s, kNoLimit);
        log << "descent touched bottom " << mm(stopped_above) << " above the start; ";
        break;
      }
      // A collision (or a timeout) on the way down: raise the hand, step closer, try again.
      move.to(above(point), config.transit_speed_m_per_s, kNoLimit);
      if (r.status != MoveStatus::kContact) {
        log << "descent failed: " << r.message;
        return finish(PushExecutionResult::Outcome::kGaveUp);
      }
      ++result.descent_retries;
      log << "descent " << result.descent_retries << " hit an obstacle " << mm(stopped_above)
          << " above the start (" << r.message << "); ";
      point += config.retry_step_m * d;
      if (config.straighten_after_collision) move.setOrientation(pushHandOrientation(d, 0.0));
      r = move.to(above(point), config.transit_speed_m_per_s, config.transit_max_force_N);
      if (r.status != MoveStatus::kReached) {
        log << "move to the next descent point stopped: " << r.message;
        move.to(above(r.end.X_WG.translation()), config.transit_speed_m_per_s, kNoLimit);
        return finish(PushExecutionResult::Outcome::kGaveUp);
      }
    }

    // The sliding movement (§3.2.2): down until contact with the object, then over it towards
    // the end point, pressing slightly. If nothing stops the descent, it is an ordinary push.
    PushExecutionResult::Outcome outcome = PushExecutionResult::Outcome::kPushed;
    if (slide) {
      r = move.to(point, config.descent_speed_m_per_s, config.descent_max_force_N);
      const double stopped_above = r.end.X_WG.translation().z() - point.z();
      if (r.status == MoveStatus::kContact && stopped_above > config.descent_contact_tolerance_m) {
        outcome = PushExecutionResult::Outcome::kSlid;
        const double contact_z = r.end.X_WG.translation().z();
        Eigen::Vector3d slide_end = plan.end_W;
        slide_end.z() = contact_z - config.slide_press_m;
        r = move.to(slide_end, config.push_speed_m_per_s, config.slide_max_force_N);
        log << "slid from contact " << mm(stopped_above) << " above the start height: "
            << r.message;
      } else if (r.status == MoveStatus::kReached || r.status == MoveStatus::kContact) {
        push_from = point;
        if (r.status == MoveStatus::kContact)
          push_from.z() = r.end.X_WG.translation().z() + config.contact_lift_m;
        log << "no contact above the start height, pushing; ";
      } else {
        log << "slide descent failed: " << r.message;
        move.to(above(r.end.X_WG.translation()), config.transit_speed_m_per_s, kNoLimit);
        return finish(PushExecutionResult::Outcome::kGaveUp);
      }
    }

    // Key point 3: the push to the end point (at the height the descent ended).
    if (outcome == PushExecutionResult::Outcome::kPushed) {
      Eigen::Vector3d push_end = plan.end_W;
      push_end.z() = push_from.z();
      r = move.to(push_end, config.push_speed_m_per_s, config.push_max_force_N);
      log << "pushed " << mm(horizontalDistance(r.end.X_WG.translation(), push_from)) << " of "
          << mm(horizontalDistance(push_end, push_from)) << ": " << r.message;
    }

    // Let go before going up: an object jammed between the open jaws (a can about as wide as
    // the opening) would otherwise be carried up with them. Open a little, then up.
    if (config.release_before_lift) {
      robot.setGripper(std::min(config.gripper_width_m + config.release_opening_m,
                                robot.maxGripperWidth()));
      if (config.retreat_m > 0.0) {
        const Eigen::Vector3d back =
            r.end.X_WG.translation() - config.retreat_m * plan.direction_W;
        r = move.to(back, config.push_speed_m_per_s, kNoLimit);
      }
    }
    // Key point 4: straight up (away from the contact, so without a force limit), then park.
    move.to(above(r.end.X_WG.translation()), config.transit_speed_m_per_s, kNoLimit);
    return finish(outcome);
  } catch (...) {
    // Leave the hand parked even when the robot fails, then report the failure.
    try {
      robot.park();
    } catch (...) {
    }
    throw;
  }
}

}  // namespace nudge::robot
