#pragma once
// Visual collision detection (thesis §5.1.3) fused with the wrist force/torque sensor, and
// collision localization (§5.2.1): did the approaching hand push the object, and which jaw did it?
//
// The thesis's test: cluster the optical flow of the whole image (X-means); for each cluster c_i
// count its vectors n_i in the whole image and a_i in a square window "in front of the hand" (the
// hand position moved along its current motion, about the object's size), ignoring hand and arm
// pixels; a cluster with a_i / n_i > 0.5 is "a unique motion caused by an object that is being
// moved by the robot hand". The jaw whose fingertip is nearest to that motion caused it (§5.2.1).
//
// The head cameras move during the approach, so the whole image flows (§5.1.3: "nonzero optical
// flow throughout the whole image ... not equal throughout the image but depends on the distance
// to the camera"). What nudge adds so that ego-motion does not fire:
// - Image-only ego-motion model (EgoMotionModel::kQuadratic): an 8-parameter quadratic field
//   u' = a0 + a1 x + a2 y + a6 x^2 + a7 x y,  v' = a3 + a4 x + a5 y + a6 x y + a7 y^2
//   (the instantaneous flow of a camera rotating in any direction, or moving relative to a plane:
//   Adiv 1985, Bergen et al. 1992), fitted robustly (least squares, then Tukey-biweight IRLS) to
//   all usable flow vectors. The dominant motion of the image is the ego-motion; pan, tilt,
//   roll and zoom-like flow (approach along the line of sight) are explained by it.
// - Clustering runs on the flow relative to that model, in units of its robust residual spread
//   sigma_r, plus the image position (in units of position_unit_px): features
//   (u / p, v / p, (flow - ego)_x / sigma_r, (flow - ego)_y / sigma_r). The background is then
//   one tight group at zero relative motion (possibly split into spatial parts, which do not
//   move relative to the ego-motion), and a moved object stands apart by its relative flow.
// - Only clusters whose mean relative motion is distinct from the ego-motion, by at least
//   motion_threshold = max(min_relative_motion_px, min_relative_motion_sigma * sigma_r), count;
//   distinct clusters whose motions agree within the same threshold form one motion
//   (FlowMotion: X-means cuts a small object into pieces). A motion is a collision if
//   a_i / n_i > min_window_fraction (0.5, §5.1.3) and it has at least min_cluster_vectors
//   vectors in the window. So a part of the background that happens to lie inside the window,
//   with the flow of the ego-motion, never fires — the case the thesis leaves to chance
//   ("individual motion in the background ... can theoretically cause false collision
//   detections").
// - Ego-motion from the head's kinematics (EgoMotionModel::kKinematic, default): a robot knows
//   where its head camera is in every frame (RgbdFrame::X_WC, from the joint encoders) and
//   sees the depth, so the ego-motion flow of each vector is predicted, not fitted: the pixel
//   p of the previous frame with depth d goes to project(X_C1C0 * backproject(p, d)), C0 and
//   C1 the previous and current camera. That is exact for any head motion and any scene
//   depth (the quadratic field is exact only for rotation or a planar scene: a head turning
//   about its neck also translates the camera, and a near object then moves against the table
//   by parallax), and it does not follow the moved object, whatever share of the textured
//   vectors it holds. What the pose gets wrong (encoder calibration, a pose read a few ms off
//   the exposure) is taken up by a robust image shift (EgoCorrection::kTranslation, fitted
//   from zero by Tukey IRLS), and sigma_r and the correction are measured outside the window
//   (EgoFitRegion::kOutsideWindow), where the hand pushes nothing. The distinctness threshold
//   also grows with the predicted flow (min_relative_motion_ego_fraction). A frame without
//   poses or depth falls back to kQuadratic (CollisionResult::ego_motion_used). Measured in
//   nudge eval collision (robot/collision_monitor.hpp and the README): better detection on
//   both seed sets (most at 5 and 10 mm and 45-70 deg), false positives unchanged.
// - EgoMotionModel::kDominantCluster is the thesis's reading: no model; the largest cluster (the
//   one "covering most of the image") is the ego-motion and distinctness is measured against its
//   mean flow. Right for a static or translating camera; under rotation or zoom of the view the
//   flow varies across the image, the spread sigma_r about the median flow grows with it, and
//   so does the threshold: the test goes blind (tests: 3 px pushes found under translation,
//   missed under a 0.4 deg roll with 1.5 % zoom, threshold 0.75 px vs > 3 px).
// - Hand and arm pixels (the ignore mask, from the hand tracker) are dilated by
//   mask_dilation_px so that the flow bleeding over the hand's outline is ignored too; pixels
//   where the flow has no texture to rest on (FlowResult::valid) can be ignored as well.
// - Hand-coupled motion. The false positives of nudge eval collision (0.44 of the approaches
//   with seed 1, 0.625 with seeds 100-111) were, dumped frame by frame, the hand's *shadow* on
//   the table and on the objects: it lies beside the hand, outside its mask, in the window, and
//   moves with the hand (mean relative flow within ~0.3 px of the hand's own). The thesis's
//   remark that the object "will move in a similar way as the hand" rules out dropping what
//   moves like the hand in the same frame (a pushed object does), so the test is temporal: a
//   collision is the onset of motion of something that did not move with the hand before.
//   Each check marks its window vectors that move with the hand (relative flow >= 3 sigma_r and
//   nearer to the hand's own relative flow, measured inside the hand mask, than to rest), as
//   offsets from the hand point (the shadow keeps its place relative to the hand); a motion
//   whose window vectors lie mostly near marks of >= 2 of the previous checks (the monitor
//   keeps 8) is hand_coupled and never a collision. In the first checks of a move (the speed
//   ramp, before the memory has seen the shadow) the current marks count instead. The test runs
//   only while the hand moves (>= 0.3 px against the ego-motion), so a displacement beside a
//   resting hand (§6.3.1) is never suppressed, and only with a history
//   (CollisionInput::hand_moving_checks >= 0), so a single stateless call behaves as before.
//   Measured: 27 vision detections in 3 approaches of scene 102 without it, 0 with
//   (collision_monitor_test); nudge eval collision, see robot/collision_monitor.hpp.
//   Tried and not kept: comparing a motion's flow with the previous flow at the same pixels
//   (one frame is too noisy at shadow edges: 12 of 80 shadow frames remained in seeds 100-103);
//   keeping only the normal flow on edges against the along-edge errors of fast head motion
//   (the rest of the false positives, at the head's reversal): it split moving objects into
//   normal-flow directions and cost 0.17 of the 5 and 10 mm detections and 0.33 at 90 deg.
// - Photometric confirmation (CollisionConfig::min_photometric_support). Optical flow returns a
//   vector everywhere, and some are wrong: slid along an edge (the aperture problem), pulled
//   by sensor noise on weak texture, or off where the head turns fast. A motion that passes
//   the window tests fires only when its flow explains the change between the two images
//   (CollisionInput::image0/image1) better than the ego-motion does: over 5 x 5-px patches at
//   its window vectors, 1 - E_flow / E_ego >= 0.6, E the summed squared grey-level difference
//   between the previous image and the current one sampled at p + flow or p + ego-motion. A
//   pushed object carries its texture and outline along (supports 0.7-1), a vector slid along
//   an edge explains nothing more (~0, test PhotometricSupportOfAnApertureError). It does not
//   tell a shadow from an object (a moving shadow edge is real image motion); the hand-coupled
//   test is for those, and now marks what moves in any direction while the hand moves (the
//   shadow of an arm falls across the table in its own direction).
// - Motion along the line of sight (CollisionConfig::depth_motion, depth_motion.hpp): when the
//   flow finds no collision, the two depth images are compared in the window, the previous one
//   moved by the head's motion; a push straight away from or towards the camera changes the
//   object's depth by its full length while it hardly moves in the image. The same depth
//   images veto a flow motion that the geometry does not follow (CollisionConfig::depth_veto).
// The vision decision is OR-ed with the wrist force (§5: tactile/force sensing is what vision
// complements): CollisionResult::source says which fired.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <limits>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <vector>

