#pragma once
// The shape quality measures of thesis §6.2.1: a completed object point cloud (chapter 4) against
// the true object model, both in the world frame W.
//
// Alignment. "The two point clouds are placed so that their centers are in the same location, and
// one of them is rotated to all six possible orientations that can be reached by rotations of 180°
// around the three coordinate axes. The ICP result with the smallest mean error is selected." The
// rotations by 180° about x, y and z and the identity are only four orientations, and they are
// closed under composition (R_x R_y = R_z), so no sequence of such turns reaches a fifth; the
// "six" does not follow from the text. Three readings are offered (AlignmentStarts): the four
// half-turns the text describes, six rotations that assign the object's axes to the frame's axes
// in each of the 3! ways (the number the text gives), and all 24 axis-aligned rotations (the
// product of the two, the rotation group of the cube). The default is the 24: it contains every
// reading of the thesis's six, so the selected alignment is never worse than theirs, and the
// thesis itself warns that a missed optimum "underestimate[s] the quality of the shape
// estimation"; the 25 ICP runs on a 500-point subsample take ~0.2-0.4 s per object, the whole
// comparison ~0.5 s (shape_metrics_test: a YCB scan).
// One more start is the completion where it is: the alignment then never ends worse (by ICP's
// own mean error) than no alignment at all, which matters for a partial completion whose centroid
// is far from the model's. ICP is Besl-McKay point-to-point (nearest neighbours by KdTree3f,
// rigid step by fitRigidTransform, i.e. [Horn, 1987]); the completed cloud is the one moved, the
// model is the target: a completion that lacks parts then still fits the part of the model it
// has. The winner is the start with the smallest mean completed -> model distance (ICP's error).
//
// Because the completion and the model are both in W, the measures are also reported without any
// re-alignment (ShapeMetricsResult::unaligned). Those are the honest figures for grasping: a grasp
// planned on the completion is executed in W, where a shape that is right but misplaced fails.
//
// Distances: mean nearest-neighbour distance from each completed point to the model and from each
// model point to the completion [mm]. The model is an area-uniform random sample of the mesh
// (ShapeMetricsConfig::model_spacing_m), so a mean over model points is a mean over the model's
// surface area. A sample at spacing s puts the nearest sample ~0.5 s from a surface point, so both
// figures have a floor of about half the spacing of the sparser cloud involved (the thesis: the
// measure "is also affected by the pixel density").
//
// Silhouettes: both clouds are projected along x, y and z into binary images on a common pixel
// grid; IoU |S1 n S2| / |S1 u S2| and the ZNCC of the two 0/1 images, per axis and their mean.
// Fairness between a dense model and a sparse completion: each point marks one pixel, and both
// images are closed morphologically (dilation then erosion with the same disc), which fills the
// gaps between neighbouring points without growing the outline. For the closing to treat both
// alike, the model is sampled for the silhouettes at the completion's own spacing (the median
// distance of a completed point to its 4th nearest neighbour, which is the grid spacing s of a
// grid-like cloud and 1.13 s for a random one of the same density), and both are closed with the
// same radius, a multiple of that spacing. Notches narrower than twice the radius are filled in
// both images alike. The ZNCC is taken over the common grid (the union's bounding box plus the
// closing margin), so unlike the IoU it also depends on how much background the grid holds.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "nudge/core/triangle_mesh.hpp"
#include "nudge/geometry/point_cloud.hpp"

