#pragma once
// The pushability filter of thesis §3.1.4: only hypotheses that are higher than their direct
// surroundings are kept. Heights are measured above the support surface (the table), which is
// found in the depth image; a multi-scale comparison of binned mean heights with their eight
// neighbours gives a "local height" map, and a region passes if it is locally higher and not the
// support itself.

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "nudge/core/rgbd_frame.hpp"

namespace nudge {

/// Options of computeHeightMap() and liesHigherThanSurroundings(). Pixel lengths are given for a
/// 640-px wide image and scaled with the image width.
struct HeightFilterConfig {
  // ---- Support plane ----------------------------------------------------------------------------
  /// Depths outside [min_depth_m, max_depth_m] are ignored [m]. 0.1 m: nothing the head camera
  /// sees is nearer; 4 m: Kinect-class depth noise exceeds ~2 cm beyond, too coarse for the
  /// centimetre heights of table-top objects.
  double min_depth_m = 0.1;
  double max_depth_m = 4.0;  ///< see min_depth_m [m]
  /// RANSAC uses every sample_stride_px-th pixel in u and v [px at 640 wide]: 4 gives ~19 000
  /// points at 640x480, far more than a plane needs, in ~1 ms of back-projection.
  int sample_stride_px = 4;
  /// RANSAC hypotheses per plane. With half the points on the support, a 3-point sample is
  /// all-inlier with probability 1/8, so 200 draws miss it with probability (7/8)^200 ~ 3e-12;
  /// even a plane holding 20 % of the points is missed with probability < 0.2 %.
  int ransac_iterations = 200;
  /// Hypotheses are scored on at most this many of the sampled points (evenly strided); the
  /// winner is then refit on all its inliers. 3000 points estimate an inlier fraction to ~1 %.
  int ransac_score_points = 3000;
  /// Point-to-plane distance of a plane inlier [m]. 1.5 cm covers Kinect/RealSense noise on a
  /// table at 1-1.5 m (~3-8 mm, ../shared/real/README.md) and carpet texture, and is still below
  /// the height of the flattest pushable objects.
  double plane_inlier_distance_m = 0.015;
  /// Planes are extracted one after another (inliers removed) up to this many: the support, the
  /// floor below it (ucn_demo/000005 shows both) and one wall or table side.
  int max_planes = 3;
  /// A plane is a support candidate only if it holds at least this fraction of the sampled
  /// points. 0.15: a table seen by a head camera fills a third or more of the image; single faces
  /// of table-top objects (the largest, the laptop of pcl_kinect_static, has ~13 %) stay below.
  double min_plane_fraction = 0.15;
  /// With a known pose the support normal must be within this angle of world up z_W [deg]: a
  /// table is level to within a few degrees; 15 deg also admits a slightly tilted camera model.
  double max_support_tilt_known_pose_deg = 15.0;
  /// Without a pose (gravity unknown) the support normal, oriented towards the camera, must be
  /// within this angle of the image's up direction -y_C [deg]; the angle equals the camera's
  /// downward pitch for an unrolled camera. 80 deg admits any head camera from level to steeply
  /// down and rejects walls (a wall facing the camera makes > 90 deg when the camera looks down).
  /// If no plane qualifies, the largest plane is taken.
  double max_support_tilt_unknown_pose_deg = 80.0;
  /// Among qualifying planes within this angle of the largest, the one nearest the camera
  /// (highest) is the support [deg]: a table top seen together with the floor below it.
  double max_parallel_deg = 10.0;
  /// Seed of the RANSAC draws (nudge::Rng), so that the same frame gives the same plane.
  std::uint64_t seed = 1;

  // ---- Support context ------------------------------------------------------------------------
  /// Heights above this are not on the support [m]: no pushable table-top object is taller than
  /// ~0.5 m, while walls and people behind the table are.
  double max_height_m = 0.6;
  /// Heights below this are not on the support [m]: the floor or background below/behind the
  /// table. -5 cm leaves room for noise and a slight misfit of the plane at the image border.
  double min_height_m = -0.05;

  // ---- Local height (§3.1.4) -------------------------------------------------------------------
  /// Bin sizes of the multi-scale comparison [px at 640 wide]. 8 px resolves the smallest
  /// objects (a 2 cm can at 0.8 m spans ~15 px); 64 px is about the largest object extent
  /// (cf. sigma_wide = 80 px of §3.1.3). Octave steps cover the range evenly.
  std::vector<int> bin_sizes_px = {8, 16, 32, 64};
  /// A bin takes part only if at least this fraction of its pixels has a usable height: a mean of
  /// fewer points (occlusion shadows, invalid depth) is dominated by flying pixels.
  double min_bin_fill = 0.25;

