#pragma once
// Grasp planning for the robot's two-jaw parallel gripper on a (completed) object point cloud
// (thesis §4.3; the thesis handed a triangulated shape to an external planner, Vahrenkamp et al.
// 2012b; nudge plans on the points directly, which is what a parallel gripper needs).
//
// Frames: W is the world (gravity -z_W; the robot stands at x < 0 and looks along +x). G is the
// gripper frame of docs/architecture.md: origin at the grasp centre between the fingertip pads,
// z_G the approach direction (wrist -> fingertips), y_G the closing axis (thumb jaw at -y_G, finger
// jaw at +y_G), x_G = y_G x z_G.
//
// Algorithm (planGrasps):
// 1. Input: the object is thinned on an object_voxel_m grid (one input point per cell, so contact
//    widths stay exact) -- with drop_object_below_support, without its points more than
//    object_below_support_m below the support plane; its normals are used if given, estimated by k-NN PCA otherwise (their
//    sign is irrelevant: only |n . y_G| is used). Scene points within collision_margin_m of the
//    support plane are dropped (the plane itself is tested exactly), as are scene points within
//    2 object_voxel_m of the object (the caller may pass the whole cloud) and scene points out of
//    the gripper's reach from the object; the rest is thinned on a scene_voxel_m grid.
// 2. Object frame O: up u = the support normal (+z_W without a support plane); horizontal axes
//    e1, e2 = the principal axes of the object projected on the support; the object centre is the
//    centre of this oriented bounding box (not the centroid, which the completion's filled bottom
//    and the camera's denser near side would bias).
// 3. Approach directions a = z_G: top-down (-u), tilted by num_tilts - 1 steps up to max_tilt_deg
//    from vertical and, with allow_side_grasps, horizontal, each at num_azimuths azimuths starting
//    at e1 (so that side approaches meet a box's faces head-on). Closing axes y_G:
//    num_closing_angles angles over 180 deg about a (the gripper is symmetric under y -> -y),
//    starting at the principal axis of the object projected along a (so that a box is closed across
//    its faces).
// 4. For each orientation, the grasp centre sweeps a grid of position_step_m over the object in
//    x_G and z_G, both centred on the object centre. The object points between the pads
//    (|x - x0| <= pad half x, |z - z0| <= pad half z, any y) give the contact width (their extent
//    along y_G); the grasp centre is put at the middle of it. A "contact patch" is the slab's
//    points within contact_band_m of either extreme; its mean normal and centroid are the contact.
// 5. Rejections, in this order, each counted in GraspPlan: not antipodal (either patch normal, or
//    the line between the contacts, outside the friction cone of half-angle atan(mu) about y_G,
//    or fewer than min_patch_share_in_cone of a patch's points with their own normal inside it) ->
//    too wide (contact width > max_width - 2 min_clearance_m) -> unreachable (see reachability below)
//    -> not holding (the hold rule, GraspPlannerConfig::assumed_density_kg_m3; only counted, and
//    ranked last, with keep_not_holding) -> colliding.
//    Antipodality is tested before the width so that an object too big for the hand is reported
//    as such, not as "no antipodal pair" because of its corners.
// 6. Collisions, at the open width (contact width + 2 clearance_m, at most max_width) over the whole straight approach
//    from the pregrasp pose (pregrasp_distance_m back along -z_G) to the grasp pose, i.e. the swept
//    volume of every part (pads, finger links, palm, forearm cylinder): no scene point within
//    collision_margin_m, no object point within object_margin_m (a pad landing on the object, the
//    palm hitting its top), every part at least collision_margin_m above the support plane.
// 7. Score (in [0, 1], weights normalized) = w_a antipodal + w_c centring + w_k clearance:
//    antipodal maps the worst of the four cone angles linearly from the cone's edge (0) to
//    perfectly aligned (1); centring = 1 - |grasp centre - object centre| / centring_scale_m
//    (clipped at 0): the grasp centre near the object's centre across the jaw, on the closing line
//    and, for a top grasp, at mid-height; clearance = min(1, distance of the swept gripper to the
//    nearest scene point / clearance_scale_m); plus w_t cos(tilt), a small preference for top-down
//    approaches among otherwise equal grasps (weight_top_down).
// 8. Best first (those failing the hold rule after all others (keep_not_holding), then those
//    with less than clearance_m of room, then those with less than min_pad_inset_m of pad inside
//    the object's outline, each after the others); near-duplicates of a better kept candidate (centre within
//    duplicate_distance_m, approach and closing axis within duplicate_angle_deg) are skipped;
//    at most max_candidates are kept.
//
// Reachability rule (GraspPlannerConfig::max_azimuth_from_robot_deg): an approach must not travel
// upwards (a . u > 0: from below the support plane), and its horizontal part must not point back
// towards the robot: the angle between the horizontal part of a and the horizontal direction from
// the robot to the object centre is at most max_azimuth_from_robot_deg (100 deg: from the robot's
// side and from the left and right, not from the far side of the object). Top-down approaches are
// always reachable.
//
// Errors: an invalid GripperModel or GraspPlannerConfig throws nudge::Error (a programming error,
// as every nudge config); bad data (empty object cloud, a non-finite point, a broken PointCloud, a
// support plane without a unit upward normal, a non-finite robot position) returns kBadInput with a
// one-line message. planGrasps never throws for data.
//
// Speed: single-threaded; every orientation's object and scene points are put once into column
// grids in that orientation's frame, in which all of its candidates' gripper parts are axis-aligned
// boxes, so each candidate's collision test visits only the points near its parts
// (bench/grasp_bench.cpp).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "nudge/geometry/point_cloud.hpp"
#include "nudge/geometry/primitives.hpp"

