#pragma once
// Sensor models that turn the simulator's ideal renders into what a real camera delivers, so that
// perception is tested on realistic data (docs/sensors.md):
//   - applyColorNoise:   per-frame colour noise (read + shot noise, brightness flicker, white
//   balance)
//   - simulateRgbdDepth: a structured-light RGB-D depth sensor (Kinect-like; Nguyen et al. 2012)
//   - stereoDepth:       depth from a rectified colour pair by semi-global matching
//                        (Hirschmüller 2008, OpenCV's StereoSGBM)
// Every random draw comes from the caller's nudge::Rng, so a seed reproduces a capture bit for bit,
// and every capture draws fresh noise, so two captures of a static scene differ as with a real
// camera while averaging N captures reduces the noise by sqrt(N).

#include <opencv2/core/mat.hpp>

#include "nudge/core/camera_model.hpp"
#include "nudge/core/rng.hpp"

namespace nudge::sim {

/// Colour sensor noise. The defaults are those of a consumer RGB camera (Kinect v1 / RealSense
/// colour stream after the ISP) in indoor light: a few levels of per-pixel noise, below 1 % of
/// auto-exposure flicker between frames.
struct ColorNoiseConfig {
  /// Signal-independent (read/ISP) noise, per pixel and channel [8-bit levels, std]. 1.5 levels
  /// is the noise floor of a denoised consumer colour stream in dark regions.
  double pixel_sigma = 1.5;
  /// Shot (photon) noise: adds shot_noise_var_per_level * I to the variance of a pixel of ideal
  /// intensity I [levels^2 per level]. 0.02 gives sqrt(1.5^2 + 0.02*255) = 2.7 levels at white,
  /// 2.2 at mid-grey, the signal dependence of a Poisson-limited sensor after gain.
  double shot_noise_var_per_level = 0.02;
  /// Global brightness gain noise per frame (auto exposure / mains flicker) [relative std].
  /// 0.005 = 0.5 %, about 0.6 levels at mid-grey: visible in frame differences, as on real cameras.
  double flicker_sigma = 0.005;
  /// Per-channel gain noise per frame (auto white balance drift) [relative std]. 0.002 = 0.2 %,
  /// smaller than flicker because white balance adapts slowly.
  double white_balance_sigma = 0.002;
};

/// Adds per-frame sensor noise to an ideal colour image (two captures of a static scene differ as
/// with a real camera). Per frame one gain g = 1 + flicker_sigma*n is drawn, and per channel c a
/// gain g_c = 1 + white_balance_sigma*n_c; then each pixel and channel of ideal value I becomes
/// round(g*g_c*I + sqrt(pixel_sigma^2 + shot_noise_var_per_level*I)*n), saturated to 0..255
/// (n are independent standard normals). `bgr` must be CV_8UC3 and non-empty; throws nudge::Error
/// on a bad image or config. Draws from `rng` in raster order (deterministic per seed).
cv::Mat applyColorNoise(const cv::Mat& bgr, const ColorNoiseConfig& config, Rng& rng);

/// A structured-light RGB-D depth sensor (Kinect v1-like; also a fair stand-in for an active-stereo
/// RealSense at 0.5-1 m). Defaults follow Nguyen, Izadi & Lovell 2012, "Modeling Kinect Sensor
/// Noise for Improved 3D Reconstruction and Tracking" (3DIMPVT), whose axial model at 0.6 m gives
/// sigma_z = 1.28 mm; ../shared/real/pcl_kinect_static measures median |frame difference| 1.2-1.5
/// mm below 1 m, i.e. sigma ~ 1.3-1.6 mm per frame.
struct RgbdDepthConfig {
  // Axial noise model of Nguyen et al. 2012:
  //   sigma_z(z, theta) = a + b (z - z0)^2                                   for theta <= theta_1
  //   sigma_z(z, theta) = a + b (z - z0)^2 + c / sqrt(z) * theta^2 / (pi/2 - theta)^2  otherwise
  // with theta the angle between the surface normal and the viewing ray (the paper rotates a
  // plane in front of the sensor; at the image centre ray and optical axis coincide).
  double axial_sigma_base_m = 0.0012;       ///< a [m], Nguyen et al. 2012
  double axial_sigma_quadratic_m = 0.0019;  ///< b [m / m^2], Nguyen et al. 2012
  double axial_sigma_offset_m = 0.4;        ///< z0 [m], Nguyen et al. 2012
  double axial_sigma_angle_m = 0.0001;      ///< c [m * sqrt(m)], Nguyen et al. 2012
  double axial_angle_term_min_deg = 60.0;   ///< theta_1 [deg]: the angle term applies above it
  /// Multiplies sigma_z [-]; 1 = the Nguyen model, 0 = no axial noise (tests, ablations).
  double axial_noise_scale = 1.0;

