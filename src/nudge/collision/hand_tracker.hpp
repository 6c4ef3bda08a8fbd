#pragma once
// Visual tracking of the robot's own hand (thesis §5.1.1): an annealed particle filter over the
// hand's position, orientation and jaw opening, rated by the red spherical wrist marker and the
// blue fingertips seen in the camera image. Its output feeds the visual collision detection of
// §5.1.3 (where the fingertips are, which pixels are the hand) and, through the offset between
// the believed and the tracked pose, the robot's calibration correction.
//
// Choices where the thesis is silent, or where nudge's hand and sensor differ from ARMAR-III's
// (each one a field of HandTrackerConfig):
// - State. ARMAR-III's five-finger hand needs 12 dimensions; nudge's two-jaw gripper needs 7: the
//   offset X_GbG of the true hand frame G from the believed one Gb (translation dt in Gb's axes,
//   rotation vector r, so that X_WG = X_WGb * X_GbG) and the jaw-width offset dw. Tracking the
//   offset instead of the pose applies "the relative hand motion since the last iteration" of
//   §5.1.1 by construction (it is the motion of the believed pose), and the offset itself, the
//   calibration error, changes only slowly.
// - Initialization (§5.1.1): orientation and jaw width from proprioception, position from the
//   wrist marker localized in the first frame (colour segmentation, 3-D position from the depth of
//   its pixels, or from its apparent radius where there is no depth).
// - Rotation noise turns a particle about its wrist marker, not about G, so that the marker stays
//   where q1 put it while the fingertips search the orientation (the marker is 21.5 cm behind the
//   fingertips: a rotation about G by 5 deg would move it by 1.9 cm).
// - Particles are truncated to an interval around proprioception (§5.1.1): |dt_i| <=
//   max_position_offset_m per axis, |r| <= max_rotation_offset_deg, |dw| <= max_width_offset_m.
// - Cues, each in [0, 1], evaluated on sparse model points (no rendering): q1 = 1 / (1 + d / d0),
//   the thesis's 1 / d made bounded, d the 3-D distance between the particle's marker and the
//   detected one; q2 the blue pixel count inside the projected fingertip pads relative to the
//   pads' projected area at the prior estimate, q3 the blue share of the projected pad area (q2
//   alone rewards too large a projection, q3 too small a one, §5.1.1); q4 the colour-edge strength
//   along the projected outlines; q5 the agreement of the edge directions with the outline
//   normals, as the energy-weighted mean of 1 - |sin(angle)| (linear in the angle, where cos^2
//   would be flat near the optimum: 0.99 at 5 deg). Edges come from Di Zenzo's colour structure
//   tensor (summed over B, G, R), Gaussian smoothed: it holds edge strength and direction without
//   the sign ambiguity of a gradient, and catches blue-against-red edges that grey levels barely
//   show. Image values are read bilinearly, so that the rating is continuous in the pose.
// - The model points are the visible faces (grid samples) and silhouette edges (outline samples)
//   of the hand's boxes, found once per frame at the prior, with the own jaw's boxes and the palm
//   as occluders (seen from above, a finger link hides the top of its pad); the other jaw is
//   tested as an occluder per particle, because seen along the closing axis one jaw hides the
//   other and a turn by a degree uncovers it. q2 and q3 use the pads; q4, q5 and q6 also use the
//   finger links and the palm (whole_hand_edges_and_depth, nudge's addition): a turn about the
//   approach axis moves the pads, 3-5 cm from it, by only ~1.5 px per degree, while the 13 cm
//   palm shows it in its outline.
// - q6 depth agreement of the model surfaces (nudge's addition): the thesis rates each cue in
//   both stereo images, which pins down the distance to the camera; an RGB-D frame has one image,
//   and its depth takes the place of the second view. Weight 0 switches it off. Where the
//   measured depth lies well in front of a model point, something unmodelled (the grasped object)
//   hides it and the point is left out of every cue.
// - p(z | s) = exp(beta * sum_j w_j q_j) (§5.1.1, with theta = normalization); per frame
//   `annealing_layers` iterations of simulated annealing (§5.1.1: two; nudge three, because a
//   frame is cheap) with noise shrinking by `layer_noise_factor`, each layer's beta chosen so
//   that a share `survival_rate` of the particles survives resampling (Deutscher et al. 2000's
//   particle survival rate), so the w_j only set the cues' relative weights.
// - Estimate: the probability-weighted mean of the last layer's particles (§5.1.1), weighted more
//   sharply (estimate_survival_rate), then polished by a short pattern search on the same rating
//   (refine_evaluations) and averaged over frames (offset_smoothing), both nudge's additions:
//   150 particles in 7 dimensions find the rating's peak but rarely its top, and the turn about
//   the approach axis jitters from frame to frame.
// - Accuracy (bench/hand_tracker_bench.cpp, BM_HandTrackerAccuracy: 12 held-out simulated poses
//   at 0.5-0.7 m, 2 cm / 5 deg calibration error, frames 4-8 after reset()): position error median
//   1.4 mm, 90th percentile 2.0 mm, largest 2.6 mm; rotation 0.5 / 0.9 / 2.0 deg. On the tuning
//   poses, the largest errors without the pattern search were 5.4 mm / 6.7 deg, without the
//   temporal average 3.1 mm / 2.0 deg, with edges and depth on the pads only 5.0 mm / 2.0 deg, and
//   without depth (the thesis's five cues in one image) 9.5 mm / 3.8 deg.
// - Status: kNotInView when the predicted fingertips project outside the image, kLost when the
//   cues at the estimate are too weak (the filter then restarts from proprioception and the marker
//   on the next frame), kBadFrame for a frame the tracker cannot read.
// - Speed: colour classes and edges are computed once per frame in the region the particles'
//   pads project into (with a margin for the noise), each of the ~530 ratings per frame reads ~300
//   model points: 4.4 ms of CPU per frame at 640 x 480 (5.4 ms on the first frame after reset(),
//   whose marker search covers the whole interval), single-threaded, so that the collision
//   monitor's optical flow can have the second core.

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "nudge/core/camera_model.hpp"
#include "nudge/core/rgbd_frame.hpp"
#include "nudge/core/rng.hpp"

