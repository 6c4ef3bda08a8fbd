#include "nudge/shape/completion_images.hpp"

#include <algorithm>
#include <array>
#include <numeric>
#include <opencv2/imgproc.hpp>

#include "nudge/core/check.hpp"

namespace nudge {
namespace {

cv::Scalar bgr(const Rgb8& c) { return {double(c[2]), double(c[1]), double(c[0])}; }

void label(cv::Mat& image, const std::string& text) {
  cv::putText(image, text, {8, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.55, {0, 0, 0}, 3, cv::LINE_AA);
  cv::putText(image, text, {8, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.55, {255, 255, 255}, 1,
              cv::LINE_AA);
}

}  // namespace

cv::Mat drawCompletionSteps(const RgbdFrame& frame, const CompletionResult& result,
                            const Eigen::Isometry3d& X_RW) {
  NUDGE_CHECK(!frame.color.empty(), "drawCompletionSteps: empty frame");
  cv::Mat base;
  cv::resize(frame.color, base, {frame.color.cols / 2, frame.color.rows / 2}, 0, 0, cv::INTER_AREA);
  base *= 0.45;
  const Eigen::Isometry3d X_CR = (X_RW * frame.X_WC).inverse();
  const char* titles[4] = {"original", "+ mirrored", "+ sides", "+ bottom"};
  std::vector<cv::Mat> panels;
  for (int step = 0; step < 4; ++step) {
    cv::Mat panel = base.clone();
    // Farther points first, so that the visible side is on top.
    std::vector<std::pair<double, std::size_t>> order;
    for (std::size_t i = 0; i < result.points_R.size(); ++i) {
      if (static_cast<int>(result.categories[i]) > step) continue;
      const Eigen::Vector3d p_C = X_CR * result.points_R[i].cast<double>();
      if (p_C.z() > 0.0) order.emplace_back(-p_C.z(), i);
    }
    std::sort(order.begin(), order.end());
    for (const auto& [neg_z, i] : order) {
      const Eigen::Vector3d p_C = X_CR * result.points_R[i].cast<double>();
      const auto uv = frame.camera.project(p_C);
      if (!uv) continue;
      cv::circle(panel, {int(uv->x() / 2), int(uv->y() / 2)}, 1,
                 bgr(categoryColor(result.categories[i])), cv::FILLED);
    }
    label(panel, titles[step]);
    panels.push_back(panel);
  }
  cv::Mat out;
  cv::hconcat(panels, out);
  return out;
}

std::array<OrthographicView, 3> orthographicViews(const Eigen::Isometry3d& X_RC,
                                                  const Eigen::Vector3d& up_R) {
  const Eigen::Vector3d up = up_R.normalized();
  Eigen::Vector3d forward = X_RC.linear().col(2);  // the camera's view direction
  forward -= forward.dot(up) * up;
  if (forward.norm() < 1e-6) forward = X_RC.linear().col(1);
  forward.normalize();
  const Eigen::Vector3d right = forward.cross(up).normalized();
  return {{{right, up, -forward, "front"}, {forward, up, right, "side"}, {right, -forward, up, "top"}}};
}

cv::Mat drawCompletionViews(const CompletionResult& result, const Eigen::Isometry3d& X_RC,
                            const Eigen::Vector3d& up_R,
                            const std::vector<Eigen::Vector3f>& truth_R, int panel_px) {
  NUDGE_CHECK(!result.points_R.empty(), "drawCompletionViews: the completion has no points");
  NUDGE_CHECK(panel_px >= 64, "drawCompletionViews: panel_px = ", panel_px, " must be >= 64");
  const std::array<OrthographicView, 3> views = orthographicViews(X_RC, up_R);
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  for (const auto& p : result.points_R) center += p.cast<double>();
  center /= static_cast<double>(result.points_R.size());
  double half = 0.0;
  for (const auto& p : result.points_R)
    half = std::max(half, (p.cast<double>() - center).cwiseAbs().maxCoeff());
  for (const auto& p : truth_R) half = std::max(half, (p.cast<double>() - center).cwiseAbs().maxCoeff());
  half = std::max(half, 0.01) * 1.1;
  const double scale = 0.5 * panel_px / half;
  std::vector<cv::Mat> panels;
  for (const OrthographicView& v : views) {
    cv::Mat panel(panel_px, panel_px, CV_8UC3, cv::Scalar(255, 255, 255));
    auto pixel = [&](const Eigen::Vector3d& p) {
      const Eigen::Vector3d q = p - center;
      return cv::Point(int(0.5 * panel_px + scale * q.dot(v.x)),
                       int(0.5 * panel_px - scale * q.dot(v.y)));
    };
    for (const auto& p : truth_R) cv::circle(panel, pixel(p.cast<double>()), 1, {200, 200, 200}, cv::FILLED);
    std::vector<std::size_t> order(result.points_R.size());
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      return result.points_R[a].cast<double>().dot(v.toward) <
             result.points_R[b].cast<double>().dot(v.toward);
    });
    for (std::size_t i : order)
      cv::circle(panel, pixel(result.points_R[i].cast<double>()), 2,
                 bgr(categoryColor(result.categories[i])), cv::FILLED);
    cv::putText(panel, v.name, {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.55, {40, 40, 40}, 1,
                cv::LINE_AA);
    cv::rectangle(panel, {0, 0}, {panel_px - 1, panel_px - 1}, {180, 180, 180});
    panels.push_back(panel);
  }
  cv::Mat out;
  cv::hconcat(panels, out);
  return out;
}

}  // namespace nudge
