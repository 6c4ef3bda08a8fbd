#include "nudge/robot/collision_monitor.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <future>
#include <limits>
#include <opencv2/core.hpp>
#include <optional>
#include <sstream>
#include <utility>

#include "nudge/core/check.hpp"

namespace nudge::robot {

namespace col = nudge::collision;

collision::HandModel toHandModel(const HandGeometry& g) {
  col::HandModel m;
  m.max_width_m = g.max_width_m;
  m.fingertip_half_m = g.fingertip_half_m;
  m.fingertip_center_z_m = g.fingertip_center_z_m;
  m.finger_half_m = g.finger_half_m;
  m.finger_center_z_m = g.finger_center_z_m;
  m.palm_half_m = g.palm_half_m;
  m.palm_center_z_m = g.palm_center_z_m;
  m.marker_p_G = g.marker_p_G;
  m.marker_radius_m = g.marker_radius_m;
  m.forearm_radius_m = g.forearm_radius_m;
  m.forearm_length_m = g.forearm_length_m;
  return m;
}

std::string CollisionMonitorConfig::validate() const {
  std::ostringstream os;
  if (std::string e = tracker.validate(); !e.empty()) return "tracker: " + e;
  if (std::string e = flow.validate(); !e.empty()) return "flow: " + e;
  if (std::string e = detector.validate(); !e.empty()) return "detector: " + e;
  if (!(std::isfinite(object_extent_m) && object_extent_m > 0.0)) {
    os << "object_extent_m = " << object_extent_m << " must be finite and > 0";
  } else if (!(std::isfinite(look_ahead_m) && look_ahead_m > 0.0)) {
    os << "look_ahead_m = " << look_ahead_m << " must be finite and > 0";
  } else if (!(std::isfinite(min_motion_m) && min_motion_m >= 0.0)) {
    os << "min_motion_m = " << min_motion_m << " must be finite and >= 0";
  } else if (coupled_memory_checks < 0 || coupled_memory_checks > 300) {
    os << "coupled_memory_checks = " << coupled_memory_checks << " must be in [0, 300]";
  }
  return os.str();
}

const char* toString(MonitorStatus status) {
  switch (status) {
    case MonitorStatus::kOk: return "ok";
    case MonitorStatus::kFirstFrame: return "first_frame";
    case MonitorStatus::kFrameRestart: return "frame_restart";
    case MonitorStatus::kBadFrame: return "bad_frame";
    case MonitorStatus::kHandNotInView: return "hand_not_in_view";
  }
  return "?";
}

namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

bool finitePose(const Eigen::Isometry3d& X) { return X.matrix().allFinite(); }

}  // namespace

struct CollisionMonitor::Impl {
  CollisionMonitorConfig config;
  col::HandTracker tracker;
  col::OpticalFlow flow;
  cv::Mat prev_color;       ///< previous frame's colour (empty before the first frame)
  cv::Mat prev_hand_mask;   ///< its hand mask (empty if none)
  cv::Mat prev_depth;       ///< its depth [m] (the kinematic ego-motion's depth of the flow)
  Eigen::Isometry3d prev_X_WC = Eigen::Isometry3d::Identity();  ///< its camera pose
  bool prev_pose_known = false;  ///< whether the frame carried its pose (RgbdFrame::pose_known)
  std::optional<Eigen::Vector3d> prev_believed_p_W;  ///< its believed grasp centre
  std::optional<Eigen::Vector3d> motion_dir_W;       ///< last motion direction (unit)
  /// Per previous check (oldest first): where the flow moved with the hand, relative to the
  /// hand point (the detector's hand-coupled test); at most coupled_memory_checks entries.
  std::deque<std::vector<Eigen::Vector2d>> coupled_marks;
  int hand_moving_checks = 0;  ///< consecutive checks up to the last one with the hand moving

  Impl(const CollisionMonitorConfig& c) : config(c), tracker(c.tracker), flow(c.flow) {}
};

