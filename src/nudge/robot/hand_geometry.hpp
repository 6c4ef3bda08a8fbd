#pragma once
// The robot's model of its own hand (what a real robot knows from its CAD): a two-jaw gripper
// with a red spherical wrist marker and blue fingertips, as ARMAR-III's hand in §5.1.1.
// Frame G: origin at the grasp centre between the fingertip pads, z along the approach direction
// (from the wrist towards the fingertips), y the closing axis (thumb jaw at -y, finger jaw at +y).

#include <Eigen/Core>

namespace nudge::robot {

struct HandGeometry {
  double max_width_m = 0.10;  ///< largest jaw opening
  /// Fingertip pad (blue) half-extents in G: x across the jaw, y its thickness, z along it.
  Eigen::Vector3d fingertip_half_m{0.013, 0.007, 0.014};
  /// Centre of a fingertip pad along z in G.
  double fingertip_center_z_m = 0.0;
  /// Finger link (grey) half-extents; it spans from the palm to the fingertip.
  Eigen::Vector3d finger_half_m{0.011, 0.006, 0.042};
  double finger_center_z_m = -0.054;
  /// Palm box half-extents and centre in G.
  Eigen::Vector3d palm_half_m{0.032, 0.065, 0.016};
  double palm_center_z_m = -0.112;
  /// Red spherical wrist marker: centre in G and radius.
  Eigen::Vector3d marker_p_G{0.0, 0.0, -0.215};
  double marker_radius_m = 0.018;
  /// Short wrist/forearm segment (visual only) from the palm back along -z.
  double forearm_radius_m = 0.028;
  double forearm_length_m = 0.30;
  /// The grip, for the planner's hold rule: the force each jaw presses with on what it closed on
  /// [N] -- the simulated jaw servo (400 N/m towards closed, limited to 20 N) gives 10 N on a 5-cm
  /// object, more on wider ones, so 10 N is what objects of 5 cm and more get; the pads' Coulomb
  /// friction (rubber on cardboard or plastic) and their torsional friction, torque per newton
  /// of grip about the pad normal [m].
  double grip_force_n = 10.0;
  double pad_friction = 1.2;
  double pad_torsional_friction_m = 0.02;

  /// Centre of the thumb (j = 0, at -y) or finger (j = 1, at +y) fingertip pad in G.
  Eigen::Vector3d fingertipCenter(int jaw, double width_m) const {
    const double s = jaw == 0 ? -1.0 : 1.0;
    return {0.0, s * (0.5 * width_m + fingertip_half_m.y()), fingertip_center_z_m};
  }
};

}  // namespace nudge::robot
