#include "nudge/robot/pipeline_images.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "nudge/core/check.hpp"
#include "nudge/shape/completion_images.hpp"

namespace nudge::robot {
namespace {

cv::Mat dimmed(const cv::Mat& bgr) {
  cv::Mat out;
  bgr.convertTo(out, CV_8UC3, 0.55, 30.0);
  return out;
}

std::optional<cv::Point> projectW(const RgbdFrame& frame, const Eigen::Vector3d& p_W) {
  const auto uv = frame.camera.project(frame.X_WC.inverse() * p_W);
  if (!uv) return std::nullopt;
  return cv::Point(static_cast<int>(std::lround(uv->x())), static_cast<int>(std::lround(uv->y())));
}

/// The 12 edges of the box of half-extents `half` centred at `center_G`, in W via X_WG.
void drawBox(cv::Mat& img, const RgbdFrame& frame, const Eigen::Isometry3d& X_WG,
             const Eigen::Vector3d& center_G, const Eigen::Vector3d& half, const cv::Scalar& color,
             int thickness) {
  std::array<std::optional<cv::Point>, 8> corner;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d s((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1);
    corner[static_cast<std::size_t>(i)] = projectW(frame, X_WG * (center_G + s.cwiseProduct(half)));
  }
  for (int i = 0; i < 8; ++i)
    for (int bit : {1, 2, 4}) {
      const int j = i | bit;
      if (j == i) continue;
      const auto& a = corner[static_cast<std::size_t>(i)];
      const auto& b = corner[static_cast<std::size_t>(j)];
      if (a && b) cv::line(img, *a, *b, color, thickness, cv::LINE_AA);
    }
}

void drawGripper(cv::Mat& img, const RgbdFrame& frame, const grasp::GripperModel& g,
                 const Eigen::Isometry3d& X_WG, double width_m, const cv::Scalar& color,
                 int thickness) {
  for (int jaw = 0; jaw < 2; ++jaw) {
    const double s = jaw == 0 ? -1.0 : 1.0;
    drawBox(img, frame, X_WG, {0.0, s * (0.5 * width_m + g.pad_half_m.y()), g.pad_center_z_m},
            g.pad_half_m, jaw == 0 ? cv::Scalar(255, 160, 60) : cv::Scalar(60, 200, 255), thickness);
    drawBox(img, frame, X_WG,
            {0.0, s * (0.5 * width_m + g.finger_half_m.y()), g.finger_center_z_m}, g.finger_half_m,
            color, thickness);
  }
  drawBox(img, frame, X_WG, {0.0, 0.0, g.palm_center_z_m}, g.palm_half_m, color, thickness);
}

void caption(cv::Mat& img, const std::string& text, cv::Point at) {
  cv::putText(img, text, at, cv::FONT_HERSHEY_SIMPLEX, 0.5, {0, 0, 0}, 3, cv::LINE_AA);
  cv::putText(img, text, at, cv::FONT_HERSHEY_SIMPLEX, 0.5, {255, 255, 255}, 1, cv::LINE_AA);
}

}  // namespace

cv::Mat drawGraspPlan(const RgbdFrame& frame, const grasp::GripperModel& gripper,
                      const grasp::GraspCandidate& grasp,
                      const std::vector<Eigen::Vector3f>& object_W) {
  NUDGE_CHECK(!frame.color.empty(), "drawGraspPlan: empty frame");
  cv::Mat img = dimmed(frame.color);
  for (const Eigen::Vector3f& p : object_W)
    if (const auto px = projectW(frame, p.cast<double>())) cv::circle(img, *px, 1, {60, 220, 60}, cv::FILLED);
  drawGripper(img, frame, gripper, grasp.X_WG_pregrasp, grasp.width_m, {200, 200, 200}, 1);
  drawGripper(img, frame, gripper, grasp.X_WG, grasp.width_m, {255, 255, 255}, 2);
  const auto from = projectW(frame, grasp.X_WG_pregrasp.translation());
  const auto to = projectW(frame, grasp.X_WG.translation());
  if (from && to) cv::arrowedLine(img, *from, *to, {0, 255, 255}, 2, cv::LINE_AA, 0, 0.15);
  for (const Eigen::Vector3d& c : {grasp.contact_thumb_W, grasp.contact_finger_W})
    if (const auto px = projectW(frame, c)) cv::circle(img, *px, 6, {0, 0, 255}, 2, cv::LINE_AA);
  char text[160];
  std::snprintf(text, sizeof text, "grasp: score %.2f, width %.0f mm, tilt %.0f deg", grasp.score,
                1000.0 * grasp.width_m, grasp.tilt_deg);
  caption(img, text, {10, 22});
  caption(img, "thumb pad blue, finger pad orange, pregrasp thin", {10, 44});
  return img;
}

cv::Mat drawMeshViews(const TriangleMesh& mesh, const Eigen::Isometry3d& X_WC,
                      const Eigen::Vector3d& up_W, int panel_px) {
  NUDGE_CHECK(!mesh.faces.empty(), "drawMeshViews: the mesh has no faces");
  NUDGE_CHECK(panel_px >= 64, "drawMeshViews: panel_px = ", panel_px, " must be >= 64");
  const std::array<OrthographicView, 3> views = orthographicViews(X_WC, up_W);
  Eigen::Vector3d lo = mesh.vertices.front(), hi = lo;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  const Eigen::Vector3d center = 0.5 * (lo + hi);
  const double half = std::max(0.5 * (hi - lo).maxCoeff(), 0.01) * 1.1;
  const double scale = 0.5 * panel_px / half;
  std::vector<cv::Mat> panels;
  for (const OrthographicView& v : views) {
    cv::Mat panel(panel_px, panel_px, CV_8UC3, cv::Scalar(255, 255, 255));
    const auto pixel = [&](const Eigen::Vector3d& p) {
      const Eigen::Vector3d q = p - center;
      return cv::Point(static_cast<int>(0.5 * panel_px + scale * q.dot(v.x)),
                       static_cast<int>(0.5 * panel_px - scale * q.dot(v.y)));
    };
    // Painter's algorithm: far faces first; back faces are drawn too (an open mesh shows its
    // inside), darker.
    std::vector<std::size_t> order(mesh.faces.size());
    std::iota(order.begin(), order.end(), 0);
    std::vector<double> depth(mesh.faces.size());
    for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
      const Eigen::Vector3i& t = mesh.faces[f];
      depth[f] = (mesh.vertices[t[0]] + mesh.vertices[t[1]] + mesh.vertices[t[2]]).dot(v.toward);
    }
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return depth[a] < depth[b]; });
    const Eigen::Vector3d light = (v.toward + 0.5 * v.y + 0.3 * v.x).normalized();
    for (std::size_t f : order) {
      const Eigen::Vector3i& t = mesh.faces[f];
      const Eigen::Vector3d& a = mesh.vertices[t[0]];
      const Eigen::Vector3d& b = mesh.vertices[t[1]];
      const Eigen::Vector3d& c = mesh.vertices[t[2]];
      Eigen::Vector3d n = (b - a).cross(c - a);
      if (n.norm() < 1e-12) continue;
      n.normalize();
      const bool front = n.dot(v.toward) >= 0.0;
      const double shade = 0.25 + 0.75 * std::abs(n.dot(light));
      const cv::Scalar color = front ? cv::Scalar(230 * shade, 190 * shade, 120 * shade)
                                     : cv::Scalar(120 * shade, 120 * shade, 200 * shade);
      const cv::Point tri[3] = {pixel(a), pixel(b), pixel(c)};
      cv::fillConvexPoly(panel, tri, 3, color, cv::LINE_AA);
    }
    cv::putText(panel, v.name, {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.55, {40, 40, 40}, 1, cv::LINE_AA);
    cv::rectangle(panel, {0, 0}, {panel_px - 1, panel_px - 1}, {180, 180, 180});
    panels.push_back(panel);
  }
  cv::Mat out;
  cv::hconcat(panels, out);
  return out;
}