CollisionMonitor::CollisionMonitor(const HandGeometry& hand, const CollisionMonitorConfig& config) {
  CollisionMonitorConfig c = config;
  c.tracker.hand = toHandModel(hand);
  if (std::string e = c.validate(); !e.empty()) NUDGE_FAIL("CollisionMonitorConfig: ", e);
  impl_ = std::make_unique<Impl>(c);
}
CollisionMonitor::~CollisionMonitor() = default;
CollisionMonitor::CollisionMonitor(CollisionMonitor&&) noexcept = default;
CollisionMonitor& CollisionMonitor::operator=(CollisionMonitor&&) noexcept = default;

const CollisionMonitorConfig& CollisionMonitor::config() const { return impl_->config; }

void CollisionMonitor::setObjectExtent(double extent_m) {
  NUDGE_CHECK(std::isfinite(extent_m) && extent_m > 0.0, "CollisionMonitor::setObjectExtent: ",
              extent_m, " m must be finite and > 0");
  impl_->config.object_extent_m = extent_m;
}

void CollisionMonitor::reset() {
  Impl& s = *impl_;
  s.prev_color.release();
  s.prev_hand_mask.release();
  s.prev_depth.release();
  s.prev_pose_known = false;
  s.prev_believed_p_W.reset();
  s.motion_dir_W.reset();
  s.coupled_marks.clear();
  s.hand_moving_checks = 0;
  s.tracker = col::HandTracker(s.config.tracker);
}