#include "nudge/collision/depth_motion.hpp"
#include "nudge/collision/xmeans.hpp"
#include "nudge/core/camera_model.hpp"

namespace nudge::collision {

/// How the motion of the image as a whole (the camera's ego-motion) is estimated.
enum class EgoMotionModel {
  kQuadratic,        ///< robust 8-parameter quadratic flow field (rotation, zoom, planar scene)
  kDominantCluster,  ///< the thesis's reading: the mean flow of the largest cluster
  /// Predicted per vector from the head's kinematics and the depth image (CollisionInput::
  /// X_C1C0, depth_m, camera): the flow of a static point at that depth, plus a robust
  /// low-order correction (CollisionConfig::kinematic_correction) of the prediction's error.
  /// Falls back to kQuadratic on a frame without the poses or the depth.
  kKinematic,
};

/// The image-based correction fitted (robustly) to the flow left over by the kinematic
/// prediction: what the head's encoders, its calibration and the frame timing get wrong.
enum class EgoCorrection {
  kNone,         ///< the prediction alone
  kTranslation,  ///< a constant image shift (a0, a3): a small pan/tilt error, a timing offset
  kAffine,       ///< a0..a5: also a small roll and zoom error
};

/// Which flow vectors the ego-motion model (its fit and the residual spread sigma_r) is
/// estimated from.
enum class EgoFitRegion {
  kAll,            ///< every usable vector
  kOutsideWindow,  ///< the vectors outside the window in front of the hand, when there are at
                   ///< least min_vectors of them (otherwise all)
};

/// X-means options for flow features: the generic defaults without D^2 restarts and lookahead
/// (split_restarts = 0, lookahead_rounds = 0). On the tests' synthetic scenes they found no
/// object that the principal-axis and farthest-point starts missed (the same detections in 360
/// trials with a moving patch, no false one in 96 of pure ego-motion), at three times the cost
/// (~25 ms instead of ~8 ms per frame, measured on a loaded 2-core machine).
XMeansConfig flowXMeansConfig();

/// Options of detectCollision(). Image quantities in pixels of the flow field.
struct CollisionConfig {
  /// Flow vectors are sampled on a grid with this spacing [px] over the whole image. 8 gives
  /// 80 x 60 = 4800 vectors at 640x480: a 5 cm object at 60 cm (48 px) holds ~36 of them, and
  /// X-means on 4800 points takes a few ms (bench/collision_bench.cpp).
  int grid_stride_px = 8;
  /// A vector whose measured flow, or kinematic ego-motion prediction (EgoMotionModel::
  /// kKinematic; the fitted models are not known yet when the vectors are sampled), ends
  /// outside the image or within this distance of its border [px] is not used: its point left
  /// the view (a head turn carries the rows at the image's edge 20-25 px out of it in one
  /// frame) and the flow there matched it with whatever is left. Two of the false detections
  /// left in nudge eval collision's head turns (seeds 9 and 14) were such vectors, a "motion"
  /// of 13 px at the bottom edge. 2: the first grid row and column (at stride / 2 = 4) stay in.
  int border_margin_px = 2;
  /// The aperture problem: along an edge the flow is not measured, only guessed (a rendered
  /// edge's stair-steps crawl along it when the image moves by a fraction of a pixel). Each
  /// vector's structure tensor over the (2 r + 1)^2 patch of the previous image (r =
  /// aperture_window_radius_px), scaled so that its strong direction weighs 1, is averaged
  /// over a motion's vectors; the motion's mean relative flow keeps its component along each
  /// eigendirection of that mean by min(1, eigenvalue / aperture_min_ratio). A motion seen
  /// only on edges along it (eigenvalue ~0 there) keeps nothing; a ball's outline, with edges
  /// all round, or a textured face keeps all. What is kept must pass the threshold the
  /// motion's clusters passed (FlowMotion::aperture_limited). Weighting each vector instead
  /// (before clustering, or its mean) lost 2-mm pushes of a ball and a can. Measured (seeds
  /// 1-25, on top of the border and depth-confirmation tests and the flow's ego-motion start):
  /// false positives YCB 0.08 -> 0.02, procedural 0.00 -> 0.00, every detection figure and the
  /// light pushes caught unchanged. The false detections of nudge eval collision's head turns on YCB
  /// objects included a table's far edge and a pitcher's rim "moving" 2-3 px along themselves.
  /// Needs image0; 0 = off.
  double aperture_min_ratio = 0.25;
  int aperture_window_radius_px = 3;
  /// The hand/arm ignore mask is dilated by this radius [px]: the flow of the hand bleeds over
  /// its outline by about half a DIS patch (8 px) or Farneback window, and the tracked outline
  /// is off by a few pixels. 6 covers both without hiding an object the fingertips touch.
  int mask_dilation_px = 6;
  /// Fewest usable vectors (outside the ignore mask, valid, finite) for a vision decision: 64,
  /// eight per parameter of the ego-motion model; below it the frame is reported as
  /// kTooFewVectors (black or textureless frame, hand filling the view).
  int min_vectors = 64;
  /// When no usable vector is longer than this [px], nothing moved: kNoMotion. 0.05 px is below
  /// any flow method's noise on a real image, so only an exactly static (or black) input hits it.
  double static_flow_px = 0.05;