namespace nudge::collision {

/// The tracker's model of the hand: the numbers of robot::HandGeometry (the robot's CAD
/// knowledge of its hand) under the same names, defined here because perception may not include
/// the robot layer; the robot layer fills it from its HandGeometry. Frame G: origin at the grasp
/// centre between the fingertip pads, z the approach direction, y the closing axis (thumb jaw 0 at
/// -y, finger jaw 1 at +y). Lengths in metres.
struct HandModel {
  double max_width_m = 0.10;  ///< largest jaw opening
  /// Fingertip pad (blue) half-extents in G: x across the jaw, y its thickness, z along it.
  Eigen::Vector3d fingertip_half_m{0.013, 0.007, 0.014};
  double fingertip_center_z_m = 0.0;  ///< pad centre along z in G
  /// Finger link (grey) half-extents, centre along z; the link's inner face is the jaw's.
  Eigen::Vector3d finger_half_m{0.011, 0.006, 0.042};
  double finger_center_z_m = -0.054;
  Eigen::Vector3d palm_half_m{0.032, 0.065, 0.016};  ///< palm box half-extents
  double palm_center_z_m = -0.112;                   ///< palm centre along z in G
  Eigen::Vector3d marker_p_G{0.0, 0.0, -0.215};      ///< red wrist marker centre in G
  double marker_radius_m = 0.018;                    ///< red wrist marker radius
  /// Wrist cylinder between palm and marker (mask only; the simulator draws it 12 mm thick).
  double wrist_radius_m = 0.012;
  double forearm_radius_m = 0.028;  ///< forearm cylinder behind the marker (mask only)
  double forearm_length_m = 0.30;   ///< drawn length of the forearm (mask only)