namespace nudge::eval {

/// Total area of the mesh's triangles [m^2 for a mesh in metres]. Throws nudge::Error on an empty
/// mesh, an out-of-range face index or a non-finite vertex.
double meshArea(const TriangleMesh& mesh);

/// `count` points drawn area-uniformly from the mesh's surface (a triangle with probability
/// proportional to its area, then uniform barycentric coordinates), reproducibly from `seed`
/// (nudge::Rng). Throws nudge::Error on an empty mesh, bad face indices, non-finite vertices, zero
/// total area or count = 0.
std::vector<Eigen::Vector3f> samplePointsOnMesh(const TriangleMesh& mesh, std::size_t count,
                                                std::uint64_t seed);

/// As samplePointsOnMesh with count = ceil(area / spacing_m^2), i.e. one point per spacing_m^2 of
/// surface on average (the density of a grid of that spacing). Throws nudge::Error if spacing_m
/// is not finite and > 0 or the count would exceed 50 million points.
std::vector<Eigen::Vector3f> samplePointsOnMeshAtSpacing(const TriangleMesh& mesh, double spacing_m,
                                                         std::uint64_t seed);

/// The initial orientations of the multi-start ICP (see the file comment).
enum class AlignmentStarts {
  kHalfTurns,         ///< identity and 180° about x, y and z (4): the text's literal rotations
  kAxisPermutations,  ///< one rotation per assignment of the axes (6): the text's number
  kCubeRotations,     ///< all 24 axis-aligned rotations (kHalfTurns x kAxisPermutations)
};

/// The rotations of `starts` (applied about the centroid of the completed cloud), identity first.
std::vector<Eigen::Matrix3d> alignmentRotations(AlignmentStarts starts);

/// Options of compareShapes().
struct ShapeMetricsConfig {
  /// Initial orientations of the ICP (§6.2.1). Default: all 24, see the file comment.
  AlignmentStarts starts = AlignmentStarts::kCubeRotations;
  /// Completed points used by the ICP of each start; a larger cloud is subsampled with a fixed
  /// stride, and the winning start is then refined with all points. 500 is about the thesis's
  /// segments (100-900 points, §6.2.2) and far more than 6 degrees of freedom need; it keeps the
  /// 25 starts at ~0.2-0.4 s (an ICP iteration costs ~0.4 us per point).
  int icp_max_points = 500;
  /// Iteration limit of each ICP run. From a start near the optimum point-to-point ICP converges
  /// in 10-45 iterations (shape_metrics_test); 50 bounds the cost of the starts that do not.
  int icp_max_iterations = 50;
  /// An ICP run has converged when an iteration rotates the cloud by less than this [rad]
  /// (1e-5 rad: 1 um at 10 cm) ...
  double icp_rotation_eps_rad = 1e-5;
  /// ... and moves it by less than this [m] (1 um, far below the model sampling).
  double icp_translation_eps_m = 1e-6;
  /// Spacing of the model sample used for the distances and as the ICP target [m] (a mesh model
  /// only). 1 mm: its floor (~0.5 mm) is small against the errors of interest (the thesis's mean
  /// errors reach 30 mm), and a 0.2 m^2 YCB pitcher still gives only 200 000 points.
  double model_spacing_m = 0.001;
  /// Pixel edge of the silhouette images [m]. An outline edge moves by a whole pixel when the
  /// points cross a pixel border (a face parallel to the projection marks one column of pixels or
  /// the next), so a silhouette's extent is quantized to +-1 pixel per edge: at 1 mm that is
  /// +-2.5 % of IoU per edge across a 4 cm side. 1 mm is finer than the ~4 mm spacing of a
  /// segment at 320x240 and 1 m (§6.2.2), and a 30 cm object still needs only 300 x 300 pixels.
  double silhouette_pixel_m = 0.001;
  /// Spacing at which a mesh model is sampled for the silhouettes [m]; 0 = the completion's own
  /// (median distance to the 4th nearest neighbour, see the file comment), at least a pixel.
  double silhouette_spacing_m = 0.0;
  /// Radius of the closing disc as a multiple of the silhouette spacing. 1.5: a random sample at
  /// spacing s leaves empty discs of radius up to ~1.5 s among 1000 points (the largest empty
  /// circle grows like s sqrt(ln N / pi)), and each must be filled; a grid-like sensor cloud needs
  /// only 0.5.
  double closing_radius_factor = 1.5;
  /// Seed of the model samples.
  std::uint64_t seed = 1;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// The measures of §6.2.1 for one relative placement of completion and model.
struct ShapeScores {
  double completed_to_model_mm = 0.0;  ///< mean distance of a completed point to the model [mm]
  double model_to_completed_mm = 0.0;  ///< mean distance of a model point to the completion [mm]
  double iou = 0.0;   ///< mean silhouette IoU over the three projections (1 = identical)
  double zncc = 0.0;  ///< mean silhouette ZNCC over the three projections (1 = identical)
  /// Per projection direction: index 0 projects along x (image over y, z), 1 along y, 2 along z.
  std::array<double, 3> iou_axis{};
  std::array<double, 3> zncc_axis{};  ///< as iou_axis
};

/// Outcome of compareShapes().
struct ShapeMetricsResult {
  /// After the multi-start ICP of §6.2.1: the thesis's figures.
  ShapeScores aligned;
  /// The completion where it is, in W: the figures that matter for a grasp executed in W.
  ShapeScores unaligned;
  /// The alignment: a completed point p_W moves to X_model_completed * p_W.
  Eigen::Isometry3d X_model_completed = Eigen::Isometry3d::Identity();
  /// Rotation angle and translation length of X_model_completed [deg], [mm].
  double alignment_rotation_deg = 0.0;
  double alignment_translation_mm = 0.0;
  /// The winning start: an index into alignmentRotations(config.starts), or its size for the
  /// start from the given placement.
  int best_start = 0;
  int num_starts = 0;                 ///< ICP starts tried: the rotations plus the given placement
  int completed_points = 0;           ///< points of the completion
  int model_points = 0;               ///< points of the model's distance sample
  int silhouette_model_points = 0;    ///< points of the model's silhouette sample
  double silhouette_spacing_m = 0.0;  ///< spacing used for the model's silhouette sample [m]
  int closing_radius_px = 0;          ///< radius of the closing disc [px]
  double ms = 0.0;                    ///< wall time of the call [ms]
};

/// Compares a completed cloud with the true mesh, both in W (§6.2.1, see the file comment).
/// Throws nudge::Error for an invalid config, an empty completion or one with a non-finite point
/// (naming its index), or an empty, invalid or zero-area mesh.
ShapeMetricsResult compareShapes(std::span<const Eigen::Vector3f> completed_W,
                                 const TriangleMesh& model_W,
                                 const ShapeMetricsConfig& config = {});
/// As above for the points of a PointCloud.
ShapeMetricsResult compareShapes(const PointCloud& completed, const TriangleMesh& model_W,
                                 const ShapeMetricsConfig& config = {});
/// As above with the model given as points (e.g. an already sampled model): they serve as the
/// distance sample, the ICP target and the silhouette sample alike (model_spacing_m and
/// silhouette_spacing_m are not used). Throws nudge::Error for empty or non-finite model points.
ShapeMetricsResult compareShapes(std::span<const Eigen::Vector3f> completed_W,
                                 std::span<const Eigen::Vector3f> model_points_W,
                                 const ShapeMetricsConfig& config = {});

/// Silhouette similarity of two clouds projected along x, y and z.
struct SilhouetteScores {
  std::array<double, 3> iou{};   ///< per projection axis (0 = along x, ...)
  std::array<double, 3> zncc{};  ///< per projection axis
  /// Pixels of each axis's common grid (the union's bounding box plus a margin of
  /// closing_radius_px + 1 pixels on every side), over which the ZNCC is computed.
  std::array<long long, 3> grid_pixels{};
  /// Pixels set in each silhouette after closing, per axis.
  std::array<long long, 3> pixels_a{}, pixels_b{};
};

/// The silhouette measures of §6.2.1 for two point sets: each point marks its pixel (edge
/// pixel_m) on a grid common to both, each image is closed with a disc of radius
/// closing_radius_px (0 = no closing), then IoU and ZNCC. The ZNCC of two 0/1 images is 0 when
/// either is constant. Throws nudge::Error on empty or non-finite inputs, pixel_m not finite and
/// > 0, closing_radius_px < 0, or a grid above 10^8 pixels.
SilhouetteScores compareSilhouettes(std::span<const Eigen::Vector3f> a_W,
                                    std::span<const Eigen::Vector3f> b_W, double pixel_m,
                                    int closing_radius_px);

}  // namespace nudge::eval
