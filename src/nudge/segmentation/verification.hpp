#pragma once
// Verification of an estimated object motion (thesis §3.3.4) and the correction and extension of
// the hypothesis (§3.4.1).
//
// verifyMotion(): at the new place the hypothesis must match the scene (mean cartesian and colour
// distance to the nearest scene points small), lie in a changed region, and have moved far
// enough. The motion is measured as the mean displacement of the hypothesis's points, |X p - p|,
// which equals the translation for a pure translation and also counts a turn of the object about
// itself; X's own translation part is not used, it depends on where the world origin is.
// The matched points that also lie in a changed region are the confirmed points (§3.4.1).
//
// candidatePoints(): scene points near (not on) the confirmed points, in a changed region, whose
// old position (the inverse motion applied) was in a changed region too (§3.4.1).
//
// Matching of one point: its nearest scene points by position (k = 8), and among them the least
// joint distance sqrt(d_cart^2 + d_colour^2), with the colour distance of colored ICP
// (normalized RGB and brightness, the weights of ColoredIcpConfig). The k cartesian neighbours
// rather than a 7-D search keep the cartesian part honest: a point is never matched to a
// far-away point of the right colour.

#include <Eigen/Geometry>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "nudge/core/camera_model.hpp"
#include "nudge/geometry/kdtree.hpp"
#include "nudge/geometry/point_cloud.hpp"

namespace nudge {

/// Options of verifyMotion() and candidatePoints().
struct VerificationConfig {
  /// Cartesian distance [m] equivalent to the largest normalized-RGB distance; as colored ICP's
  /// ColoredIcpConfig::color_distance_m (§3.3.3, 10 cm in all with brightness).
  double color_distance_m = 0.09;
  /// Cartesian distance [m] equivalent to the largest brightness difference; as colored ICP.
  double brightness_distance_m = 0.045;

  /// A point counts as matched (and enters the mean errors) when its nearest scene point is within
  /// this [m]: 1 cm is 5-8 sigma of rgbd depth noise at 0.6-0.8 m (1.3-2 mm) plus the 2-4 mm grid
  /// spacing at stride 2, while a point of an object that did not move lands several cm off.
  double match_max_cartesian_m = 0.01;
  /// ... and its colour distance (fraction of the largest) is below this: 0.2 allows shading
  /// changes of a turned object and colour noise, not a different label colour.
  double match_max_color_error = 0.2;
  /// Mean cartesian error of the matched points must not exceed this [m] (§3.3.4 "no good match"):
  /// a correct alignment gives about sigma sqrt(2) + spacing / 2 = 3-4 mm, up to 5.2 mm for a
  /// turned box on the YCB heaps (an edge seen from another side), while a wrong pose's matched
  /// points spread over the whole 1 cm match radius (~7 mm on average).
  double max_mean_cartesian_error_m = 0.006;
  /// Mean colour error of the matched points must not exceed this (fraction of the largest):
  /// correct alignments give 0.03-0.06 under the sensor model's colour noise.
  double max_mean_color_error = 0.12;
  /// At least this fraction of the hypothesis's points must match: a wrong pose matches only a
  /// sliver (a table patch), the right one most of a hypothesis mostly on one object.
  double min_matched_fraction = 0.4;
  /// At least this fraction of the moved points must project into a changed region (§3.3.4: "the
  /// object has to lie in a part of the scene that has changed").
  double min_changed_fraction = 0.5;
  /// The mean point displacement must reach this [m]. The thesis uses 3 cm at 50-80 cm for its
  /// robot's depth perception (§3.3.4). With rgbd noise of sigma = 1.3-2 mm per point at 0.6-0.8 m
  /// the noise is not the limit: ICP averages over thousands of points (static scene in
  /// relocalizer_test: 0.1 mm drift; recovered moves: 0.3-1.2 mm). What matters is that the
  /// motion separates moved from unmoved points (§3.4.1): a point of a neighbour that did not
  /// move, carried along by X, must fail to match, so the motion has to exceed the match radius
  /// match_max_cartesian_m (1 cm = 5-8 sigma) by a margin. 2 cm = 2x that radius, 10 sigma of the
  /// per-point noise and >15x the measured pose error, and below the 5-12 cm that a push of
  /// §3.2.1 (8 cm) gives an object it moves at all.
  double min_motion_m = 0.02;

