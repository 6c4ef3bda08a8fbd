#include "nudge/sim/scene_mjcf.hpp"

#include <cmath>
#include <sstream>

namespace nudge::sim {

namespace {

// A file path as an XML attribute value (paths may hold &, <, > or quotes).
std::string attr(const std::filesystem::path& p) {
  std::string out;
  for (char c : p.string()) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string vec(const Eigen::Vector3d& v) {
  std::ostringstream os;
  os.precision(9);
  os << v.x() << ' ' << v.y() << ' ' << v.z();
  return os.str();
}

// Object-to-object and object-to-table contact parameters (../shared/assets/ycb/README.md §4.9):
// rolling friction keeps fruit and cans from rocking forever.
constexpr const char* kContact = R"(condim="6" friction="0.8 0.02 0.002")";

void writeHand(std::ostringstream& x, const robot::HandGeometry& h) {
  // Six actuated base joints (x, y, z, yaw, pitch, roll); servo gains stiff enough that pushing
  // a 1 kg object deflects the hand by < 1 mm, damping near critical for the moving mass.
  x << R"(    <body name="hand" pos="0 0 0">
      <joint name="hand_x" type="slide" axis="1 0 0" damping="150" armature="0.5"/>
      <joint name="hand_y" type="slide" axis="0 1 0" damping="150" armature="0.5"/>
      <joint name="hand_z" type="slide" axis="0 0 1" damping="150" armature="0.5"/>
      <joint name="hand_yaw" type="hinge" axis="0 0 1" damping="6" armature="0.05"/>
      <joint name="hand_pitch" type="hinge" axis="0 1 0" damping="6" armature="0.05"/>
      <joint name="hand_roll" type="hinge" axis="1 0 0" damping="6" armature="0.05"/>
      <inertial pos="0 0 0" mass="0.3" diaginertia="0.001 0.001 0.001"/>
      <body name="gripper" quat="0 1 0 0">
        <inertial pos="0 0 )" << h.palm_center_z_m << R"(" mass="0.5" diaginertia="0.002 0.002 0.001"/>
        <site name="wrist_ft" pos="0 0 )" << h.palm_center_z_m - h.palm_half_m.z() << R"(" size="0.005"/>
        <geom name="palm" type="box" size=")" << vec(h.palm_half_m) << R"(" pos="0 0 )" << h.palm_center_z_m << R"(" rgba="0.55 0.56 0.58 1" group="1" friction="0.6 0.01 0.001" mass="0"/>
        <geom name="wrist" type="cylinder" size="0.012 0.05" pos="0 0 )" << h.palm_center_z_m - h.palm_half_m.z() - 0.05 << R"(" rgba="0.3 0.3 0.32 1" group="1" contype="0" conaffinity="0" mass="0"/>
        <geom name="marker" type="sphere" size=")" << h.marker_radius_m << R"(" pos=")" << vec(h.marker_p_G) << R"(" rgba="0.85 0.06 0.05 1" group="1" contype="0" conaffinity="0" mass="0"/>
        <geom name="forearm" type="cylinder" size=")" << h.forearm_radius_m << ' ' << 0.5 * h.forearm_length_m << R"(" pos="0 0 )" << h.marker_p_G.z() - h.marker_radius_m - 0.01 - 0.5 * h.forearm_length_m << R"(" rgba="0.32 0.33 0.36 1" group="1" contype="0" conaffinity="0" mass="0"/>
)";
  for (int j = 0; j < 2; ++j) {
    const double s = j == 0 ? -1 : 1;
    const char* name = j == 0 ? "thumb" : "finger";
    // The two jaws collide with everything of contype 1 but not with each other.
    const char* jaw_bits = j == 0 ? "contype=\"2\" conaffinity=\"1\"" : "contype=\"4\" conaffinity=\"1\"";
    x << "        <body name=\"" << name << "\" pos=\"0 0 0\">\n"
      << "          <joint name=\"jaw_" << name << "\" type=\"slide\" axis=\"0 " << s
      << " 0\" range=\"0 " << 0.5 * h.max_width_m << "\" limited=\"true\" damping=\"8\" armature=\"0.05\"/>\n"
      << "          <inertial pos=\"0 " << s * h.finger_half_m.y() << ' ' << h.finger_center_z_m
      << "\" mass=\"0.05\" diaginertia=\"2e-5 2e-5 1e-5\"/>\n"
      << "          <geom name=\"" << name << "_link\" type=\"box\" size=\"" << vec(h.finger_half_m)
      << "\" pos=\"0 " << s * h.finger_half_m.y() << ' ' << h.finger_center_z_m
      << "\" rgba=\"0.6 0.61 0.63 1\" group=\"1\" friction=\"1.0 0.02 0.002\" condim=\"4\" mass=\"0\" " << jaw_bits << "/>\n"
      << "          <geom name=\"" << name << "_tip\" type=\"box\" size=\"" << vec(h.fingertip_half_m)
      << "\" pos=\"0 " << s * h.fingertip_half_m.y() << ' ' << h.fingertip_center_z_m
      << "\" rgba=\"0.05 0.2 0.85 1\" group=\"1\" friction=\"" << h.pad_friction << ' '
      << h.pad_torsional_friction_m << " 0.002\" condim=\"4\" mass=\"0\" " << jaw_bits << "/>\n"
      << "        </body>\n";
  }
  x << "      </body>\n    </body>\n";
}

}  // namespace

std::string objectBodyName(int k) { return "obj" + std::to_string(k); }

std::string buildSceneMjcf(const MjcfInputs& in) {
  const Environment& env = in.env;
  std::ostringstream x;
  x.precision(9);
  x << R"(<mujoco model="nudge_scene">
  <compiler angle="radian" exactmeshinertia="true" inertiafromgeom="auto"/>
  <option timestep="0.004" gravity="0 0 -9.81" tolerance="1e-6" iterations="50" cone="elliptic" impratio="10"/>
  <size njmax="2000" nconmax="400"/>
  <statistic extent="2" center=")" << vec(env.heap_center_W) << R"("/>
  <visual>
    <global offwidth="640" offheight="480" fovy=")" << in.fovy_deg << R"("/>
    <quality shadowsize="1024" offsamples="0"/>
    <map znear="0.05" zfar="3" shadowclip="0.6"/>
    <headlight ambient="0.28 0.28 0.28" diffuse="0.12 0.12 0.12" specular="0 0 0"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.75 0.78 0.82" rgb2="0.35 0.36 0.4" width="256" height="256"/>
    <texture name="table_tex" type="2d" file=")" << attr(in.table_texture) << R"("/>
    <material name="table_mat" texture="table_tex" texrepeat="1 1" texuniform="true" specular="0.1" shininess="0.1"/>
    <texture name="wall_tex" type="2d" file=")" << attr(in.wall_texture) << R"("/>
    <material name="wall_mat" texture="wall_tex" texrepeat="1 1" specular="0" shininess="0"/>
    <texture name="floor_tex" type="2d" file=")" << attr(in.floor_texture) << R"("/>
    <material name="floor_mat" texture="floor_tex" texrepeat="3 3" texuniform="true" specular="0.05"/>
)";
  for (size_t k = 0; k < in.objects.size(); ++k) {
    const ObjectAsset& o = in.objects[k];
    const std::string n = "o" + std::to_string(k);
    x << "    <mesh name=\"" << n << "_vis\" file=\"" << attr(o.visual) << "\"/>\n"
      << "    <texture name=\"" << n << "_tex\" type=\"2d\" file=\"" << attr(o.texture) << "\"/>\n"
      << "    <material name=\"" << n << "_mat\" texture=\"" << n
      << "_tex\" specular=\"0.25\" shininess=\"0.3\"/>\n";
    for (size_t c = 0; c < o.collision.size(); ++c)
      x << "    <mesh name=\"" << n << "_c" << c << "\" file=\"" << attr(o.collision[c]) << "\"/>\n";
  }
  x << "  </asset>\n  <worldbody>\n";