  /// Ego-motion estimate (see the header comment). kKinematic: the head's poses and the depth,
  /// with kQuadratic on frames that lack them.
  EgoMotionModel ego_motion = EgoMotionModel::kKinematic;
  /// With kKinematic: the correction fitted to the flow relative to the kinematic prediction.
  /// kTranslation: in the simulator the poses are exact and the fitted shift stays below
  /// ~0.05 px; on a robot it absorbs a pan/tilt offset of the encoders (0.1 deg = 1 px, test
  /// CorrectionAbsorbsAPoseError) without the freedom to follow a moved object that a
  /// quadratic field has.
  EgoCorrection kinematic_correction = EgoCorrection::kTranslation;
  /// Vectors the ego-motion model is fitted to and sigma_r measured on (kQuadratic and
  /// kKinematic). kAll is the original fit: when a moved object holds most of the textured
  /// vectors, the fit and sigma_r follow it (eval seeds 3, 4: sigma_r 0.8 / 1.8 / 4.2 px at
  /// 2 / 5 / 10 mm). Outside the window, sigma_r of those trials stays at the 0.15 px floor.
  EgoFitRegion ego_fit_region = EgoFitRegion::kOutsideWindow;
  /// Tukey-biweight reweighting rounds after the initial least-squares fit. 6: the weights settle
  /// within 3-4 rounds when the object covers less than ~30 % of the vectors.
  int ego_irls_iterations = 6;
  /// Floor of the residual spread sigma_r [px] (flow units of the clustering and the base of the
  /// distinctness test): a synthetic, noise-free flow would otherwise give sigma_r ~ 0 and make
  /// every rounding difference "distinct". 0.15 px is about the accuracy of DIS on good texture.
  double flow_noise_floor_px = 0.15;
  /// Image distance that counts as one feature unit in the clustering [px], against sigma_r for
  /// the flow. Under X-means' spherical model the background, spread evenly over the image, is
  /// cut into spatial parts until their spatial spread is about that of the flow noise: at 64 px
  /// into ~10 parts of ~200 px. That locality is what lets a small object split off: in its part
  /// it is a large share, and the noise tail of the rest of the image, which would join it
  /// (flow-only clustering) and push a_i / n_i below 0.5, stays in the other parts. Measured on
  /// synthetic fields (tests' scene, sigma 0.2 px, 24 trials each): 1.5 px relative motion of a
  /// 30x30 px patch found 24/24 at 64 px and at 256 px, 1.0 px on a 60x44 patch 15/24 at 64 px
  /// and 0/24 at 256 px; 32 px over-splits (k = k_max) and finds 12/24 at 1.5 px.
  double position_unit_px = 64.0;

  /// The window centre is the hand point moved along the hand's image motion by this fraction of
  /// the window side (§5.1.3 "adding a translation into the direction into which the hand is
  /// currently moving"). 0.5: the window spans from the hand point one object size ahead,
  /// where the object the fingertips run into lies.
  double window_ahead_fraction = 0.5;
  /// Below this length [px] the hand motion has no image direction (motion along the line of
  /// sight) and the window is centred on the hand point. 1 px: shorter look-ahead projections
  /// are dominated by the tracker's jitter.
  double min_direction_px = 1.0;