  /// Candidates (§3.4.1) lie at least this far from every confirmed point [m] ("not so close
  /// that it coincides"): 3 mm, about the grid spacing at stride 2 and 0.6-0.8 m ...
  double candidate_min_distance_m = 0.003;
  /// ... and at most this far from one [m]: 2 cm lets the hypothesis grow by a few grid cells
  /// per push; larger steps let points of a neighbouring moved object in (§3.4.1 discusses).
  double candidate_max_distance_m = 0.02;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// Outcome of verifyMotion().
struct VerificationResult {
  bool verified = false;                ///< all criteria of §3.3.4 are met
  std::string reason;                   ///< which criterion failed (or a summary when verified)
  double translation_m = 0.0;           ///< displacement of the hypothesis's centroid [m]
  double rotation_deg = 0.0;            ///< rotation angle of X_new_old [deg]
  double motion_m = 0.0;                ///< mean displacement of the hypothesis's points [m]
  double mean_cartesian_error_m = 0.0;  ///< of the matched points [m]
  double mean_color_error = 0.0;        ///< of the matched points (fraction of the largest)
  double matched_fraction = 0.0;        ///< matched points / hypothesis points
  double changed_fraction = 0.0;        ///< moved points projecting into a changed pixel
  /// Indices of hypothesis points that match well after the motion AND lie in a changed region
  /// (§3.4.1); filled whether or not the motion is verified.
  std::vector<int> confirmed;
};

/// Checks the motion X_new_old (old points in W to new points in W) of `hypothesis_old` against
/// the new scene (§3.3.4) and finds its confirmed points (§3.4.1). `changed_mask` is the change
/// detector's full-resolution CV_8UC1 mask of scene_new's camera. Throws nudge::Error for an
/// invalid config or a mask of the wrong size.
VerificationResult verifyMotion(const PointCloud& hypothesis_old,
                                const Eigen::Isometry3d& X_new_old, const OrganizedCloud& scene_new,
                                const cv::Mat& changed_mask, const VerificationConfig& config = {});
/// As above with `scene_tree` built over scene_new.cloud.points_W once for many calls, matching
/// on `num_threads` threads (0 = all; the result does not depend on it).
VerificationResult verifyMotion(const PointCloud& hypothesis_old,
                                const Eigen::Isometry3d& X_new_old, const OrganizedCloud& scene_new,
                                const KdTree3f& scene_tree, const cv::Mat& changed_mask,
                                const VerificationConfig& config, int num_threads = 0);

/// Extension candidates of §3.4.1: indices into scene_new.cloud of the points that lie between
/// candidate_min_distance_m and candidate_max_distance_m from the nearest of `confirmed_new_W`
/// (confirmed points at their new place), in a changed pixel of `changed_mask`, and whose old
/// position X_new_old^-1 p projects (camera_old, X_WC_old) into a changed pixel as well. Sorted
/// ascending. Throws nudge::Error for an invalid config or a mask of the wrong size.
std::vector<int> candidatePoints(const PointCloud& confirmed_new_W,
                                 const Eigen::Isometry3d& X_new_old,
                                 const OrganizedCloud& scene_new, const cv::Mat& changed_mask,
                                 const CameraModel& camera_old, const Eigen::Isometry3d& X_WC_old,
                                 const VerificationConfig& config = {});

/// Beyond the thesis, a physical check of a motion: of `hypothesis_old`'s points (seen from
/// `camera_W`, the camera centre of the frame they come from) whose material lies above the
/// support plane `support_W` (n_x, n_y, n_z, d; n^T p + d = height), the fraction that X_new_old
/// moves more than `margin_m` below it. A point's material is taken `inside_depth_m` behind it
/// along the camera ray -- the object is behind its visible surface -- so a pose that lays the
/// seen top of an object onto the table (its colour matching a patch of like colour there, its
/// new place in the changed region the object left) puts the body into the table, while a
/// correct pose leaves only the points near the object's bottom edge low. Points whose material
/// is below the plane already (the support's own surface, which a hypothesis may include) are
/// not counted. 0 when no point is above it.
double fractionMovedIntoSupport(const PointCloud& hypothesis_old, const Eigen::Isometry3d& X_new_old,
                                const Eigen::Vector4d& support_W, const Eigen::Vector3d& camera_W,
                                double inside_depth_m, double margin_m);

/// Distances of one point to its best match in the scene (see the file comment).
struct PointMatch {
  double cartesian_m = 0.0;  ///< to the matching scene point [m]; infinity if none within reach
  double color = 0.0;        ///< colour distance, fraction of the largest (0..1)
  double joint_m = 0.0;      ///< sqrt(cartesian^2 + (color * largest colour distance [m])^2)
};

/// Matches every point of `points_W` (already at its new place) to `scene` (with `tree` built
/// over scene.points_W) with the colour weights of `config`; neighbours farther than
/// `max_radius_m` are not considered (cartesian = infinity then). Parallel over points on
/// `num_threads` threads (0 = all); the result does not depend on it.
std::vector<PointMatch> matchToScene(const PointCloud& points_W, const PointCloud& scene,
                                     const KdTree3f& tree, double max_radius_m,
                                     const VerificationConfig& config, int num_threads = 0);

}  // namespace nudge