MonitorResult CollisionMonitor::update(const RgbdFrame& frame, const Proprioception& proprio) {
  const auto t_start = Clock::now();
  Impl& s = *impl_;
  const CollisionMonitorConfig& c = s.config;
  NUDGE_CHECK(finitePose(proprio.X_WG), "CollisionMonitor::update: the believed hand pose is not finite");
  NUDGE_CHECK(std::isfinite(proprio.gripper_width_m) && proprio.gripper_width_m >= 0.0,
              "CollisionMonitor::update: gripper_width_m = ", proprio.gripper_width_m,
              " must be finite and >= 0");

  MonitorResult r;
  r.X_WG = proprio.X_WG;
  r.wrist_force_n = proprio.wrench.force_W_N.norm();
  const bool ft = std::isfinite(r.wrist_force_n) && r.wrist_force_n > c.detector.ft_threshold_n;
  // The F/T decision alone, for frames the vision test cannot use.
  auto forceOnly = [&](MonitorStatus status, const std::string& why) {
    r.status = status;
    r.collision = ft;
    r.source = ft ? col::CollisionSource::kForceTorque : col::CollisionSource::kNone;
    r.detection.ft_collision = ft;
    r.ms.total_ms = msSince(t_start);
    char line[160];
    std::snprintf(line, sizeof line, "; F/T %.2f N%s", r.wrist_force_n, ft ? " > threshold" : "");
    r.message = std::string(toString(status)) + ": " + why + line;
    return r;
  };

  // Stage 0: an unreadable frame is skipped (the state stays as it is).
  if (const std::string e = frame.validate(); !e.empty()) return forceOnly(MonitorStatus::kBadFrame, e);

  // Stage 1: the hand's motion direction from successive believed poses (header comment).
  const Eigen::Vector3d p_b = proprio.X_WG.translation();
  if (s.prev_believed_p_W) {
    const Eigen::Vector3d d = p_b - *s.prev_believed_p_W;
    if (d.norm() >= c.min_motion_m) s.motion_dir_W = d.normalized();
  }
  s.prev_believed_p_W = p_b;

  // Stage 2: optical flow from the previous frame (second thread) while the hand is tracked.
  const bool restart = !s.prev_color.empty() && s.prev_color.size() != frame.color.size();
  const bool have_prev = !s.prev_color.empty() && !restart;
  const Eigen::Isometry3d X_CW = frame.X_WC.inverse();
  // The head's motion between the frames (proprioception) and the previous depth, for the
  // kinematic ego-motion of the detector.
  const bool kinematic_inputs = have_prev && s.prev_pose_known && frame.pose_known &&
                                !s.prev_depth.empty() && s.prev_depth.size() == frame.color.size();
  const Eigen::Isometry3d X_C1C0 = X_CW * s.prev_X_WC;
  std::future<std::pair<col::FlowResult, double>> flow_job;
  const bool ego_guess = kinematic_inputs && c.flow_from_ego_motion &&
                         s.prev_depth.cols == frame.camera.width &&
                         s.prev_depth.rows == frame.camera.height;
  auto runFlow = [&s, prev = s.prev_color, next = frame.color, ego_guess,
                  depth = s.prev_depth, camera = frame.camera, X_C1C0]() {
    const auto t0 = Clock::now();
    const cv::Mat guess =
        ego_guess ? col::predictedEgoFlowField(camera, X_C1C0, depth) : cv::Mat();
    col::FlowResult f = s.flow.compute(prev, next, guess);
    return std::make_pair(std::move(f), msSince(t0));
  };
  std::optional<std::pair<col::FlowResult, double>> flow_now;
  if (have_prev) {
    if (c.concurrent_flow) {
      flow_job = std::async(std::launch::async, runFlow);
    } else {
      flow_now = runFlow();
    }
  }
  const auto t_track = Clock::now();
  col::HandTrackResult track;
  cv::Mat hand_mask;
  if (c.track_hand) {
    if (restart) s.tracker.reset(proprio.X_WG, proprio.gripper_width_m);
    track = s.tracker.update(frame, proprio.X_WG, proprio.gripper_width_m);
    r.tracker_status = track.status;
    r.X_WG = track.X_WG;
    hand_mask = track.hand_mask;
  } else {
    // Believed pose only: the model's projection there, fingertips from the believed pose.
    r.tracker_status = col::HandTrackStatus::kNotInView;
    track.X_WG = proprio.X_WG;
    track.width_m = proprio.gripper_width_m;
    for (int jaw = 0; jaw < 2; ++jaw) {
      const std::size_t j = static_cast<std::size_t>(jaw);
      track.fingertip_W[j] = proprio.X_WG * c.tracker.hand.fingertipCenter(jaw, proprio.gripper_width_m);
      const auto px = frame.camera.project(X_CW * track.fingertip_W[j]);
      track.fingertip_in_image[j] = px && frame.camera.contains(*px);
      if (px) track.fingertip_px[j] = *px;
    }
    hand_mask = col::drawHandMask(c.tracker.hand, frame.camera, X_CW * proprio.X_WG,
                                  proprio.gripper_width_m, c.tracker.mask_dilation_px);
  }
  r.ms.tracker_ms = msSince(t_track);
  if (flow_job.valid()) flow_now = flow_job.get();
  if (flow_now) r.ms.flow_ms = flow_now->second;

  // The previous frame for the next call.
  const cv::Mat prev_color = s.prev_color;
  const cv::Mat prev_mask = s.prev_hand_mask;
  const cv::Mat prev_depth = s.prev_depth;
  s.prev_color = frame.color.clone();
  s.prev_hand_mask = hand_mask;
  s.prev_depth = frame.depth_m.clone();
  s.prev_X_WC = frame.X_WC;
  s.prev_pose_known = frame.pose_known;
  if (!s.motion_dir_W) r.motion_dir_W = r.X_WG.linear().col(2);
  else r.motion_dir_W = *s.motion_dir_W;
  if (restart) {
    s.coupled_marks.clear();
    s.hand_moving_checks = 0;
    return forceOnly(MonitorStatus::kFrameRestart, "frame size changed from the previous frame");
  }
  if (!have_prev) return forceOnly(MonitorStatus::kFirstFrame, "no previous frame");

  // Stage 3: the window in front of the hand and the §5.1.3 test, fused with F/T.
  const auto t_detect = Clock::now();
  col::CollisionInput in;
  in.flow = flow_now->first.flow;
  in.valid_mask = flow_now->first.valid;
  in.image0 = prev_color;  // the photometric confirmation of a motion (detector option)
  in.image1 = frame.color;
  if (!hand_mask.empty() && !prev_mask.empty() && prev_mask.size() == hand_mask.size()) {
    cv::bitwise_or(hand_mask, prev_mask, in.ignore_mask);
  } else {
    in.ignore_mask = hand_mask;
  }
  // The hand position (§5.1.3) is its leading point along the motion: the grasp centre moved to
  // the farthest face of a fingertip pad in that direction (for a sideways approach the facing
  // jaw's outer face, for one along z the fingertips' ends), so that the window spans from where
  // the hand meets the object one object size on.
  const Eigen::Vector3d g_W = r.X_WG.translation();
  const Eigen::Matrix3d R_WG = r.X_WG.linear();
  const Eigen::Vector3d half_W = (R_WG * c.tracker.hand.fingertip_half_m.asDiagonal()).transpose() * r.motion_dir_W;
  const double pad_reach = half_W.cwiseAbs().sum();
  double lead_m = 0.0;
  for (std::size_t j = 0; j < 2; ++j)
    lead_m = std::max(lead_m, (track.fingertip_W[j] - g_W).dot(r.motion_dir_W) + pad_reach);
  const Eigen::Vector3d lead_W = g_W + lead_m * r.motion_dir_W;
  const Eigen::Vector3d p_C = X_CW * lead_W;
  const Eigen::Vector3d ahead_C = X_CW * (lead_W + c.look_ahead_m * r.motion_dir_W);
  const auto hand_px = frame.camera.project(p_C);
  const auto ahead_px = frame.camera.project(ahead_C);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (hand_px && ahead_px) {
    in.hand_px = *hand_px;
    in.hand_motion_px = *ahead_px - *hand_px;
    in.window_side_px = col::collisionWindowSidePx(c.object_extent_m, p_C.z(), frame.camera.fx);
  } else {
    in.hand_px = Eigen::Vector2d(-1e6, -1e6);  // behind the camera: the detector reports it
    in.window_side_px = 1.0;
  }
  for (std::size_t j = 0; j < 2; ++j) {
    in.jaw_tips_px[j] = track.fingertip_in_image[j] ? track.fingertip_px[j] : Eigen::Vector2d(nan, nan);
  }
  in.wrist_force_n = r.wrist_force_n;
  // The kinematic ego-motion (detector option): the head's motion between the two frames from
  // their camera poses (proprioception of the head joints), and the previous frame's depth, at
  // whose pixels the flow vectors sit.
  if (kinematic_inputs) {
    in.depth_m = prev_depth;
    in.depth1_m = frame.depth_m;
    in.camera = frame.camera;
    in.X_C1C0 = X_C1C0;
  }
  in.hand_coupled_history.assign(s.coupled_marks.begin(), s.coupled_marks.end());
  in.hand_moving_checks = s.hand_moving_checks;
  r.detection = col::detectCollision(in, c.detector);
  r.detector_input = in;
  s.hand_moving_checks = r.detection.hand_moves ? s.hand_moving_checks + 1 : 0;
  if (c.coupled_memory_checks > 0) {
    s.coupled_marks.push_back(r.detection.hand_coupled_offsets_px);
    while (static_cast<int>(s.coupled_marks.size()) > c.coupled_memory_checks) s.coupled_marks.pop_front();
  }
  r.ms.detect_ms = msSince(t_detect);
  r.collision = r.detection.collision;
  r.source = r.detection.source;
  r.colliding_jaw = r.detection.colliding_jaw;
  const bool not_in_view = r.detection.vision_status == col::VisionStatus::kHandNotInView ||
                           (c.track_hand && track.status == col::HandTrackStatus::kNotInView);
  r.status = not_in_view ? MonitorStatus::kHandNotInView : MonitorStatus::kOk;
  r.ms.total_ms = msSince(t_start);
  char line[200];
  std::snprintf(line, sizeof line, "%s: %s (%s), jaw %d; tracker %s; %.1f ms (track %.1f, flow %.1f, detect %.1f); ",
                toString(r.status), r.collision ? "collision" : "no collision", col::toString(r.source),
                r.colliding_jaw, col::toString(r.tracker_status), r.ms.total_ms, r.ms.tracker_ms,
                r.ms.flow_ms, r.ms.detect_ms);
  r.message = line + r.detection.message;
  return r;
}

}  // namespace nudge::robot