  /// Centre of the thumb (jaw 0, at -y) or finger (jaw 1, at +y) fingertip pad in G.
  Eigen::Vector3d fingertipCenter(int jaw, double width_m) const {
    const double s = jaw == 0 ? -1.0 : 1.0;
    return {0.0, s * (0.5 * width_m + fingertip_half_m.y()), fingertip_center_z_m};
  }
  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// Options of HandTracker. Angles in degrees, lengths in metres, colours on the [0, 1] scale.
struct HandTrackerConfig {
  HandModel hand;  ///< the tracked hand's geometry

  // ---- particle filter (§5.1.1) --------------------------------------------------------------
  /// Particles. 150 are enough for the annealing and the polish to find the 2 cm, 5 deg offsets
  /// of the tests within 1-2 frames (100 left larger errors), at ~3 ms of ratings per frame.
  int num_particles = 150;
  /// Annealing iterations per frame (§5.1.1 performs two on each stereo pair); three let the
  /// noise shrink from search scale to the cues' resolution within one frame.
  int annealing_layers = 3;
  /// Noise standard deviation factor from one layer to the next: 0.5 halves the search radius
  /// per layer, from 4 mm / 1.5 deg to 1 mm / 0.4 deg in three layers.
  double layer_noise_factor = 0.5;
  /// Translation noise of the first layer of a frame [m, per axis]: the calibration offset moves
  /// little between frames; 4 mm lets the filter follow a drift of a few mm per frame and still
  /// search the 2 cm of the initial offset within a few frames (6 mm jittered more, 3 mm converged
  /// more slowly in the simulated poses).
  double position_sigma_m = 0.004;
  /// Rotation noise of the first layer of a frame [deg, per axis of the rotation vector], the
  /// same trade-off: 1.5 deg.
  double rotation_sigma_deg = 1.5;
  /// Jaw-width noise of the first layer of a frame [m]: joint sensors measure the opening to a few
  /// mm.
  double width_sigma_m = 0.002;
  /// Spread of the particles after reset() around proprioception (translation per axis, after the
  /// marker's position correction) [m]: the marker's depth is known to ~5 mm.
  double init_position_sigma_m = 0.01;
  /// Spread of the orientation after reset() [deg]: a calibration error of up to ~5 deg.
  double init_rotation_sigma_deg = 4.0;
  /// The interval around proprioception the particles stay in (§5.1.1 "empirically determined
  /// interval"): translation per axis [m], rotation angle [deg], jaw width [m]. 4 cm and 10 deg are
  /// twice the largest calibration error nudge simulates (2 cm, 5 deg).
  double max_position_offset_m = 0.04;
  double max_rotation_offset_deg = 10.0;
  double max_width_offset_m = 0.01;
  /// Share of the particles that survives each layer's resampling; beta is set by bisection so
  /// that the effective sample size is this share (Deutscher et al. 2000 use 0.5).
  double survival_rate = 0.5;
  /// The same for the weights of the estimate (the weighted mean of the last layer): sharper, so
  /// that the estimate is the mean of the best particles rather than of the whole cloud, which
  /// still holds the search's spread.
  double estimate_survival_rate = 0.1;
  /// Upper bound of beta: once the particles agree to better than 1 / max_beta in their rating,
  /// the noise of the ratings would decide instead of the image.
  double max_beta = 200.0;
  /// Ratings spent on polishing the estimate by a pattern search (0 = off; nudge's addition):
  /// 150 particles in 7 dimensions find the rating's peak but rarely sit on its top, a few
  /// millimetres and degrees off it. 80 ratings (~15 % of a frame's) climb 3-4 rounds of step
  /// halving.
  int refine_evaluations = 80;
  /// First step of the pattern search: translation [m] (the jaw width takes half of it) and
  /// rotation [deg]; the steps halve down to 1/20 of this. 2 deg: the rating is flat about the
  /// approach axis (a turn moves the pads, 3-5 cm from it, by ~1.5 px per degree), and with 0.5
  /// deg steps the search stopped 2-3 deg short of the peak there.
  double refine_position_step_m = 0.003;
  double refine_rotation_step_deg = 2.0;
  /// Weight of the previous offset in an exponential moving average of the tracked offset X_GbG
  /// (0 = none; nudge's addition), from the smoothing_after_frames-th consecutive tracked frame
  /// on. The offset is the calibration error and changes slowly, while a single frame's estimate
  /// jitters by ~1 deg about the approach axis; 0.5 averages over ~3 frames (on 12 simulated
  /// poses, frames 4-8: largest error 2.7 mm / 1.1 deg instead of 3.1 mm / 2.0 deg). Not applied
  /// to the first frames, so that convergence from proprioception is not slowed.
  double offset_smoothing = 0.5;
  int smoothing_after_frames = 2;  ///< consecutive tracked frames before the average starts
  std::uint64_t seed = 1;          ///< seeds the particle noise; reset() restarts the stream