  /// A cluster is a collision when more than this fraction of its vectors lie in the window
  /// (§5.1.3: a_i / n_i > 0.5, "most of the pixels of the cluster occur inside that small area").
  double min_window_fraction = 0.5;
  /// The n_i of the a_i / n_i test counts the motion's vectors in the whole image (0, §5.1.3) or
  /// only inside a square of this many window sides about the window's centre (>= 1). The
  /// window is sized for a 12 cm object (robot::CollisionMonitorConfig::object_extent_m); with
  /// the kinematic ego-motion most misses left in nudge eval collision are a box or bowl
  /// beside the hand that moves as a whole, distinct, but with 20-45 % of its vectors in the
  /// window (seeds 3, 8, 15, 20). Measured with 2 (seed 1, 25 trials): 2/5/10 mm 0.88 ->
  /// 0.92/0.96/0.92, but false positives 0.18 -> 0.24 (shadow and edge clusters that reach
  /// beyond the window now pass); seeds 200-209: detection unchanged, false positives 0.05 ->
  /// 0.10. So 0, the thesis's test, stays the default.
  double fraction_region_factor = 0.0;
  /// ... and at least this many of its vectors lie in the window: 6 vectors at stride 8 are an
  /// area of ~20x20 px, a 2 cm object part at 60 cm; fewer are flow outliers, not an object.
  int min_cluster_vectors = 6;
  /// ... and its mean flow relative to the ego-motion is at least this long [px]. 0.75 px is
  /// well below the 2 px that the thesis's smallest detected push (2 mm, §6.3.1) makes at 60 cm
  /// (fx 579 px), and well above the mean of a noise cluster at DIS's accuracy.
  double min_relative_motion_px = 0.75;
  /// ... and at least this many residual spreads sigma_r: clusters cut out of pure noise have
  /// means of up to ~1.5 sigma_r (2-means splits a Gaussian at +-0.8 sigma, its tails further);
  /// 3 keeps them out when the flow is noisier than min_relative_motion_px suggests.
  double min_relative_motion_sigma = 3.0;
  /// ... and, with the kinematic ego-motion, at least this fraction of the cluster's mean
  /// predicted flow: the prediction is only as good as the pose, and a pose read a few ms off
  /// the exposure misses by that share of the head's image motion (5 ms at 30 frames/s: 0.15),
  /// while the flow method's own error grows with the displacement it measures. In the
  /// simulator the head's fast turns (1.5-2 deg, 15-20 px per frame) also make shadow-map
  /// edges shimmer by 1-3.5 px: 9 of 13 false detections dumped from approaches (seeds 2-24)
  /// were such frames. With a resting head (the displacements and pushes of nudge eval
  /// collision) the prediction is 0 and this changes nothing. Measured (seed 1, 25 trials):
  /// false positives 0.22 with 0, 0.18 with 0.15; seeds 200-209 0.05 with both. Not raised
  /// further: some shimmer reaches 3.5 px at 20 px of head flow, and a push seen during a fast
  /// head turn must still be found.
  double min_relative_motion_ego_fraction = 0.15;

  /// Photometric confirmation (header comment): a motion that passes the tests above fires only
  /// when its flow explains the change of the image: over (2 r + 1)^2-px patches at its window
  /// vectors, the squared grey-level difference between the previous image and the current one
  /// sampled at p + flow must be smaller than with the current one sampled at p + ego-motion by
  /// at least this share, 1 - E_flow / E_ego (FlowMotion::photometric_support). A pushed object
  /// carries its texture and outline along the flow; a flow error (a vector slid along an edge
  /// by the aperture problem, noise on weak texture) explains nothing the ego-motion does not.
  /// Needs CollisionInput::image0/image1; without them, or with 0, the test is off.
  /// 0.6, measured in nudge eval collision (DIS, object-sized window): true detections at 2, 5
  /// and 10 mm and 0-70 deg have supports of 0.7-1 (all but two of ~300, at 0.19 and 0.40), the
  /// 90 deg ones 0.36-1 (the image expands by a fraction of a pixel), false detections of the
  /// approaches 0.3-0.94 (the higher ones real image motion: shadows, the fast head's flow
  /// errors at edges). False positives with / without it: procedural seeds 1-25 0.10 / 0.16,
  /// YCB seeds 1-25 0.16 / 0.22 (both "without" at coupled_mark_sigma 3.0), seeds 200-209
  /// (held out) 0.00 / 0.05; the cost: 90 deg 0.80 / 0.80, 0.68 / 0.72, 0.80 / 0.90, every
  /// other figure unchanged.
  double min_photometric_support = 0.6;
  /// Geometric confirmation (needs both depth images and the poses, as depth_motion): over the
  /// same patches, the current depth sampled where the flow puts each pixel and where the
  /// ego-motion puts it is compared with the depth the pixel's point has after the head's
  /// motion (errors capped at 2 cm). A moved object carries its depth, outline included, along
  /// the flow; a shadow or a flow error over still geometry does not. A motion is vetoed when at
  /// least depth_veto_min_pixels pixels fit the ego-motion better by depth_veto_margin_m and
  /// they are depth_veto_ratio times those that fit the flow better (smooth surfaces, where
  /// both fit, count for neither).
  /// Measured in nudge eval collision: false positives 0.10 -> 0.06 (procedural seeds 1-25),
  /// 0.16 -> 0.14 (YCB), every detection figure unchanged.
  bool depth_veto = true;
  double depth_veto_margin_m = 0.004;
  int depth_veto_min_pixels = 10;
  double depth_veto_ratio = 2.0;
  /// The other half of the geometric test (with depth_veto on): a motion whose patches had at
  /// least depth_confirm_min_checked pixels of valid depth in both frames fires only when at
  /// least depth_confirm_min_pixels of them fit the flow better (by depth_veto_margin_m). A
  /// pushed object moves its outline, and a 2-mm move shifts a depth edge by 2-3 px at 0.4-0.7 m;
  /// the false detections left by the tests above, during head turns, were flow on still
  /// surfaces (highlights and shading sliding over a glossy pitcher, flow slid along an
  /// outline) whose depth supports no motion: 0-2 such pixels. Patches without valid depth
  /// (a dark or shiny object a real sensor does not see) are not held to it. 0 = off.
  /// Measured in nudge eval collision (seeds 1-25, added alone): false positives YCB 0.14 ->
  /// 0.08, procedural 0.06 -> 0.06 (two approaches fired on a later frame instead), every
  /// detection figure unchanged.
  int depth_confirm_min_pixels = 3;
  int depth_confirm_min_checked = 25;
  /// Patch radius r of the photometric confirmation [px]: 2 = 5 x 5 px, so the patches of the
  /// grid vectors (stride 8) do not overlap.
  int photometric_patch_radius_px = 2;