  // ---- Decision -------------------------------------------------------------------------------
  /// A region is higher than its surroundings if its mean local height exceeds this [m]. The
  /// local height sums, over the scales, bin mean minus neighbour mean; flat table regions give
  /// |mean| < 3 mm (noise), a 4-cm can gives > 2 cm. 1 cm sits between, above the noise of the
  /// ../shared/real frames.
  double min_local_height_m = 0.01;
  /// A region counts as the support itself unless its mean height above the support exceeds this
  /// [m]. 1 cm is ~3x the depth noise at 1 m, and objects flatter than that cannot be pushed
  /// without sliding the hand over them.
  double min_height_above_support_m = 0.01;
  /// A region needs a usable height on at least this fraction of its pixels, else there is too
  /// little depth to judge it (black or shiny surfaces, out of range) and it is rejected.
  double min_valid_fraction = 0.3;
  /// Of the region's pixels with depth, at least this fraction must be over the support (inside
  /// the support context), else it is background (walls, floor, things behind the table).
  double min_context_fraction = 0.5;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// Heights of one frame above its support, and the §3.1.4 local height map.
struct HeightMap {
  /// Signed height above the support plane [m], CV_32FC1 of the image's size, positive on the
  /// camera's side; NaN where the depth is invalid or out of range.
  cv::Mat height_m;
  /// §3.1.4 local height [m], CV_32FC1: the sum over the bin scales of (mean height of the pixel's
  /// bin - mean height of its eight neighbour bins), from support-context pixels only; NaN where
  /// no scale had a usable bin.
  cv::Mat local_height;
  /// The support plane (n_x, n_y, n_z, d) with n^T p_W + d = height, |n| = 1, in W (the camera
  /// frame C when the pose is unknown). Zero if no support was found.
  Eigen::Vector4d support_plane_W = Eigen::Vector4d::Zero();
  /// CV_8UC1, 255 where the pixel's height is usable: depth valid, height in [min_height_m,
  /// max_height_m], and the pixel or its foot on the support plane inside the support area (the
  /// convex hull of the support's inliers in the image). Everything else is background.
  cv::Mat support_context;
  /// Sampled points on the support plane, as a fraction of all sampled points with depth.
  double support_fraction = 0.0;
  /// False if no support could be found (no or too little valid depth); `failure` says why, the
  /// images are then empty and liesHigherThanSurroundings() rejects every region.
  bool valid = false;
  std::string failure;  ///< why `valid` is false; empty otherwise
};

/// The support plane alone: the first step of computeHeightMap(), without the height maps.
struct SupportPlaneFit {
  /// (n_x, n_y, n_z, d) with n^T p_W + d = height above it (HeightMap::support_plane_W); zero if
  /// none was found.
  Eigen::Vector4d plane_W = Eigen::Vector4d::Zero();
  double fraction = 0.0;  ///< as HeightMap::support_fraction
  bool valid = false;     ///< false if no support was found; `failure` says why
  std::string failure;    ///< empty when valid
};

/// The support plane of `frame`, found exactly as computeHeightMap() finds it (same RANSAC, same
/// choice), for callers that need the plane only. Throws nudge::Error for an invalid frame or
/// config.
SupportPlaneFit frameSupportPlane(const RgbdFrame& frame, const HeightFilterConfig& config = {});

/// Heights above the support and the local height map of `frame` (§3.1.4). With frame.pose_known
/// the support is the dominant near-horizontal plane in W (world z up; the table top need not be
/// at z_W = 0); otherwise the dominant plane facing the camera from below, found by sequential
/// RANSAC on the back-projected depth, with its normal oriented towards the camera. Throws
/// nudge::Error if the frame or the config is invalid; a frame without usable depth gives a
/// HeightMap with valid = false and the reason.
HeightMap computeHeightMap(const RgbdFrame& frame, const HeightFilterConfig& config = {});

/// True if the region of `pixels` lies higher than its surroundings (§3.1.4): enough of it has a
/// usable height (min_valid_fraction) and lies over the support (min_context_fraction), its mean
/// local height exceeds min_local_height_m, and its mean height above the support exceeds
/// min_height_above_support_m (so that the table itself never passes). `score`, if given,
/// receives the mean local height [m] (0 if it cannot be computed). An invalid map or an empty
/// region gives false. Throws nudge::Error for a pixel outside the map or an invalid config.
bool liesHigherThanSurroundings(const HeightMap& map, const std::vector<cv::Point>& pixels,
                                const HeightFilterConfig& config = {}, double* score = nullptr);

}  // namespace nudge