  // ---- cue weights w_j of p(z|s) = exp(beta * sum_j w_j q_j) (§5.1.1) -----------------------
  /// q1 marker distance. Highest: the marker is the one cue that fixes position on its own.
  double weight_marker = 2.0;
  double weight_blue_count = 1.0;      ///< q2 blue pixels inside the projected pads
  double weight_blue_coverage = 1.0;   ///< q3 blue share of the projected pad area
  double weight_edge = 1.0;            ///< q4 colour edges along the projected outlines
  double weight_edge_direction = 1.0;  ///< q5 edge directions along the outlines
  double weight_depth = 1.0;           ///< q6 depth of the model surfaces (0 = the thesis's five)

  // ---- cue parameters ------------------------------------------------------------------------
  /// d0 of q1 = 1 / (1 + d / d0) [m]: at the marker's depth noise (~5 mm) q1 is halved.
  double marker_distance_scale_m = 0.005;
  /// The marker is searched within this distance of its predicted centre while tracking [m]
  /// (after reset(): anywhere in the interval around proprioception). Between frames the
  /// prediction errs by the change of the calibration offset, a few mm; 3 cm leaves room for a
  /// believed pose that lags the image by a frame at 0.5 m/s.
  double marker_search_radius_m = 0.03;
  /// Colour classes by the opponent chroma (a, b) = (R - (G + B) / 2, sqrt(3) / 2 (G - B)) / V,
  /// V = max(R, G, B) (segmentation/change_detector.hpp's features): a pixel is blue (red) when its
  /// saturation |(a, b)| >= min_saturation, V >= min_value, and its hue atan2(b, a) lies within
  /// hue_tolerance_deg of blue_hue_deg (red_hue_deg). The fingertip rgba (0.05, 0.2, 0.85) has
  /// hue 230 deg, saturation 0.87; the marker (0.85, 0.06, 0.05) hue 1 deg, saturation 0.93.
  double blue_hue_deg = 230.0;
  double red_hue_deg = 0.0;
  /// 30 deg accepts shading and white-balance shifts of the marker and pads (a few deg) with
  /// room, and rejects purple (275 deg) and orange (30 deg) surfaces.
  double hue_tolerance_deg = 30.0;
  /// 0.45: the lit pads and marker are above 0.8, grey and wooden surfaces below 0.4.
  double min_saturation = 0.45;
  /// 0.12: below ~30 grey levels the hue of 8-bit pixels is noise.
  double min_value = 0.12;
  /// Standard deviation of the Gaussian smoothing of the structure tensor [px]: widens an edge
  /// to ~5 px so that particles a few pixels off still feel it (the basin of q4 and q5).
  double edge_smoothing_px = 1.5;
  /// Colour-edge strength (root of the tensor's trace, on the [0, 1] intensity scale per pixel)
  /// at which q4 saturates. A blue pad against grey or wood differs by 0.3-0.5 in two channels;
  /// after the smoothing its edges reach 0.3-0.6. 0.5 keeps q4 rising towards an edge's crest
  /// (0.25 flattened it: in simulated tracking the median rotation error grew from 0.6 to 1 deg).
  double edge_saturation = 0.5;
  /// q6 tolerance [m]: a pad-surface sample scores 1 - |dz| / tolerance. 1.5 cm is ten times the
  /// depth noise at 0.6 m, yet the depth of the wrong pad face or the background scores 0.
  double depth_tolerance_m = 0.015;
  /// A model point whose pixel's measured depth lies more than this in front of it is hidden by
  /// something the model does not know (the object being grasped, §5) and is left out of every
  /// cue [m]. 2 cm: beyond depth noise and the 1.4 cm thickness of a pad, so that the hand's own
  /// surfaces do not hide each other.
  double occlusion_margin_m = 0.02;
  /// Rate edges (q4, q5) and depth (q6) on the finger links and the palm too, not only on the
  /// pads (nudge's extension): a turn about the approach axis moves the pads, 3-5 cm from it, by
  /// only 1.5 px per degree at 0.5 m, while it turns the 13 cm long palm visibly and changes the
  /// depth along it.
  bool whole_hand_edges_and_depth = true;
  /// Samples along the silhouette of each projected box (q4, q5): 24 points, one per ~3 px of a
  /// pad's outline at 0.6 m.
  int outline_samples = 24;
  /// Samples per side of each visible box face (q2, q3, q6): 4 x 4 per face, up to 48 per box.
  int face_samples = 4;
  /// Marker blobs are accepted with an area in [min, max] times the projected disc's area: the
  /// shaded side and the highlight fall out of the colour class (down to ~0.4), a merge with a red
  /// object grows it.
  double marker_min_area_ratio = 0.25;
  double marker_max_area_ratio = 2.0;