  /// Hand-coupled motion (header comment): the hand's own relative flow is the component-wise
  /// median over the flow vectors inside the (undilated) ignore mask; fewer than this many
  /// usable vectors there and it is unknown (NaN), which turns the test off. 8: the median of 8
  /// vectors of DIS's ~0.15 px noise is good to ~0.07 px, well below the 0.3 px below.
  int min_hand_vectors = 8;
  /// The hand-coupled test (and the marking of places that move with the hand) runs only while
  /// the hand moves at least this much against the ego-motion [px]: what moves with the hand
  /// is at rest when the hand is (the displacements of §6.3.1 beside a resting hand are never
  /// suppressed). 0.3 px is twice flow_noise_floor_px; the 0.15 s speed ramp of a move raises
  /// the hand's image motion by ~0.35 px per frame, so the marks start a frame before a shadow
  /// reaches min_relative_motion_px.
  double coupled_min_hand_motion_px = 0.3;
  /// ... and at least this many residual spreads sigma_r: the hand's relative flow is only as
  /// good as the ego-motion fit. 2: seed 200 of nudge eval collision, a 5 mm displacement at
  /// 45 deg beside the resting hand disturbed the fit (sigma_r 0.53 px) and gave the hand a
  /// relative flow of 0.42 px, which, counted as motion, suppressed the detection.
  double coupled_min_hand_motion_sigma = 2.0;
  /// A window vector is marked as moving with the hand while the hand moves when its relative
  /// flow r is at least this many sigma_r long (and see coupled_mark_any_direction). 3.3: a
  /// vector at rest passes by noise with a probability of exp(-3.3^2 / 2) = 0.4 % (the Rayleigh
  /// tail), as 3 sigma with the half-plane test below did (0.5 %); more noise marks would
  /// suppress the onset of a push (test OnsetOfMotionBesideMovingHandFires).
  double coupled_mark_sigma = 3.3;
  /// ... in any direction (true): a shadow of the hand or arm that falls across
  /// a surface moves in the image along its own direction, the hand's motion cast along the
  /// light onto that surface, and for a long shadow edge only its normal component is measured
  /// (an arm's shadow on the table moved 1 px downwards while the hand moved 1.5 px to the
  /// left, nudge eval collision, YCB seed 13). False: only vectors nearer to the hand's
  /// relative flow h than to rest (r . h > |h|^2 / 2) are marked.
  bool coupled_mark_any_direction = true;
  /// A window vector lies where things moved with the hand when marks of at least
  /// coupled_min_checks previous checks (CollisionInput::hand_coupled_history, relative to the
  /// hand point) lie within coupled_radius_px of it. 8 px = the grid stride: a mark covers its
  /// own grid point and its four neighbours, the ~1 px jitter of the tracked hand point
  /// included.
  double coupled_radius_px = 8.0;
  /// 2: the hand's shadow is marked in nearly every check of a move, an object that the hand
  /// has just begun to push in one (measured on a light push, seed 103: 15 of the object's
  /// vectors were marked on the frame before its motion formed a cluster of >= 6 window vectors;
  /// with 1 that push was missed).
  int coupled_min_checks = 2;
  /// During the first coupled_warmup_checks checks of a hand motion (CollisionInput::
  /// hand_moving_checks below it) the memory has not seen the shadow yet; then this check's own
  /// marks count, and one check suffices: whatever moves with the hand at the start of a move
  /// is taken to move with it (a grasp approach starts from a pregrasp pose clear of the
  /// object, §5). 5: the 0.15 s speed ramp of a move is 4.5 frames at 30 frames/s, in which a
  /// shadow grows from rest to the hand's speed.
  int coupled_warmup_checks = 5;
  /// A motion is hand-coupled when at least this fraction of its window vectors lie where
  /// things moved with the hand. 0.5: most of it.
  double coupled_fraction = 0.5;