cv::Mat drawCollisionEvent(const GraspCollisionEvent& event) {
  NUDGE_CHECK(!event.frame_bgr.empty(), "drawCollisionEvent: the event has no frame");
  cv::Mat img = dimmed(event.frame_bgr);
  const collision::CollisionInput& in = event.monitor.detector_input;
  const collision::CollisionResult& d = event.monitor.detection;
  const int W = img.cols, H = img.rows;
  // The hand and arm mask, tinted, and its bounding box.
  if (!in.ignore_mask.empty() && in.ignore_mask.size() == img.size()) {
    cv::Mat tint(img.size(), CV_8UC3, cv::Scalar(255, 255, 0));
    cv::Mat blended;
    cv::addWeighted(img, 0.7, tint, 0.3, 0.0, blended);
    blended.copyTo(img, in.ignore_mask);
    std::vector<cv::Point> nz;
    cv::findNonZero(in.ignore_mask, nz);
    if (!nz.empty()) cv::rectangle(img, cv::boundingRect(nz), {255, 255, 0}, 1, cv::LINE_AA);
  }
  // The flow relative to the ego-motion, every 12 px, 4x.
  if (!in.flow.empty() && in.flow.type() == CV_32FC2 && in.flow.size() == img.size()) {
    for (int v = 6; v < H; v += 12)
      for (int u = 6; u < W; u += 12) {
        if (!in.ignore_mask.empty() && in.ignore_mask.at<std::uint8_t>(v, u)) continue;
        if (!in.valid_mask.empty() && !in.valid_mask.at<std::uint8_t>(v, u)) continue;
        const cv::Vec2f f = in.flow.at<cv::Vec2f>(v, u);
        if (!std::isfinite(f[0]) || !std::isfinite(f[1])) continue;
        // What the detector subtracted: the quadratic field or the kinematic prediction.
        const Eigen::Vector2d ego = collision::egoFlowAt(in, d, u, v);
        if (!ego.allFinite()) continue;
        const double ru = f[0] - ego.x(), rv = f[1] - ego.y();
        if (std::hypot(ru, rv) < std::max(0.3, d.motion_threshold_px * 0.5)) continue;
        cv::line(img, {u, v}, {static_cast<int>(u + 4 * ru), static_cast<int>(v + 4 * rv)},
                 {255, 120, 255}, 1, cv::LINE_AA);
      }
  }
  if (d.window.area() > 0) cv::rectangle(img, d.window, {0, 255, 255}, 2, cv::LINE_AA);
  for (std::size_t i = 0; i < d.clusters.size(); ++i) {
    const collision::FlowCluster& c = d.clusters[i];
    cv::Scalar color(160, 160, 160);
    if (c.distinct) color = {0, 165, 255};
    if (c.motion >= 0 && c.motion == d.colliding_motion) color = {0, 0, 255};
    const int r = std::clamp(static_cast<int>(std::sqrt(static_cast<double>(c.n))), 3, 40);
    cv::circle(img, {static_cast<int>(c.centroid_px.x()), static_cast<int>(c.centroid_px.y())}, r,
               color, 2, cv::LINE_AA);
  }
  for (int jaw = 0; jaw < 2; ++jaw) {
    const Eigen::Vector2d& t = in.jaw_tips_px[static_cast<std::size_t>(jaw)];
    if (!t.allFinite()) continue;
    const cv::Point p(static_cast<int>(t.x()), static_cast<int>(t.y()));
    cv::circle(img, p, 4, jaw == 0 ? cv::Scalar(255, 160, 60) : cv::Scalar(60, 200, 255), cv::FILLED);
    if (jaw == event.colliding_jaw) cv::circle(img, p, 11, {0, 0, 255}, 2, cv::LINE_AA);
  }
  const Eigen::Vector3d dt = event.offset.translation();
  const double dr = Eigen::AngleAxisd(event.offset.linear()).angle() * 180.0 / M_PI;
  char line1[200], line2[200];
  std::snprintf(line1, sizeof line1, "approach %d: %s collision, %s jaw%s, wrist %.1f N",
                event.approach + 1, collision::toString(event.source),
                event.colliding_jaw == 0 ? "thumb" : event.colliding_jaw == 1 ? "finger" : "unknown",
                event.jaw_from_vision ? " (vision)" : " (F/T)", event.wrist_force_n);
  std::snprintf(line2, sizeof line2, "reaction: offset %.1f mm, %.1f deg (x%.2f)%s", 1000.0 * dt.norm(),
                dr, event.offset_scale, event.stepped ? ", a step: the hand was where it was sent" : "");
  caption(img, line1, {10, 22});
  caption(img, line2, {10, 44});
  return img;
}

}  // namespace nudge::robot
