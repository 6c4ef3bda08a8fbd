#pragma once
// Pictures of the pipeline's later stages for reports (nudge demo): the planned grasp drawn into
// the camera image, the mesh from three directions, and one collision event of a reactive grasp
// (thesis Fig. 5.4-5.6: the flow, its clusters, the window in front of the hand, the hand and the
// reaction). All images are BGR (CV_8UC3).

#include <Eigen/Geometry>
#include <opencv2/core/mat.hpp>
#include <vector>

#include "nudge/core/rgbd_frame.hpp"
#include "nudge/core/triangle_mesh.hpp"
#include "nudge/grasp/grasp_planner.hpp"
#include "nudge/robot/grasp_executor.hpp"

namespace nudge::robot {

/// `frame`'s colour image, dimmed, with `object_W` as green dots, the gripper's parts (pads,
/// finger links, palm) as box outlines at the grasp pose (solid) and the pregrasp pose (thin),
/// the approach as an arrow and the contacts as circles. Throws nudge::Error on an empty frame.
cv::Mat drawGraspPlan(const RgbdFrame& frame, const grasp::GripperModel& gripper,
                      const grasp::GraspCandidate& grasp,
                      const std::vector<Eigen::Vector3f>& object_W);

/// Three orthographic panels (`panel_px` square each) of `mesh` with flat Lambert shading, as
/// drawCompletionViews(): along the camera's horizontal view direction, from the side and from
/// above. `X_WC` is the camera the front view is taken from, `up_W` the vertical. Throws
/// nudge::Error on a mesh without faces.
cv::Mat drawMeshViews(const TriangleMesh& mesh, const Eigen::Isometry3d& X_WC,
                      const Eigen::Vector3d& up_W, int panel_px = 320);

/// The frame that fired, dimmed, with the flow field (every 12 px, relative to the estimated
/// ego-motion, 4x), the X-means clusters (circles at their centroids, area ~ n; red for the
/// colliding motion, orange for other distinct motions, grey otherwise), the window in front of
/// the hand (yellow), the hand and arm mask's bounding box (cyan), the fingertips (the colliding
/// jaw ringed) and a caption: sensor, jaw, corrective offset. Works for F/T-only events (no flow)
/// too. Throws nudge::Error if the event has no frame.
cv::Mat drawCollisionEvent(const GraspCollisionEvent& event);

}  // namespace nudge::robot