  /// The wrist force/torque sensor reports a collision when the tared force exceeds this [N].
  /// 4 N as the push descent's limit (robot/push_executor.hpp): above the < 1 N inertial force
  /// of the arm's move ramps and below what tips a light object over.
  double ft_threshold_n = 4.0;

  /// Motion along the line of sight from the two depth images (depth_motion.hpp), tested when
  /// the flow found no collision; needs CollisionInput::depth_m, depth1_m and X_C1C0.
  DepthMotionConfig depth_motion;

  /// X-means options for the flow features (§5.1.3), flowXMeansConfig() by default.
  /// min_vectors must be >= xmeans.k_min.
  XMeansConfig xmeans = flowXMeansConfig();

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// What one frame of the collision check sees (§5.1): the flow since the last check and what
/// hand tracking and proprioception say about the hand. All image positions in pixels of `flow`.
struct CollisionInput {
  /// Dense optical flow, CV_32FC2 (FlowResult::flow).
  cv::Mat flow;
  /// Hand and arm pixels to ignore (§5.1.3), CV_8UC1 of the flow's size, non-zero = ignore;
  /// empty = none.
  cv::Mat ignore_mask;
  /// Pixels where the flow is meaningful (FlowResult::valid), CV_8UC1 of the flow's size,
  /// non-zero = usable; empty = all.
  cv::Mat valid_mask;
  /// The hand position in the image (projection of the tracked or believed hand pose) [px].
  Eigen::Vector2d hand_px = Eigen::Vector2d::Zero();
  /// The hand's current image-space motion: the projected displacement of a point ahead of the
  /// hand along its approach (e.g. project(p_hand + extent * approach) - project(p_hand)) [px].
  /// Only the direction is used; shorter than CollisionConfig::min_direction_px (motion along
  /// the line of sight) centres the window on the hand.
  Eigen::Vector2d hand_motion_px = Eigen::Vector2d::Zero();
  /// Side of the square window in front of the hand [px], about the object's image size
  /// (collisionWindowSidePx()).
  double window_side_px = 0.0;
  /// Fingertip positions of the two jaws in the image [px]: 0 = thumb jaw, 1 = finger jaw
  /// (robot::HandGeometry). A non-finite entry means "not visible": that jaw is not considered.
  std::array<Eigen::Vector2d, 2> jaw_tips_px{
      Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN()),
      Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN())};
  /// Magnitude of the tared wrist force [N]; nullopt when the robot has no F/T sensor.
  std::optional<double> wrist_force_n;

  /// For EgoMotionModel::kKinematic: the depth of the flow's first (previous) frame [m],
  /// CV_32FC1 of the flow's size, 0 or non-finite = invalid (those vectors take the median
  /// depth of the frame); empty = none.
  cv::Mat depth_m;
  /// The current frame's depth [m] (CV_32FC1), for CollisionConfig::depth_motion; empty = none.
  cv::Mat depth1_m;
  /// ... the intrinsics of both frames (width and height those of the flow) ...
  CameraModel camera;
  /// ... and the pose of the previous frame's camera C0 in the current one's C1, X_C1W * X_WC0
  /// (maps points from C0 to C1), from the frames' camera poses (the head's kinematics, never
  /// the simulator's truth); nullopt = unknown.
  std::optional<Eigen::Isometry3d> X_C1C0;

  /// The two images the flow was computed between (previous, current), CV_8UC1 grey or CV_8UC3
  /// BGR of the flow's size, for the photometric confirmation; empty = not available (the test
  /// is then skipped; images of another size or type are kInvalidInput).
  cv::Mat image0, image1;

  /// Places relative to hand_px [px] where the flow moved with the hand, one list per previous
  /// check of this camera stream (their CollisionResult::hand_coupled_offsets_px, e.g. of the
  /// last 8 checks, robot::CollisionMonitorConfig::coupled_memory_checks); empty = none.
  std::vector<std::vector<Eigen::Vector2d>> hand_coupled_history;
  /// How many of the immediately preceding checks saw the hand move (CollisionResult::
  /// hand_moves), for CollisionConfig::coupled_warmup_checks; -1 (default) = the caller keeps
  /// no history, which turns the hand-coupled test off (a single check cannot tell a shadow
  /// from an object pushed along).
  int hand_moving_checks = -1;
};

/// Whether the vision test could run on this frame.
enum class VisionStatus {
  kOk,             ///< flow clustered and tested; vision_collision holds the answer
  kNoMotion,       ///< no usable flow vector moved (static or black frames): no collision
  kTooFewVectors,  ///< fewer than min_vectors usable vectors (textureless, masked, NaN flow)
  kHandNotInView,  ///< the hand point or the whole window lies outside the image
  kInvalidInput,   ///< flow empty or not CV_32FC2, a mask of another size or type, bad window
};

/// Which sensor reported the collision.
enum class CollisionSource {
  kNone,         ///< neither
  kVision,       ///< optical flow only (§5.1.3)
  kForceTorque,  ///< wrist force only
  kBoth,         ///< both
};

