#pragma once
// Pictures of a shape completion (thesis Fig. 4.3 and 6.9): the steps drawn into the camera image,
// and the completed shape from three directions, coloured by category.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <opencv2/core/mat.hpp>
#include <vector>

#include "nudge/core/rgbd_frame.hpp"
#include "nudge/shape/symmetry_completion.hpp"

namespace nudge {

/// Four panels side by side (BGR), each the dimmed camera image with points projected into it:
/// the original points, then with the mirrored points, the sides and the bottom added (Fig. 4.3
/// b-f). `X_RW` maps the frame's world coordinates into the result's frame R (identity when R is
/// that frame's W). Panels are half the frame's size. Throws nudge::Error on an empty frame.
cv::Mat drawCompletionSteps(const RgbdFrame& frame, const CompletionResult& result,
                            const Eigen::Isometry3d& X_RW = Eigen::Isometry3d::Identity());

/// One orthographic panel's axes in R: the image's x and up axes, and the depth axis pointing
/// towards the viewer (nearer points have a larger coordinate along it).
struct OrthographicView {
  Eigen::Vector3d x, y, toward;
  const char* name;
};

/// The panels of drawCompletionViews(): front (along the camera's horizontal view direction,
/// `X_RC` the camera in R), side (turned 90 deg about the vertical `up_R`) and top.
std::array<OrthographicView, 3> orthographicViews(const Eigen::Isometry3d& X_RC,
                                                  const Eigen::Vector3d& up_R);

/// Three orthographic panels (BGR, `panel_px` square each) of the completed shape coloured by
/// category: seen along the camera's horizontal view direction (front), from the side (turned
/// 90 deg about the vertical) and from above, nearer points drawn over farther ones. `X_RC` is
/// the principal camera in R, `up_R` the vertical. If `truth_R` is not empty it is drawn as grey
/// points behind (the true shape, for evaluations). Throws nudge::Error on an empty result.
cv::Mat drawCompletionViews(const CompletionResult& result, const Eigen::Isometry3d& X_RC,
                            const Eigen::Vector3d& up_R,
                            const std::vector<Eigen::Vector3f>& truth_R = {}, int panel_px = 320);

}  // namespace nudge
