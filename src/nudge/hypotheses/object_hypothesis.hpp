#pragma once
// The representation of an initial object hypothesis (thesis §3.1.5): "a set of 3D points with
// associated color information", each point knowing the pixel it was seen at, so that the image
// region the hypothesis occupies is available as well. Plus the summary numbers that push planning
// (§3.2.1) needs: where the hypothesis is and how large it is.

#include <Eigen/Core>
#include <vector>

#include "nudge/geometry/point_cloud.hpp"

namespace nudge {

/// One initial object hypothesis (§3.1.5).
struct ObjectHypothesis {
  /// Which §3.1 heuristic produced the hypothesis.
  enum class Cue {
    kColorRegion,  ///< a maximally stable single-coloured region (§3.1.1)
    kPlane,        ///< a cluster of a RANSAC plane (§3.1.2)
    kSphere,       ///< the inliers of a RANSAC sphere (§3.1.2)
    kCylinder,     ///< the inliers of a RANSAC cylinder (§3.1.2)
    kSalient,      ///< a salient region not covered by the other cues (§3.1.3)
  };

  int id = 0;  ///< index in the result, 0..n-1
  Cue cue = Cue::kColorRegion;
  /// The hypothesis's RGB-D points in the world frame W (the camera frame when the frame has no
  /// pose), with colour, normals and the full-resolution pixel each was seen at. Sampled on the
  /// cloud grid of the generator (every pixel_stride-th pixel), so each point stands for a
  /// stride x stride block of pixels.
  PointCloud points;
  Eigen::Vector3d centroid_W = Eigen::Vector3d::Zero();  ///< mean of the points [m]
  Eigen::Vector3d extent_m = Eigen::Vector3d::Zero();    ///< size of the points' AABB in W [m]
  /// Largest distance of a point from the centroid [m]: the radius of a ball around the
  /// centroid holding the hypothesis, used by push planning (§3.2.1) to start outside it.
  double max_radius_m = 0.0;
};

/// "color_region", "plane", "sphere", "cylinder" or "salient".
const char* toString(ObjectHypothesis::Cue cue);

/// The summary numbers (centroid, extent, max radius) of `points`, written into `h`; zeros for an
/// empty cloud.
void updateHypothesisSummary(ObjectHypothesis& h);

}  // namespace nudge