/// One X-means cluster of flow vectors.
struct FlowCluster {
  int n = 0;                   ///< vectors of the cluster in the whole image
  int a = 0;                   ///< of them inside the window in front of the hand
  double window_fraction = 0;  ///< a / n
  Eigen::Vector2d centroid_px = Eigen::Vector2d::Zero();   ///< mean image position of its vectors
  Eigen::Vector2d mean_flow_px = Eigen::Vector2d::Zero();  ///< mean flow [px]
  /// Mean flow relative to the ego-motion [px] (the model's prediction or the dominant cluster).
  Eigen::Vector2d relative_flow_px = Eigen::Vector2d::Zero();
  /// Mean length of the kinematic ego-motion prediction over its vectors [px] (0 otherwise).
  double mean_ego_flow_px = 0;
  /// Mean over its vectors of their patches' structure tensors, each scaled so that its larger
  /// eigenvalue is 1 (CollisionConfig::aperture_min_ratio; the identity without image0).
  Eigen::Matrix2d gradient_tensor = Eigen::Matrix2d::Zero();
  /// |relative_flow_px| >= CollisionResult::motion_threshold_px and >=
  /// CollisionConfig::min_relative_motion_ego_fraction * mean_ego_flow_px
  bool distinct = false;
  int motion = -1;        ///< index into CollisionResult::motions; -1 if not distinct
};

/// A "cluster of similar optical flow" in the sense of §5.1.3: the distinct X-means clusters whose
/// relative motions agree within CollisionResult::motion_threshold_px (single linkage). X-means
/// cuts a small moving object out of thousands of background vectors in several pieces (its
/// BIC test is lenient on clusters of a few points), so the test of §5.1.3 is made on these
/// groups: n_i and a_i of the moving thing, not of a piece of it.
struct FlowMotion {
  std::vector<int> clusters;   ///< indices into CollisionResult::clusters
  int n = 0;                   ///< vectors in the whole image (n_i)
  int a = 0;                   ///< of them inside the window in front of the hand (a_i)
  /// Of them inside the region the fraction test counts (CollisionConfig::
  /// fraction_region_factor; n with the default whole image).
  int n_region = 0;
  double window_fraction = 0;  ///< a_i / n_region
  Eigen::Vector2d centroid_px = Eigen::Vector2d::Zero();       ///< mean image position
  Eigen::Vector2d relative_flow_px = Eigen::Vector2d::Zero();  ///< mean flow against ego-motion
  /// CollisionConfig::aperture_min_ratio: the mean scaled structure tensor of its vectors
  /// (FlowCluster::gradient_tensor), relative_flow_px with each of the tensor's eigendirections
  /// kept by min(1, eigenvalue / aperture_min_ratio) [px], and the mean length of the
  /// kinematic ego-motion over its vectors [px].
  Eigen::Matrix2d gradient_tensor = Eigen::Matrix2d::Zero();
  Eigen::Vector2d aperture_flow_px = Eigen::Vector2d::Zero();
  double mean_ego_flow_px = 0;
  /// aperture_flow_px is below the threshold its clusters passed with relative_flow_px: the
  /// motion lies along the edges it was seen on. Never a collision.
  bool aperture_limited = false;
  /// Fraction of its window vectors near places that moved with the hand in the previous checks.
  double coupled_share = 0;
  /// The hand moves now and coupled_share >= coupled_fraction: it lies where things already
  /// moved with the hand (its shadow, parts outside the hand model, flow smeared past the
  /// mask), so it is not an object set moving by a contact. Never a collision.
  bool hand_coupled = false;
  /// 1 - E_flow / E_ego over its window vectors (CollisionConfig::min_photometric_support): how
  /// much better its flow explains the image change than the ego-motion does; NaN when not
  /// measured (no images, or it failed the window tests).
  double photometric_support = std::numeric_limits<double>::quiet_NaN();
  /// CollisionConfig::depth_veto: patch pixels whose depth fits the flow / the ego-motion
  /// better, and whether that vetoed the motion.
  int depth_flow_better = 0;
  int depth_ego_better = 0;
  int depth_checked = 0;  ///< patch pixels with a valid depth in both frames
  bool depth_vetoed = false;
  /// CollisionConfig::depth_confirm_min_pixels: enough valid depth, too few pixels following
  /// the flow. Never a collision.
  bool depth_unconfirmed = false;
  /// a_i / n_i > min_window_fraction, a_i >= min_cluster_vectors, not hand_coupled, not
  /// depth_vetoed nor depth_unconfirmed and, when measured, photometric_support >= min_photometric_support.
  bool collision = false;
};

/// Outcome of detectCollision().
struct CollisionResult {
  bool collision = false;  ///< vision or F/T fired
  CollisionSource source = CollisionSource::kNone;
  bool vision_collision = false;  ///< §5.1.3 test fired (only with kOk)
  bool ft_collision = false;      ///< wrist force > ft_threshold_n
  VisionStatus vision_status = VisionStatus::kOk;
  std::string message;  ///< one line: status, decision, key numbers