namespace nudge::grasp {

/// The gripper's collision model in G (the numbers of robot::HandGeometry, the robot's CAD; kept
/// here because perception must not include the robot layer). Boxes are given by half-extents
/// along x_G, y_G, z_G; jaw j (thumb at -y, finger at +y) at opening w puts its pad centre at
/// y = -+(w/2 + pad half y) and its link centre at y = -+(w/2 + finger half y).
struct GripperModel {
  double max_width_m = 0.10;                           ///< largest jaw opening [m]
  Eigen::Vector3d pad_half_m{0.013, 0.007, 0.014};     ///< fingertip pad half-extents [m]
  double pad_center_z_m = 0.0;                         ///< pad centre along z_G [m]
  Eigen::Vector3d finger_half_m{0.011, 0.006, 0.042};  ///< finger link half-extents [m]
  double finger_center_z_m = -0.054;                   ///< link centre along z_G [m]
  Eigen::Vector3d palm_half_m{0.032, 0.065, 0.016};    ///< palm half-extents [m]
  double palm_center_z_m = -0.112;                     ///< palm centre along z_G [m]
  /// Forearm: a cylinder on the z_G axis from the palm's back face (palm_center_z - palm half z)
  /// back along -z_G.
  double forearm_radius_m = 0.028;
  double forearm_length_m = 0.30;
  /// What the closed jaws can hold (the hold rule, GraspPlannerConfig::assumed_density_kg_m3):
  /// the force of each jaw on the object [N], the pads' Coulomb friction and their torsional
  /// friction, the torque a pad resists about its normal per newton of grip [m].
  double grip_force_n = 10.0;
  double pad_friction = 1.2;
  double pad_torsional_friction_m = 0.02;
  /// z_G of the palm's back face, where the forearm starts [m].
  double palmBackZ() const { return palm_center_z_m - palm_half_m.z(); }
  /// Empty if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// Options of planGrasps(). Every length in metres, every angle in degrees.
struct GraspPlannerConfig {
  /// The hold rule: a grasp must hold the object's weight, which the robot does not know, so it
  /// assumes the object may be as dense as water. The mass is this density times the volume of
  /// the object's points (the vertical spans of its 1-cm columns over the support, the centre of
  /// mass their centre); a grasp is rejected when the weight exceeds the pads' friction
  /// (2 pad_friction grip_force_n), or when its torque about the closing axis exceeds the pads'
  /// torsional friction (2 pad_torsional_friction_m grip_force_n): a long heavy object gripped
  /// far from its centre turns in the jaws and stays on the table at one end (a lying bleach
  /// bottle gripped at its neck, YCB heaps 13 and 23). 0 turns the rule off.
  double assumed_density_kg_m3 = 1000.0;
  /// Grasps the hold rule rejects are kept after every grasp it accepts (whatever their scores)
  /// instead of dropped. The rule's density is an upper bound the robot cannot check by looking:
  /// a hollow object has no grasp that passes it (YCB's pitcher weighs 0.18 kg and is estimated
  /// at 2.5-2.8 kg, more than the pads hold anywhere), and the lift check tells whether a grasp
  /// held. false drops them (the plan then fails with "no grasp holds the object").
  bool keep_not_holding = true;
  double mass_cell_m = 0.01;  ///< column width of the volume estimate
  /// Coulomb friction between pad and object; the friction cone's half-angle is atan(mu).
  /// 0.5 (26.6 deg): rubber pads on cardboard or plastic give 0.6-1.0; the lower value leaves a
  /// margin for the completion's normal errors (a few degrees on a flat face).
  double friction_coefficient = 0.5;
  /// Approach tilts from vertical: num_tilts values evenly from 0 (top-down) to max_tilt_deg
  /// (3 -> 0, 30, 60 deg), plus horizontal (90 deg) side approaches if allow_side_grasps.
  int num_tilts = 3;
  double max_tilt_deg = 60.0;
  bool allow_side_grasps = true;
  /// Azimuths per tilted or side approach (45 deg apart: each of a box's faces and its diagonals).
  int num_azimuths = 8;
  /// Closing-axis angles per approach over 180 deg (15 deg apart; the first along the object's
  /// principal axis as seen along the approach, so that a box's faces are met at 0 deg).
  int num_closing_angles = 12;
  /// Grid of grasp centres over the object across the jaw (x_G) and along the approach (z_G):
  /// 1 cm, a third of the pad's 2.6-2.8 cm, so that every part of a face is under some pad.
  double position_step_m = 0.01;
  /// Added to each side of the contact width when opening: pregrasp width = contact width +
  /// 2 clearance_m, capped at max_width_m; must exceed object_margin_m (the pads would otherwise
  /// touch the contacts already at the open width). 1 cm absorbs the hand's calibration error (1
  /// cm, 3 deg by default in the simulator) and the completion's few millimetres.
  double clearance_m = 0.01;
  /// An object wider than max_width - 2 clearance_m is still grasped with less room, down to
  /// this on each side (the pads then open fully): the tuna can (8.6 cm), a lying wood block
  /// (8.5 cm) or pudding box (8.9 cm) fit a 10-cm hand only so. A pad that lands on the object
  /// because of the smaller room is a collision the tracked reaction corrects. Such grasps come
  /// after every grasp with the full room, whatever their scores: a potted meat can closed
  /// across its 8.4 cm instead of its 5 cm gave up after 5 corrections. Must exceed
  /// object_margin_m and be at most clearance_m.
  double min_clearance_m = 0.005;
  /// A grasp whose pad centre lies less than this inside the object's outline as seen along the
  /// closing axis (pad_inset_m of GraspCandidate) comes after every grasp with more, whatever
  /// their scores. Such a pad holds only an edge of the object, and edges are rounded (a can's
  /// rim) and where the hand's calibration error and the completion are least sure. In the
  /// simulator, a standing potted meat can lifts with the pad centre 4 mm below its top and
  /// slides out at 0 mm (the pads ride up over the rim); in YCB heap 30 the tracker left 3 mm of
  /// the hand's error, and a top grasp planned with the pad centre at the can's top dropped it
  /// twice. 12 mm: that 4 mm plus most of the 1 cm calibration error. Objects lower than the pads
  /// (a lying gelatin box) have only such grasps and still get them, in the order of their scores.
  double min_pad_inset_m = 0.012;
  /// The pregrasp pose is the grasp pose moved back by this along -z_G; the hand moves straight
  /// from there (thesis §5: the last part of the approach is a straight line).
  double pregrasp_distance_m = 0.10;
  /// Scene points (and the support plane) must stay this far from the gripper's swept volume:
  /// twice the depth noise at 70 cm.
  double collision_margin_m = 0.005;
  /// Object points must stay this far from the swept volume at the open width (their own noise;
  /// the clearance already keeps the pads clear of the contact faces).
  double object_margin_m = 0.002;
  /// Slab points within this of the extreme y form a contact patch (one point spacing of the
  /// thinned object, so a patch is a face's row of points, not a single noisy point).
  double contact_band_m = 0.003;
  /// A slab with fewer points gives no candidate (too little surface under the pads).
  int min_slab_points = 6;
  /// Of each contact patch's points, at least this share must have their own normal inside the
  /// friction cone. The patch's mean normal alone passes a pad on a box's edge met diagonally
  /// (the two faces' normals at +-45 deg average to y_G) — a grasp that turns the box in the jaws
  /// as they close and drops it on the lift (YCB heap 13: the cracker box, three times). 0.5: a
  /// flat face, a cylinder or a sphere keep most of their patch inside the cone even with the
  /// completion's normal noise; an edge keeps none.
  double min_patch_share_in_cone = 0.5;
  /// Score weights (normalized by their sum; each >= 0, sum > 0). Antipodality matters most (a
  /// grasp outside the cone slips), centring next (a grasp far from the centre of mass twists the
  /// object in the jaws), clearance last (it only keeps the approach robust to the hand's error).
  double weight_antipodal = 0.5;
  double weight_centring = 0.3;
  double weight_clearance = 0.2;
  /// (Beyond the brief's three terms) a small preference for top-down approaches, component
  /// cos(tilt): of grasps otherwise equal (a cylinder can be closed across its axis from any tilt),
  /// the top-down one keeps the fingers farthest from the support and the neighbours' bases and
  /// the arm above the heap. 0.05 only breaks near-ties: it never outweighs 1 cm of centring
  /// (0.3 x 0.01 / 0.05 = 0.06).
  double weight_top_down = 0.05;
  /// Centring falls linearly to 0 at this distance from the object centre: 5 cm, about the half
  /// height of the 10-25 cm table-top objects of the YCB set.
  double centring_scale_m = 0.05;
  /// Clearance reaches 1 at this distance to the nearest scene point: 3 cm, three times the
  /// hand's calibration error.
  double clearance_scale_m = 0.03;
  /// Candidates returned at most (best first).
  int max_candidates = 20;
  /// Near-duplicate suppression among the returned candidates (0 = keep all).
  double duplicate_distance_m = 0.01;
  double duplicate_angle_deg = 10.0;
  /// Reachability (see the header comment): the largest angle between the approach's horizontal
  /// part and the horizontal direction from the robot to the object. 100 deg: front and sides.
  double max_azimuth_from_robot_deg = 100.0;
  /// Object thinning (3 mm: ~3000 points on a 6 x 4 x 12 cm box; finer adds time, not accuracy at
  /// 1 cm positions) and scene thinning (5 mm: the collision margin).
  double object_voxel_m = 0.003;
  double scene_voxel_m = 0.005;
  /// Opt-in: object points (after thinning) more than object_below_support_m below the support
  /// plane are dropped before planning. Nothing of the object reaches through the surface it
  /// stands on, so such points are the segmentation's or the fused views' errors (a layer of
  /// 1-2 cm under the lying pitcher of YCB heap 21: 651 points) that inflate the hold rule's mass
  /// and pull its centre of mass down. 5 mm: the collision margin. Off by default because it was
  /// measured harmful in the pipeline (eval pipeline, YCB heaps 1-20 at ff8e4ad): it changed 4
  /// first plans and lost heap 16's bowl, which lifts without it, gaining no lift.
  bool drop_object_below_support = false;
  double object_below_support_m = 0.005;
  /// Neighbours for estimating missing normals (k-NN PCA, geometry/normals.hpp).
  int normal_k = 16;
  /// Fewer valid object points (after thinning) give kBadInput.
  int min_object_points = 10;
  /// Empty if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// What planGrasps() works on; all in W.
struct GraspInput {
  /// The (completed) object's points; normals used if present (zero = unknown), estimated
  /// otherwise.
  PointCloud object_W;
  /// Everything else seen (obstacles: neighbours, the table); may be empty.
  PointCloud scene_W;
  /// The support plane (normal up), if known.
  std::optional<Plane> support_W;
  /// Where the robot (its head) is, for the reachability rule.
  Eigen::Vector3d robot_W{0.0, 0.0, 1.25};
};

/// One grasp.
struct GraspCandidate {
  Eigen::Isometry3d X_WG = Eigen::Isometry3d::Identity();  ///< grasp pose (G as above)
  /// X_WG moved back by pregrasp_distance_m along -z_G.
  Eigen::Isometry3d X_WG_pregrasp = Eigen::Isometry3d::Identity();
  double width_m = 0;          ///< jaw opening to command before the approach [m]
  double contact_width_m = 0;  ///< object width between the pads along y_G [m]
  double score = 0;            ///< higher is better, in [0, 1]
  double antipodal = 0, centring = 0, clearance = 0;  ///< score components in [0, 1]
  double top_down = 0;  ///< score component cos(tilt) in [0, 1] (weight_top_down)
  Eigen::Vector3d contact_thumb_W = Eigen::Vector3d::Zero();   ///< thumb (-y_G) contact [m]
  Eigen::Vector3d contact_finger_W = Eigen::Vector3d::Zero();  ///< finger (+y_G) contact [m]
  Eigen::Vector3d normal_thumb_W = Eigen::Vector3d::Zero();    ///< patch normal, facing -y_G
  Eigen::Vector3d normal_finger_W = Eigen::Vector3d::Zero();   ///< patch normal, facing +y_G
  double tilt_deg = 0;  ///< angle of the approach from straight down (0 top-down, 90 side)
  /// How far the pad centre lies inside the object's outline seen along the closing axis [m]:
  /// the least of its distances to the object's extreme points along the approach (within the
  /// pads' width: for a top grasp, below the object's top and above its bottom) and across it
  /// (within the pads' height). Negative when the pad centre is outside (only part of the pad
  /// touches). See GraspPlannerConfig::min_pad_inset_m.
  double pad_inset_m = 0;
  /// Swept gripper to the nearest scene point [m]; inf if none is within clearance_scale_m.
  double min_obstacle_distance_m = 0;
  /// Torque of the estimated weight about the closing axis [N m] (the hold rule; 0 if off).
  double weight_torque_nm = 0;
  /// Passes the hold rule (always, with the rule off); see GraspPlannerConfig::keep_not_holding.
  bool holds = true;
};

enum class GraspPlanStatus { kPlanned, kNoCandidate, kBadInput };
/// "planned", "no candidate", "bad input".
const char* toString(GraspPlanStatus status);

/// Outcome of planGrasps().
struct GraspPlan {
  GraspPlanStatus status = GraspPlanStatus::kNoCandidate;
  /// Why there is no grasp (e.g. "all 312 candidates collide with the scene", "object wider than
  /// the aperture ..."); a summary of the counts when planned.
  std::string message;
  std::vector<GraspCandidate> candidates;  ///< best first
  /// Candidate poses with enough object surface between the pads, and how many were rejected at
  /// each stage (in the order of the header comment; each candidate counts once).
  int num_evaluated = 0, num_too_wide = 0, num_colliding = 0, num_unreachable = 0,
      num_not_antipodal = 0;
  /// Would let the object slip or turn in the jaws (the hold rule); with keep_not_holding they
  /// go on to the collision test, and those accepted are ranked after every grasp that holds.
  int num_not_holding = 0;
  /// The hold rule's estimates (0 if off): mass at the assumed density [kg], centre of mass (W).
  double estimated_mass_kg = 0;
  Eigen::Vector3d estimated_com_W = Eigen::Vector3d::Zero();
  int num_accepted = 0;  ///< passed every test (before max_candidates and duplicates)
  int num_object_points = 0, num_scene_points = 0;  ///< after thinning and filtering
  int num_object_below_support = 0;  ///< thinned object points dropped below the support plane
  double ms = 0;                                    ///< wall time of planGrasps
  /// The first candidate; throws nudge::Error if there is none.
  const GraspCandidate& best() const;
};

/// Volume and centre of the solid that `points_W` bound (the hold rule's estimate), with up the
/// vertical and e1, e2 horizontal unit axes (origin_W their origin): the points are binned in
/// cell_m x cell_m columns, and each column whose centre lies inside the convex hull of the
/// footprint adds its vertical span (lowest to highest point) times the cell's area. Close for a
/// closed surface that every vertical line meets in one interval (a box, a cylinder lying or
/// standing: within ~10 %); cavities open to the top count as full (conservative for the rule).
/// Throws nudge::Error for a cell_m that is not positive.
struct MassEstimate {
  double volume_m3 = 0.0;
  Eigen::Vector3d centroid_W = Eigen::Vector3d::Zero();
};
MassEstimate estimateMass(const std::vector<Eigen::Vector3f>& points_W, const Eigen::Vector3d& origin_W,
                          const Eigen::Vector3d& e1, const Eigen::Vector3d& e2,
                          const Eigen::Vector3d& up, double cell_m);

/// Plans grasps (see the header comment). Throws nudge::Error for an invalid gripper or config;
/// returns kBadInput for bad data, kNoCandidate with the reason when no grasp survives.
GraspPlan planGrasps(const GraspInput& input, const GripperModel& gripper = {},
                     const GraspPlannerConfig& config = {});

/// True if any of `points_W` lies within margin_m (Euclidean distance) of a gripper part (the two
/// pads, the two finger links, the palm box, the forearm cylinder) with the gripper at X_WG and
/// jaw opening width_m. `num_hits` (optional) gets the number of such points. Throws nudge::Error
/// for an invalid gripper, a negative width or margin.
bool gripperCollides(const GripperModel& gripper, const Eigen::Isometry3d& X_WG, double width_m,
                     const std::vector<Eigen::Vector3f>& points_W, double margin_m,
                     int* num_hits = nullptr);

/// As gripperCollides, for the volume swept by the gripper moving straight from
/// X_WG * Translation(0, 0, -sweep_m) to X_WG (the approach from the pregrasp pose when sweep_m =
/// pregrasp_distance_m); the test planGrasps applies to the scene.
bool gripperSweepCollides(const GripperModel& gripper, const Eigen::Isometry3d& X_WG,
                          double width_m, double sweep_m,
                          const std::vector<Eigen::Vector3f>& points_W, double margin_m,
                          int* num_hits = nullptr);

/// Smallest signed distance of the gripper's swept volume (as gripperSweepCollides; sweep_m = 0
/// for the pose alone) to `plane` [m]: negative if some part lies below it.
double gripperPlaneDistance(const GripperModel& gripper, const Eigen::Isometry3d& X_WG,
                            double width_m, double sweep_m, const Plane& plane);

}  // namespace nudge::grasp
