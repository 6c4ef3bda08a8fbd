#pragma once
// The learned object descriptor of thesis §3.5: "The descriptor is simply the point cloud of a
// confirmed object hypothesis that was saved." The object has been pushed several times, so there
// is one confirmed cloud per push -- one view of the object each -- and, from the relocalization
// that tracked it, the rigid motion between them ("it might be helpful to fuse the different
// segmentations using the determined 3D transformations caused by the pushes").
//
// On disk a model is a directory a user can open in MeshLab or CloudCompare:
//
//     MODELDIR/model.json     format, version, name, num_views, per view: file, push, num_points,
//                             hypothesis_id, transform_known, X_MV (16 numbers, row-major),
//                             X_WC (16 numbers), camera {width, height, fx, fy, cx, cy}
//     MODELDIR/view_00.ply    the confirmed points of view 0 in the learning scene's frame W
//     MODELDIR/view_01.ply    ...
//
// The model frame M is the object where view 0 saw it: X_MV maps view V's points onto the place
// they had in view 0 (identity for view 0). readObjectModel() is strict: every inconsistency
// (missing or truncated file, malformed JSON, wrong counts, non-finite or non-rigid transforms,
// a missing or broken PLY) is a nudge::Error naming the file and the field.

#include <Eigen/Geometry>
#include <filesystem>
#include <string>
#include <vector>

#include "nudge/core/camera_model.hpp"
#include "nudge/geometry/point_cloud.hpp"

namespace nudge {

/// One view of a learned object: the confirmed points of its segmentation after one push.
struct ObjectView {
  /// Confirmed points in the learning scene's world frame W at the time of the view, with colour.
  PointCloud points_W;
  /// Pose of the camera that saw the view (to place the view in front of another camera).
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
  CameraModel camera;  ///< intrinsics of that camera
  /// Maps the view's points to the model frame M (the object's placement in view 0).
  Eigen::Isometry3d X_MV = Eigen::Isometry3d::Identity();
  /// False when the segmenter tracked another hypothesis than view 0's (X_MV is then identity and
  /// means nothing): the views are still usable for recognition, just not fusable.
  bool transform_known = true;
  int push = 0;            ///< the push after which the view was taken (1-based; 0 = unknown)
  int hypothesis_id = -1;  ///< the segmenter's tracked hypothesis id, -1 if unknown
};

/// A learned object: its views, in the order they were taken.
struct ObjectModel {
  std::string name;  ///< free text (e.g. the scene seed it was learned in)
  std::vector<ObjectView> views;

  /// Empty string if every view has points satisfying the PointCloud invariant, finite
  /// coordinates, a valid camera and rigid transforms; otherwise what is wrong.
  std::string validate() const;
};

/// Input of buildObjectModel(): the segmentation after one push.
struct SegmentationView {
  PointCloud confirmed_W;  ///< the selected hypothesis's confirmed points in W
  /// The tracked hypothesis's motion since it was first seen (TrackedHypothesis::X_now_first).
  Eigen::Isometry3d X_now_first = Eigen::Isometry3d::Identity();
  int hypothesis_id = -1;  ///< TrackedHypothesis::id
  CameraModel camera;
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
  int push = 0;  ///< 1-based
};

/// The model of the segmentations `inputs` (views with fewer than `min_points` confirmed points
/// are left out: a rigid fit on fewer is noise). The transform of view k to view 0 is
/// X_now_first(0) X_now_first(k)^-1 when both tracked the same hypothesis. Throws nudge::Error
/// when min_points < 3.
ObjectModel buildObjectModel(const std::string& name, const std::vector<SegmentationView>& inputs,
                             int min_points = 30);

/// Writes the model directory (created if needed; see the file comment). Existing view_NN.ply
/// beyond the model's views are removed so that the directory shows exactly this model. Throws
/// nudge::Error for an invalid model or an unwritable directory.
void writeObjectModel(const std::filesystem::path& dir, const ObjectModel& model);

/// Reads a model directory written by writeObjectModel(). Throws nudge::Error naming the file and
/// field on any inconsistency (see the file comment).
ObjectModel readObjectModel(const std::filesystem::path& dir);

}  // namespace nudge