  cv::Rect window;             ///< the window in front of the hand, clipped to the image
  int num_vectors = 0;         ///< usable flow vectors sampled
  int num_window_vectors = 0;  ///< of them inside the window
  /// Ego-motion parameters a0..a7 of the quadratic model (header comment) in normalised image
  /// coordinates x = (u - W/2) / s, y = (v - H/2) / s, s = max(W, H) / 2, flow in px; all
  /// zero with kDominantCluster.
  /// With kKinematic the parameters of the correction (the prediction not included).
  std::array<double, 8> ego_params{};
  /// The ego-motion model used on this frame (kKinematic falls back to kQuadratic without poses
  /// or depth).
  EgoMotionModel ego_motion_used = EgoMotionModel::kQuadratic;
  int num_fit_vectors = 0;  ///< vectors the ego-motion was fitted to (EgoFitRegion)
  /// With kKinematic: the depth given to vectors without a valid one, the median valid depth
  /// of the sampled grid [m]; NaN otherwise.
  double ego_fallback_depth_m = std::numeric_limits<double>::quiet_NaN();
  double residual_sigma_px = 0.0;     ///< robust spread sigma_r of the flow about the ego-motion
  double motion_threshold_px = 0.0;   ///< relative motion a cluster needs to be distinct
  /// The hand's own flow relative to the ego-motion [px]: component-wise median over the
  /// usable vectors inside the ignore mask; NaN with fewer than min_hand_vectors of them.
  Eigen::Vector2d hand_relative_flow_px =
      Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  int num_hand_vectors = 0;  ///< usable vectors inside the ignore mask
  /// |hand_relative_flow_px| >= max(coupled_min_hand_motion_px, coupled_min_hand_motion_sigma *
  /// residual_sigma_px): marks were made (and the hand-coupled test ran, given a history).
  bool hand_moves = false;
  /// Window vectors of this check that moved with the hand (CollisionConfig::coupled_mark_sigma),
  /// relative to the hand point [px]: the next checks' CollisionInput::hand_coupled_offsets_px.
  /// Empty while the hand rests or its flow is unknown.
  std::vector<Eigen::Vector2d> hand_coupled_offsets_px;
  int k = 0;                          ///< clusters found by X-means
  std::vector<FlowCluster> clusters;  ///< per cluster, X-means order
  int dominant_cluster = -1;          ///< the largest cluster
  std::vector<FlowMotion> motions;    ///< motions distinct from the ego-motion, largest first
  int colliding_motion = -1;          ///< the motion that fired (most window vectors), or -1

  /// The depth test (CollisionConfig::depth_motion), run when the flow found no collision;
  /// depth_collision: it fired, and vision_collision with it (colliding_motion stays -1, the
  /// jaw is the one nearest to the moved cells).
  DepthMotion depth_motion;
  bool depth_collision = false;

  /// Collision localization (§5.2.1): the jaw whose fingertip is nearest to the colliding
  /// motion's vectors inside the window (0 thumb, 1 finger; -1 without a vision collision or
  /// without a visible fingertip).
  int colliding_jaw = -1;
  /// Per jaw: distance from its fingertip to the nearest of those vectors [px] (NaN if the
  /// fingertip is not visible or nothing collided). The decision uses this distance; ties
  /// (within 0.5 px) go to the jaw nearer to the vectors' centroid.
  std::array<double, 2> jaw_distance_px{std::numeric_limits<double>::quiet_NaN(),
                                        std::numeric_limits<double>::quiet_NaN()};
  /// Per jaw: distance from its fingertip to the centroid of those vectors [px].
  std::array<double, 2> jaw_centroid_distance_px{std::numeric_limits<double>::quiet_NaN(),
                                                 std::numeric_limits<double>::quiet_NaN()};
};

/// The collision check of one frame (§5.1.3 with §5.2.1's localization), fused with the wrist
/// force. Never throws for a bad frame: empty or mistyped flow, masks of another size, a hand
/// outside the image, black or static frames are reported in vision_status and message (the F/T
/// test still runs). Throws nudge::Error only for an invalid config.
CollisionResult detectCollision(const CollisionInput& input, const CollisionConfig& config = {});

/// The flow a static point at depth `depth_m` seen at pixel (u, v) of the previous frame makes
/// when the camera moves by X_C1C0 (pose of the previous camera in the current one):
/// project(X_C1C0 * backProject(u, v, depth)) - (u, v) [px]; nullopt when the point ends up
/// behind the camera or the depth is not finite and > 0.
std::optional<Eigen::Vector2d> predictedEgoFlow(const CameraModel& camera,
                                                const Eigen::Isometry3d& X_C1C0, double u,
                                                double v, double depth_m);

/// predictedEgoFlow() at every pixel of `depth_m` (CV_32FC1, the previous frame's): the image
/// motion of a still scene under the camera motion X_C1C0, CV_32FC2 of the depth's size. Pixels
/// without a valid depth take `fallback_depth_m` (the median valid depth if that is NaN, 1 m
/// without any), points that end up behind the camera 0. For OpticalFlow::compute's initial
/// flow (robot::CollisionMonitorConfig::flow_from_ego_motion). Throws nudge::Error for a depth
/// of another type or size than the camera's.
cv::Mat predictedEgoFlowField(const CameraModel& camera, const Eigen::Isometry3d& X_C1C0,
                              const cv::Mat& depth_m,
                              double fallback_depth_m = std::numeric_limits<double>::quiet_NaN());

/// The ego-motion flow detectCollision() subtracted at pixel (u, v) of `input` given its
/// `result` (the quadratic field, or the kinematic prediction plus its correction; the
/// dominant cluster's mean flow is not included): for drawing the relative flow. NaN where the
/// kinematic prediction fails (a point behind the camera).
Eigen::Vector2d egoFlowAt(const CollisionInput& input, const CollisionResult& result, int u,
                          int v);

/// Side of the window in front of the hand [px] for an object of largest extent
/// `object_extent_m` at `depth_m` from a camera of focal length `fx_px` [px] (thesis §5.1.3,
/// footnote 2: "the size of the object in the image can be estimated from its maximal extent
/// and the distance to the camera"): fx * extent / depth. Throws nudge::Error unless all three
/// are finite and > 0.
double collisionWindowSidePx(double object_extent_m, double depth_m, double fx_px);

/// Short name of a status or source, for messages and JSON ("ok", "no_motion", ..., "vision").
const char* toString(VisionStatus status);
const char* toString(CollisionSource source);

}  // namespace nudge::collision