  // ---- result --------------------------------------------------------------------------------
  /// Dilation of the projected hand model in the mask [px]: covers the model's simplifications
  /// (a sphere drawn as a disc, the forearm's 1 cm gap) and the estimate's few millimetres.
  int mask_dilation_px = 6;
  /// The estimate is kLost below this confidence (the weighted mean of its cues, in [0, 1]).
  /// A tracked hand rates 0.6-0.9; a black frame or a hand hidden by an object rates below 0.2.
  double min_confidence = 0.35;
  /// kNotInView when less than this share of the predicted pads' corners lies in the image.
  double min_visible_fraction = 0.25;

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// What the tracker made of one frame.
enum class HandTrackStatus {
  kTracked,    ///< the estimate is based on this frame
  kNotInView,  ///< the predicted hand projects outside the image (estimate = prediction)
  kLost,       ///< the cues at the estimate are too weak; the filter restarts on the next frame
  kBadFrame,   ///< the frame is unusable (see message); the state is unchanged
};
const char* toString(HandTrackStatus status);

/// Cue values q1..q6 at an estimate, each in [0, 1] (§5.1.1; q6 is nudge's depth cue).
struct HandCues {
  double marker = 0;          ///< q1 = 1 / (1 + d / d0); 0 without a detected marker
  double blue_count = 0;      ///< q2
  double blue_coverage = 0;   ///< q3
  double edge = 0;            ///< q4
  double edge_direction = 0;  ///< q5
  double depth = 0;           ///< q6; 0 without depth
};

/// Outcome of HandTracker::update().
struct HandTrackResult {
  HandTrackStatus status = HandTrackStatus::kBadFrame;
  /// Estimated true hand pose (kTracked), else the prediction: the believed pose with the last
  /// tracked offset.
  Eigen::Isometry3d X_WG = Eigen::Isometry3d::Identity();
  /// The estimated offset of the true from the believed hand frame: X_WG = X_WGb * X_GbG. The
  /// robot's calibration correction (the simulator's E^-1).
  Eigen::Isometry3d X_GbG = Eigen::Isometry3d::Identity();
  double width_m = 0;  ///< estimated jaw opening
  /// Fingertip pad centres in W and their pixels: [0] thumb jaw (at -y of G), [1] finger jaw.
  std::array<Eigen::Vector3d, 2> fingertip_W{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  std::array<Eigen::Vector2d, 2> fingertip_px{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
  std::array<bool, 2> fingertip_in_image{false, false};  ///< pad centre projects into the image
  /// CV_8UC1 of the frame's size, 255 where the projected hand, wrist and forearm (at X_WG,
  /// dilated by mask_dilation_px) cover the image; empty for kBadFrame.
  cv::Mat hand_mask;
  double confidence = 0;  ///< weighted mean of the cues at the estimate, in [0, 1]
  HandCues cues;          ///< the cues at this frame's estimate (before offset_smoothing)
  bool marker_detected = false;
  Eigen::Vector2d marker_px = Eigen::Vector2d::Zero();  ///< detected marker centre [px]
  Eigen::Vector3d marker_W = Eigen::Vector3d::Zero();   ///< detected marker centre in W
  /// Weighted standard deviation of the particles' G origin [m] and rotation [deg].
  double position_spread_m = 0;
  double rotation_spread_deg = 0;
  int frames_tracked = 0;  ///< consecutive kTracked frames since the last (re)start
  std::string message;     ///< one-line summary or the reason of the status
};

/// The annealed particle filter of §5.1.1, stateful across frames. Not thread-safe.
class HandTracker {
 public:
  /// Throws nudge::Error if `config` is invalid.
  explicit HandTracker(const HandTrackerConfig& config = {});

  /// Starts tracking from proprioception: the particles are spread around the believed pose and
  /// the next update() corrects their position with the detected wrist marker. Restarts the
  /// random stream (same frames, same results). Throws nudge::Error on a negative or non-finite
  /// width.
  void reset(const Eigen::Isometry3d& X_WG_believed, double width_m);

  /// Rates the particles on `frame` and returns the estimate. `X_WG_believed` and `width_m` are
  /// proprioception at the frame's time. Calls reset() itself on the first frame and after kLost.
  /// Never throws for a bad frame (kBadFrame, with the reason in the message); throws
  /// nudge::Error for a non-finite believed pose or width.
  HandTrackResult update(const RgbdFrame& frame, const Eigen::Isometry3d& X_WG_believed,
                         double width_m);

  bool initialized() const { return initialized_; }            ///< reset() happened
  const HandTrackerConfig& config() const { return config_; }  ///< the options in use

 private:
  /// One particle: offset X_GbG of the true from the believed hand frame, jaw-width offset.
  struct Particle {
    Eigen::Vector3d dt_Gb = Eigen::Vector3d::Zero();  ///< translation in the believed G's axes [m]
    Eigen::Vector3d r = Eigen::Vector3d::Zero();      ///< rotation vector of R_GbG [rad]
    double dw = 0;                                    ///< jaw-width offset [m]
  };
  /// Moves p by translation noise nu [m], rotation noise omega [rad] about its wrist marker and
  /// width noise dw, truncated to the interval around proprioception.
  void perturb(Particle& p, const Eigen::Vector3d& nu, const Eigen::Vector3d& omega,
               double dw) const;

  HandTrackerConfig config_;
  Rng rng_;
  bool initialized_ = false;
  bool needs_marker_correction_ = false;
  int frames_tracked_ = 0;
  std::vector<Particle> particles_;
  Particle mean_;  ///< the last estimate's offset (the prediction of the next frame)
  // Per-frame images of the region of interest, kept to reuse their buffers.
  cv::Mat classes_, gx_, gy_, tensor_;
};

/// The rating function of §5.1.1 on its own: the cues q1..q6 of the hand configuration X_WG with
/// jaw opening `width_m` in `frame` (the marker searched within 10 cm of its place at X_WG; q2's
/// reference area is the configuration's own pad area, so q2 <= q3 here). For tests and
/// diagnostics: it classifies the whole image, ~10 ms. Throws nudge::Error on an unusable frame.
HandCues rateHandConfiguration(const HandTrackerConfig& config, const RgbdFrame& frame,
                               const Eigen::Isometry3d& X_WG, double width_m);

/// The image region of the hand model (pads, finger links, palm, wrist, marker, forearm) at pose
/// X_CG (hand in the camera frame) with jaw opening `width_m`: CV_8UC1 of the camera's size, 255
/// inside, dilated by `dilation_px` (>= 0). Each part is drawn as the convex hull of its projected
/// corners (boxes) or rim points (cylinders), the marker as a disc; points closer than 2 cm to the
/// camera plane are left out. Throws nudge::Error on an invalid camera.
cv::Mat drawHandMask(const HandModel& hand, const CameraModel& camera,
                     const Eigen::Isometry3d& X_CG, double width_m, int dilation_px);

}  // namespace nudge::collision