  /// Lateral noise [px, std], applied as jitter of the depth edges: a pixel within
  /// edge_jitter_radius_px of a depth discontinuity takes its depth from a neighbour displaced by
  /// round(lateral_sigma_px * n) in u and v (truncated to the radius). Nguyen et al. 2012 fit
  /// sigma_L = 0.8 + 0.035 theta / (pi/2 - theta) px, 0.80-0.87 px below 60 deg; the constant 0.8
  /// is used. It makes object boundaries ragged and different in every
  /// frame. Not applied on smooth surfaces, where a lateral shift is already part of the measured
  /// axial noise. 0 disables.
  double lateral_sigma_px = 0.8;
  /// Radius of the edge band that jitters [px]; 2 = 2.5 sigma_L, beyond which shifts are rare.
  int edge_jitter_radius_px = 2;

  /// Two 4-neighbours whose ideal depths differ by more than edge_jump_ratio * (the nearer depth)
  /// form a depth discontinuity [-]. 0.02 = 12 mm at 0.6 m: a plane needs an incidence angle above
  /// 84 deg to exceed it between neighbours (those pixels are invalid as grazing anyway), while an
  /// object 1 cm in front of the table is a discontinuity.
  double edge_jump_ratio = 0.02;
  /// Pixels within this distance of a discontinuity, on both sides, are missing (0) [px]. 0 = only
  /// the two pixels across each jump (mixed pixels that a real sensor cannot decode); with the
  /// edge jitter this gives the 1-3 px ragged gap seen along real Kinect/RealSense edges.
  int edge_invalid_radius_px = 0;

  /// Baseline between the IR camera and the pattern projector, which sits at +x of the depth
  /// camera [m]. 0.075 m is the Kinect v1 baseline. Used for the projector shadow and the
  /// disparity quantization.
  double baseline_m = 0.075;
  /// Surfaces the projector cannot light (occluded from +x by a nearer surface) are missing: a
  /// band left of each foreground object, f*b*(1/z_near - 1/z_far) pixels wide (16 px for an object
  /// at 0.6 m before a table at 0.8 m). ../shared/real shows these bands on the left of objects in
  /// RealSense (ucn_demo) and Kinect (pcl_milk_cartoon) frames.
  bool projector_shadow = true;

  /// Surfaces seen at an incidence angle (normal vs viewing ray, normals estimated from the ideal
  /// depth) above this are missing [deg]: structured light is not decoded there. 78 deg is in the
  /// 75-80 deg range where Kinect and RealSense lose planes.
  double max_incidence_deg = 78.0;

  /// Quantization step in disparity [px]; when > 0 the depth is snapped to z = f b / (k * step)
  /// (after the noise, which dithers it). Kinect v1 reports disparity in 1/8 px (0.125), i.e.
  /// depth steps of 1.1 mm at 0.6 m and 7.1 mm at 1.5 m (f = 525 px, b = 0.075 m). Off (0) by
  /// default because Nguyen's sigma_z was fitted to the quantized Kinect output and so already
  /// contains it: 0.125 on top raises the std at 0.8 m from 1.5 to 2.0 mm. Turn it on to test
  /// against the depth staircase of a structured-light sensor.
  double disparity_step_px = 0.0;
  /// Final rounding of the depth [m]; 0.001 = the integer millimetres of depth.png and of the
  /// Kinect/RealSense drivers; it adds (1 mm)^2 / 12 to the variance (+2.6 % std at 0.6 m).
  /// 0 disables.
  double depth_step_m = 0.001;

  /// Probability that a pixel is missing at random in a frame [-]; 0.001 = 0.1 %, the isolated
  /// holes of real sensors (../shared/real/pcl_kinect_static: 0.5 % of pixels change validity
  /// between frames, most of them at edges).
  double dropout_probability = 0.001;