  // Lights: a key light whose direction and intensity vary by seed, casting shadows, and a fill.
  const double I = env.light_intensity;
  x << "    <light name=\"key\" directional=\"true\" castshadow=\"true\" pos=\""
    << vec(env.heap_center_W - 2.0 * env.light_dir_W) << "\" dir=\"" << vec(env.light_dir_W)
    << "\" diffuse=\"" << I << ' ' << I << ' ' << 0.96 * I << "\" specular=\"0.15 0.15 0.15\"/>\n"
    << "    <light name=\"fill\" directional=\"false\" castshadow=\"false\" pos=\"0.2 0 2.6\" dir=\"0 0 -1\" diffuse=\"0.22 0.22 0.24\" specular=\"0 0 0\" attenuation=\"1 0 0\"/>\n";

  // Room: textured floor and walls so that the background is never a void.
  x << R"(    <geom name="floor" type="plane" size="4 4 0.1" material="floor_mat" group="0"/>
    <geom name="wall_back" type="plane" size="2.5 1.5 0.1" pos="1.9 0 1.5" zaxis="-1 0 0" material="wall_mat" group="0" contype="0" conaffinity="0"/>
    <geom name="wall_left" type="plane" size="2.5 1.5 0.1" pos="0 2.2 1.5" zaxis="0 -1 0" material="wall_mat" group="0" contype="0" conaffinity="0"/>
    <geom name="wall_right" type="plane" size="2.5 1.5 0.1" pos="0 -2.2 1.5" zaxis="0 1 0" material="wall_mat" group="0" contype="0" conaffinity="0"/>
)";
  // Table: an invisible collision slab, a textured visual top exactly on its surface, and legs.
  const Eigen::Vector3d t = env.table_center_W;
  const double hx = env.table_half_size_m.x(), hy = env.table_half_size_m.y();
  x << "    <body name=\"table\" pos=\"" << t.x() << ' ' << t.y() << " 0\">\n"
    // Collision: a plane clipped to the table's rectangle by World's contact filter (group 4
    // marks it), which gives plane-mesh contacts (up to 3 per piece) without multiccd.
    << "      <geom name=\"table_top\" type=\"plane\" size=\"" << hx << ' ' << hy
    << " 0.02\" pos=\"0 0 " << t.z() << "\" group=\"4\" " << kContact << "/>\n"
    << "      <geom name=\"table_surface\" type=\"plane\" size=\"" << hx << ' ' << hy
    << " 0.01\" pos=\"0 0 " << t.z() << "\" material=\"table_mat\" group=\"0\" contype=\"0\" conaffinity=\"0\"/>\n"
    << "      <geom name=\"table_slab\" type=\"box\" size=\"" << hx << ' ' << hy
    << " 0.0195\" pos=\"0 0 " << t.z() - 0.0202 << "\" rgba=\"0.42 0.3 0.2 1\" group=\"1\" contype=\"0\" conaffinity=\"0\"/>\n";
  for (int i = 0; i < 4; ++i) {
    const double lx = (i & 1 ? 1 : -1) * (hx - 0.05), ly = (i & 2 ? 1 : -1) * (hy - 0.05);
    x << "      <geom name=\"table_leg" << i << "\" type=\"box\" size=\"0.025 0.025 "
      << 0.5 * (t.z() - 0.04) << "\" pos=\"" << lx << ' ' << ly << ' ' << 0.5 * (t.z() - 0.04)
      << "\" rgba=\"0.35 0.25 0.17 1\" group=\"1\"/>\n";
  }
  x << "    </body>\n";

  // Head cameras on a kinematic (mocap) head; the body frame is the left camera frame C
  // (x right, y down, z forward). MuJoCo cameras look along their -z with y up: quat = Rx(pi).
  x << "    <body name=\"head_camera\" mocap=\"true\" pos=\"" << vec(env.head_W) << "\">\n"
    << "      <camera name=\"left\" pos=\"0 0 0\" quat=\"0 1 0 0\" fovy=\"" << in.fovy_deg << "\"/>\n"
    << "      <camera name=\"right\" pos=\"" << in.stereo_baseline_m << " 0 0\" quat=\"0 1 0 0\" fovy=\""
    << in.fovy_deg << "\"/>\n"
    << "      <geom name=\"head_shell\" type=\"box\" size=\"0.08 0.03 0.05\" pos=\"0.045 -0.06 -0.09\" rgba=\"0.2 0.2 0.22 1\" group=\"1\" contype=\"0\" conaffinity=\"0\"/>\n"
    << "    </body>\n";

  writeHand(x, in.hand);

  for (size_t k = 0; k < in.objects.size(); ++k) {
    const ObjectAsset& o = in.objects[k];
    const std::string n = "o" + std::to_string(k);
    x << "    <body name=\"" << objectBodyName(static_cast<int>(k)) << "\" pos=\"" << -3.0 - 0.7 * k
      << " 2.5 0.5\">\n"
      << "      <freejoint name=\"" << objectBodyName(static_cast<int>(k)) << "_free\"/>\n"
      << "      <geom name=\"" << n << "_visual\" type=\"mesh\" mesh=\"" << n << "_vis\" material=\""
      << n << "_mat\" contype=\"0\" conaffinity=\"0\" group=\"2\" mass=\"" << o.mass_kg << "\"/>\n";
    for (size_t c = 0; c < o.collision.size(); ++c)
      x << "      <geom name=\"" << n << "_col" << c << "\" type=\"mesh\" mesh=\"" << n << "_c" << c
        << "\" group=\"3\" mass=\"0\" " << kContact << "/>\n";
    x << "    </body>\n";
  }
  x << "  </worldbody>\n";

  x << R"(  <actuator>
    <position name="hand_x_servo" joint="hand_x" kp="6000"/>
    <position name="hand_y_servo" joint="hand_y" kp="6000"/>
    <position name="hand_z_servo" joint="hand_z" kp="6000"/>
    <position name="hand_yaw_servo" joint="hand_yaw" kp="200"/>
    <position name="hand_pitch_servo" joint="hand_pitch" kp="200"/>
    <position name="hand_roll_servo" joint="hand_roll" kp="200"/>
    <position name="jaw_thumb_servo" joint="jaw_thumb" kp="400" forcelimited="true" forcerange="-20 20"/>
    <position name="jaw_finger_servo" joint="jaw_finger" kp="400" forcelimited="true" forcerange="-20 20"/>
  </actuator>
  <sensor>
    <force name="wrist_force" site="wrist_ft"/>
    <torque name="wrist_torque" site="wrist_ft"/>
  </sensor>
</mujoco>
)";
  return x.str();
}

}  // namespace nudge::sim