  /// Working range on the ideal depth [m]; outside it the sensor reports 0. 0.3 m is the near
  /// limit of a RealSense D4xx (a Kinect v1 needs 0.5 m), so that the table just in front of the
  /// 50-80 cm objects stays measured; 4 m is the Kinect v1 far limit.
  double min_depth_m = 0.3;
  double max_depth_m = 4.0;  ///< [m], see min_depth_m
};

/// The axial noise sigma_z [m] of `config` at depth z_m and incidence angle theta_rad (Nguyen et
/// al. 2012, see RgbdDepthConfig), including axial_noise_scale.
double axialSigma(const RgbdDepthConfig& config, double z_m, double theta_rad);

/// Realistic RGB-D depth from ideal depth (CV_32FC1, z along the optical axis [m], 0 = no
/// surface; non-finite and negative values are treated as no surface). Stages: (1) depth
/// discontinuities, grazing surfaces (normals from the ideal depth), projector shadows and the
/// working range are missing (0); (2) edge jitter (lateral noise); (3) axial noise
/// sigma_z(z, theta) independent per pixel and per frame; (4) disparity quantization and rounding
/// to depth_step_m; (5) random dropout. Returns CV_32FC1 metres, 0 = invalid. `ideal_depth_m` must
/// be camera.width x camera.height; throws nudge::Error on a bad image, camera or config. Draws
/// from `rng` in raster order (deterministic per seed, different per call).
cv::Mat simulateRgbdDepth(const cv::Mat& ideal_depth_m, const CameraModel& camera,
                          const RgbdDepthConfig& config, Rng& rng);

/// Cost aggregation of StereoSGBM (cv::StereoSGBM::MODE_*).
enum class SgbmMode {
  kFivePath,   ///< MODE_SGBM: 5 of Hirschmüller's paths in one pass (OpenCV's default)
  kEightPath,  ///< MODE_HH: the full 8 paths of Hirschmüller 2008 (two passes, more memory)
  kThreeWay,   ///< MODE_SGBM_3WAY: 3 paths, parallel over rows, fastest
  kFourPath,   ///< MODE_HH4: 4 paths
};

/// Semi-global block matching (Hirschmüller 2008, "Stereo Processing by Semiglobal Matching and
/// Mutual Information", PAMI 30(2)) as OpenCV's cv::StereoSGBM implements it, on the grey images.
/// Defaults are chosen for the head camera: depth 0.3-1.5 m at 640x480 with fx = 525-600 px.
struct StereoConfig {
  /// Distance of the right camera along +x of the left camera [m]; 0.09 m is a typical
  /// robot-head stereo pair and gives 1 px of disparity per 1.3 % of depth at 0.6 m (fx = 525).
  double baseline_m = 0.09;
  /// Smallest disparity searched [px]; 24 px = 1.97 m at fx = 525 (above 1.5 m with margin).
  int min_disparity = 24;
  /// Number of disparities searched, a multiple of 16 (OpenCV) [px]. 160 covers 24..183 px, i.e.
  /// down to 0.30 m at fx = 600 (180 px). The cost of SGBM grows linearly with it.
  int num_disparities = 160;
  /// Matching window side, odd [px]. 5 is small enough to keep depth edges within 2 px and large
  /// enough for a unique match on textured surfaces (OpenCV recommends 3-11).
  int block_size = 5;
  /// Penalty for a disparity change of 1 px between neighbours (Hirschmüller's P1); 0 = OpenCV's
  /// recommendation 8 * block_size^2 (one grey channel), which lets slanted surfaces follow.
  int p1 = 0;
  /// Penalty for a larger disparity change (P2 > P1); 0 = OpenCV's recommendation
  /// 32 * block_size^2, which keeps surfaces smooth but allows jumps at object edges.
  int p2 = 0;
  /// Left-right consistency: the disparity of the left pixel and that of its match in the right
  /// image may differ by at most this [px] (OpenCV's disp12MaxDiff); 0 disables. 1 px removes
  /// occluded and mismatched pixels.
  int disp12_max_diff = 1;
  /// The best cost must beat the second best (outside +-1 px) by this margin [%] (OpenCV's
  /// uniquenessRatio). 10 % rejects ambiguous matches on weak texture (OpenCV suggests 5-15).
  int uniqueness_ratio = 10;
  /// Connected disparity regions smaller than this are removed as speckles [px] (OpenCV suggests
  /// 50-200); 0 disables. 100 px is a 10x10 patch, smaller than any object the robot pushes.
  int speckle_window_size = 100;
  /// Maximum disparity variation inside a connected region [px]; OpenCV multiplies it by 16.
  /// 2 px lets a slanted surface be one region while separating objects.
  int speckle_range = 2;
  /// Clips the x-derivative prefilter [intensity levels] (OpenCV's preFilterCap); 63 = its default.
  int pre_filter_cap = 63;
  /// Path aggregation. kThreeWay: 63 ms per 640x480 frame on one core, vs 86 ms for kFivePath and
  /// 650 ms for kEightPath, with the same accuracy on the textured planes of the tests (median
  /// error 0.12 % vs 0.11 % of depth on a 30 deg plane, docs/sensors.md); its output does not
  /// depend on the number of OpenCV threads (checked for 1, 2 and 7).
  SgbmMode mode = SgbmMode::kThreeWay;
  /// OpenCV leaves the leftmost min_disparity + num_disparities columns unmatched. When true, both
  /// images are padded on the left by that much, so every pixel whose match is inside the right
  /// image gets a depth (like a real stereo camera, which loses only the true non-overlap); costs
  /// 10 % more time with kThreeWay (45 % with kFivePath) at 640 px width.
  bool pad_left_border = true;
};

/// Depth in the LEFT camera's frame from a rectified left/right colour pair (right camera = left
/// translated by +baseline along the camera x axis, same intrinsics), by OpenCV's StereoSGBM
/// (Hirschmüller 2008) on grey images, with left-right consistency, uniqueness and speckle
/// filtering so that wrong matches are rare. z = fx * baseline / disparity. Both images CV_8UC3
/// (BGR) or CV_8UC1 of the same type and of size left_camera.width x left_camera.height. Returns
/// CV_32FC1 metres, 0 = invalid (no unique or consistent match, or match outside the right image).
/// Throws nudge::Error on bad images, camera or config.
cv::Mat stereoDepth(const cv::Mat& left_bgr, const cv::Mat& right_bgr,
                    const CameraModel& left_camera, const StereoConfig& config);

}  // namespace nudge::sim
