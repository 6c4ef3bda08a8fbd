#include "nudge/sim/world.hpp"

#include <mujoco/mujoco.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <fstream>
#include <functional>
#include <mutex>
#include <numeric>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "nudge/core/check.hpp"
#include "nudge/core/image_io.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/sim/renderer.hpp"
#include "nudge/sim/scene_mjcf.hpp"
#include "nudge/sim/sensor_noise.hpp"
#include "nudge/sim/textures.hpp"

namespace nudge::sim {
namespace fs = std::filesystem;

namespace {

// ---- MuJoCo warnings and errors -------------------------------------------------------------
// MuJoCo reports through process-global callbacks. Warnings are counted (tests require zero);
// errors become a nudge::Error instead of MuJoCo's default exit().
std::atomic<int> g_warnings{0};
std::mutex g_warning_mutex;
std::string g_last_warning;

void onMujocoWarning(const char* msg) {
  ++g_warnings;
  std::lock_guard<std::mutex> lock(g_warning_mutex);
  g_last_warning = msg;
}

void onMujocoError(const char* msg) { throw Error(std::string("MuJoCo: ") + msg); }

// Geom group of the table's collision plane (see scene_mjcf.cpp).
constexpr int kTableCollisionGroup = 4;

// MuJoCo's default pair filter (contype/conaffinity bits, same body, parent-child), plus one
// rule: the table's collision plane supports only geoms whose centre is above the table's
// rectangle, so the infinite plane acts as a finite table that objects can fall off.
int contactFilter(const mjModel* m, mjData* d, int g1, int g2) {
  if (!((m->geom_contype[g1] & m->geom_conaffinity[g2]) ||
        (m->geom_contype[g2] & m->geom_conaffinity[g1])))
    return 1;
  const int w1 = m->body_weldid[m->geom_bodyid[g1]], w2 = m->body_weldid[m->geom_bodyid[g2]];
  if (w1 == w2) return 1;
  if (!(m->opt.disableflags & mjDSBL_FILTERPARENT) && w1 && w2) {
    const int p1 = m->body_weldid[m->body_parentid[w1]], p2 = m->body_weldid[m->body_parentid[w2]];
    if (p1 == w2 || p2 == w1) return 1;
  }
  for (int pass = 0; pass < 2; ++pass) {
    const int plane = pass == 0 ? g1 : g2, other = pass == 0 ? g2 : g1;
    if (m->geom_type[plane] != mjGEOM_PLANE || m->geom_group[plane] != kTableCollisionGroup) continue;
    // The table plane is axis-aligned in the world: compare in its x-y extent.
    const double dx = d->geom_xpos[3 * other] - d->geom_xpos[3 * plane];
    const double dy = d->geom_xpos[3 * other + 1] - d->geom_xpos[3 * plane + 1];
    if (std::abs(dx) > m->geom_size[3 * plane] || std::abs(dy) > m->geom_size[3 * plane + 1]) return 1;
  }
  return 0;
}

void installMujocoHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_warning = onMujocoWarning;
    mju_user_error = onMujocoError;
    mjcb_contactfilter = contactFilter;
  });
}

Eigen::Isometry3d bodyPose(const mjData* d, int body) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(d->xpos[3 * body], d->xpos[3 * body + 1], d->xpos[3 * body + 2]);
  X.linear() = Eigen::Quaterniond(d->xquat[4 * body], d->xquat[4 * body + 1],
                                  d->xquat[4 * body + 2], d->xquat[4 * body + 3])
                   .toRotationMatrix();
  return X;
}

// Uniformly random rotation (Shoemake's method) from the scene's own generator.
Eigen::Quaterniond randomRotation(Rng& rng) {
  const double u1 = rng.uniform(), u2 = rng.uniform(), u3 = rng.uniform();
  const double a = std::sqrt(1 - u1), b = std::sqrt(u1);
  return Eigen::Quaterniond(a * std::sin(2 * M_PI * u2), a * std::cos(2 * M_PI * u2),
                            b * std::sin(2 * M_PI * u3), b * std::cos(2 * M_PI * u3))
      .normalized();
}

// ZYX Euler angles of R = Rz(yaw) Ry(pitch) Rx(roll), each chosen closest to `near`.
Eigen::Vector3d eulerZyx(const Eigen::Matrix3d& R, const Eigen::Vector3d& near) {
  const double pitch = std::asin(std::clamp(-R(2, 0), -1.0, 1.0));
  double yaw = std::atan2(R(1, 0), R(0, 0));
  double roll = std::atan2(R(2, 1), R(2, 2));
  auto unwrap = [](double a, double ref) {
    return a + 2 * M_PI * std::round((ref - a) / (2 * M_PI));
  };
  return {unwrap(yaw, near[0]), pitch, unwrap(roll, near[2])};
}

fs::path makeTempDir() {
  static std::atomic<int> counter{0};
  const fs::path dir = fs::temp_directory_path() /
                       ("nudge-world-" + std::to_string(::getpid()) + "-" +
                        std::to_string(counter++));
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(dir, ec);
  NUDGE_CHECK(!ec, dir.string(), ": cannot create a temporary folder (", ec.message(), ")");
  return dir;
}

}  // namespace

// ---- World::Impl ----------------------------------------------------------------------------

struct World::Impl {
  SceneConfig config;
  Environment env;
  SettleReport settle;
  robot::HandGeometry hand;
  std::vector<ObjectAsset> assets;  // scene objects, instance k = index + 1
  std::string mjcf;
  fs::path temp_dir;
  Rng sensor_rng{1};
  Rng scene_rng{1};
  Eigen::Isometry3d calibration = Eigen::Isometry3d::Identity();
  std::vector<bool> on_table;
  // Once the scene is built, an object that falls off the table is parked (parkFallen()).
  bool park_fallen = false;
  std::vector<char> parked;

  mjModel* m = nullptr;
  mjData* d = nullptr;
  std::unique_ptr<Renderer> renderer;
  int warnings_at_start = 0;

  // Indices into the model.
  std::vector<int> object_body, object_qpos, object_dof;
  std::vector<char> hand_geom;  ///< per geom: part of the hand (a body under the hand's joints)
  std::vector<int> geom_instance;  // per geom: object instance or 0
  int hand_qpos[6]{}, hand_dof[6]{}, hand_act[6]{};
  int jaw_qpos[2]{}, jaw_dof[2]{}, jaw_act[2]{};
  int gripper_body = -1, ft_force = -1, ft_torque = -1, ft_site = -1;
  int head_mocap = -1, cam_left = -1, cam_right = -1;
  int table_geom = -1;

  // Controller state.
  Eigen::Vector3d hand_target_xyz = Eigen::Vector3d::Zero();
  Eigen::Vector3d hand_target_rpy = Eigen::Vector3d::Zero();  // yaw, pitch, roll
  double jaw_target = 0.05;
  double pan = 0, tilt = 0, pan_target = 0, tilt_target = 0;

  ~Impl() {
    renderer.reset();
    if (d) mj_deleteData(d);
    if (m) mj_deleteModel(m);
    if (!temp_dir.empty()) {
      std::error_code ec;
      fs::remove_all(temp_dir, ec);
    }
  }

  // -- head: pan about world z at the head centre, then tilt about the panned y axis --------
  Eigen::Isometry3d headCameraPose(double pan_rad, double tilt_rad) const {
    // Camera frame C: x right, y down, z forward. At pan = tilt = 0 the camera looks along +x.
    Eigen::Matrix3d R_W_C0;
    R_W_C0.col(0) = Eigen::Vector3d(0, -1, 0);
    R_W_C0.col(1) = Eigen::Vector3d(0, 0, -1);
    R_W_C0.col(2) = Eigen::Vector3d(1, 0, 0);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(pan_rad, Eigen::Vector3d::UnitZ()) *
                              Eigen::AngleAxisd(tilt_rad, Eigen::Vector3d::UnitY()) * R_W_C0;
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.linear() = R;
    // The optical centre sits 6 cm in front of the tilt axis, as on a humanoid head.
    X.translation() = env.head_W + R * Eigen::Vector3d(0, 0, 0.06);
    return X;
  }

  void applyHead() {
    const Eigen::Isometry3d X = headCameraPose(pan, tilt);
    const Eigen::Quaterniond q(X.linear());
    for (int i = 0; i < 3; ++i) d->mocap_pos[3 * head_mocap + i] = X.translation()[i];
    d->mocap_quat[4 * head_mocap + 0] = q.w();
    d->mocap_quat[4 * head_mocap + 1] = q.x();
    d->mocap_quat[4 * head_mocap + 2] = q.y();
    d->mocap_quat[4 * head_mocap + 3] = q.z();
  }

  void control() {
    // Hand: position servos on the six base joints, plus gravity/Coriolis feed-forward so the
    // servo error is due to contact only.
    for (int i = 0; i < 3; ++i) d->ctrl[hand_act[i]] = hand_target_xyz[i];
    for (int i = 0; i < 3; ++i) d->ctrl[hand_act[3 + i]] = hand_target_rpy[i];
    for (int j = 0; j < 2; ++j) d->ctrl[jaw_act[j]] = 0.5 * jaw_target;
    for (int i = 0; i < 6; ++i) d->qfrc_applied[hand_dof[i]] = d->qfrc_bias[hand_dof[i]];
    for (int j = 0; j < 2; ++j) d->qfrc_applied[jaw_dof[j]] = d->qfrc_bias[jaw_dof[j]];
    // Head: rate-limited pan/tilt.
    const double max_step = 0.8 * m->opt.timestep;
    pan += std::clamp(pan_target - pan, -max_step, max_step);
    tilt += std::clamp(tilt_target - tilt, -max_step, max_step);
    applyHead();
  }

  void step(int n) {
    for (int i = 0; i < n; ++i) {
      control();
      mj_step(m, d);
      if (park_fallen) parkFallen();
    }
    checkWarnings();
  }

  void checkWarnings() const {
    int total = 0;
    for (int i = 0; i < mjNWARNING; ++i) total += d->warning[i].number;
    NUDGE_CHECK(total == 0 && g_warnings.load() == warnings_at_start,
                "MuJoCo warned during simulation: ", g_last_warning,
                total ? " (data warning counters are non-zero)" : "");
  }

  double objectSpeed(int k, double* angular) const {
    const double* v = d->qvel + object_dof[k];
    *angular = std::sqrt(v[3] * v[3] + v[4] * v[4] + v[5] * v[5]);
    return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  }

  Eigen::Isometry3d objectPose(int k) const { return bodyPose(d, object_body[k]); }

  void setObjectPose(int k, const Eigen::Isometry3d& X) {
    double* q = d->qpos + object_qpos[k];
    const Eigen::Quaterniond quat(X.linear());
    q[0] = X.translation().x();
    q[1] = X.translation().y();
    q[2] = X.translation().z();
    q[3] = quat.w();
    q[4] = quat.x();
    q[5] = quat.y();
    q[6] = quat.z();
    for (int i = 0; i < 6; ++i) d->qvel[object_dof[k] + i] = 0;
  }

  // Lowest z in the world of the vertices of an object's mesh geoms (its collision pieces and
  // visual mesh), as simulated now.
  double objectLowestZ(int k) const {
    const int body = object_body[k];
    double lowest = std::numeric_limits<double>::infinity();
    for (int g = m->body_geomadr[body]; g < m->body_geomadr[body] + m->body_geomnum[body]; ++g) {
      if (m->geom_type[g] != mjGEOM_MESH || m->geom_dataid[g] < 0) continue;
      const int mesh = m->geom_dataid[g];
      const Eigen::Map<const Eigen::Matrix<mjtNum, 3, 3, Eigen::RowMajor>> R(d->geom_xmat + 9 * g);
      const Eigen::Map<const Eigen::Matrix<mjtNum, 3, 1>> t(d->geom_xpos + 3 * g);
      const float* v = m->mesh_vert + 3 * m->mesh_vertadr[mesh];
      for (int i = 0; i < m->mesh_vertnum[mesh]; ++i) {
        const Eigen::Vector3d p(v[3 * i], v[3 * i + 1], v[3 * i + 2]);
        lowest = std::min(lowest, (R * p + t).z());
      }
    }
    return std::isfinite(lowest) ? lowest : objectPose(k).translation().z();
  }

  // Lowest/highest z of an object's bbox corners in the world.
  void objectZRange(int k, double* zmin, double* zmax) const {
    const Eigen::Isometry3d X = objectPose(k);
    *zmin = 1e9;
    *zmax = -1e9;
    for (int c = 0; c < 8; ++c) {
      const Eigen::Vector3d p((c & 1) ? assets[k].bbox_max.x() : assets[k].bbox_min.x(),
                              (c & 2) ? assets[k].bbox_max.y() : assets[k].bbox_min.y(),
                              (c & 4) ? assets[k].bbox_max.z() : assets[k].bbox_min.z());
      const double z = (X * p).z();
      *zmin = std::min(*zmin, z);
      *zmax = std::max(*zmax, z);
    }
  }

  bool onTable(int k) const {
    const Eigen::Vector3d c =
        objectPose(k) * (0.5 * (assets[k].bbox_min + assets[k].bbox_max));
    const Eigen::Vector3d rel = c - env.table_center_W;
    // 1 cm inside the edge: an object overhanging the edge by more than half is "off".
    return std::abs(rel.x()) < env.table_half_size_m.x() - 0.01 &&
           std::abs(rel.y()) < env.table_half_size_m.y() - 0.01 && rel.z() > -0.02 &&
           rel.z() < 0.6;
  }

  // An object whose centre is this far below the table top has fallen off it [m]: 10 cm is
  // more than any object's half height above the top, so nothing on the table qualifies.
  static constexpr double kFallenBelowTable_m = 0.10;

  // Parks every object that fell off the table (parkingPose()). The floor below is outside the
  // task, and a YCB scan's convex pieces hitting it at 3-4 m/s, 0.7 m below the table, can throw
  // the object back up faster than it fell (a wedge between floor and robot base): YCB heap seed 9
  // then ended its pipeline with MuJoCo's "Nan, Inf or huge value in QACC" a second later.
  void parkFallen() {
    for (int k = 0; k < static_cast<int>(assets.size()); ++k) {
      if (parked[k]) continue;
      const Eigen::Vector3d c = objectPose(k) * (0.5 * (assets[k].bbox_min + assets[k].bbox_max));
      if (c.z() > env.table_center_W.z() - kFallenBelowTable_m) continue;
      setObjectPose(k, parkingPose(k));
      parked[k] = 1;
      on_table[k] = false;
    }
  }

  Eigen::Isometry3d parkingPose(int k) const {
    // On the floor far behind the robot, out of every camera's view, spaced to never touch.
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = Eigen::Vector3d(-3.0 - 0.7 * k, 2.5, 0.05 - assets[k].bbox_min.z());
    return X;
  }

  // Settled = every object moved less than 1 mm and 0.5 deg over the last 0.25 s. A
  // displacement window, not a speed threshold: resting contacts vibrate at ~0.1 mm amplitude
  // with instantaneous speeds that say nothing about whether the object is going anywhere.
  bool waitSettled(double max_s, const std::vector<int>& which) {
    const int window_steps = static_cast<int>(std::lround(0.25 / m->opt.timestep));
    const double t0 = d->time;
    while (d->time - t0 < max_s) {
      std::vector<Eigen::Isometry3d> before;
      for (int k : which) before.push_back(objectPose(k));
      step(window_steps);
      bool still = true;
      for (size_t i = 0; i < which.size() && still; ++i) {
        const Eigen::Isometry3d now = objectPose(which[i]);
        const double dp = (now.translation() - before[i].translation()).norm();
        const double da = Eigen::AngleAxisd(before[i].linear().transpose() * now.linear()).angle();
        if (dp > 0.001 || da > 0.5 * M_PI / 180.0) still = false;
      }
      if (still) return true;
    }
    return false;
  }

  // Pan/tilt that put p_W on the optical axis (closed form: the camera centre is offset along
  // the axis only, so the axis always passes through the head centre).
  void lookAt(const Eigen::Vector3d& p_W, double* pan_rad, double* tilt_rad) const {
    const Eigen::Vector3d v = p_W - env.head_W;
    *pan_rad = std::atan2(v.y(), v.x());
    *tilt_rad = std::atan2(-v.z(), std::hypot(v.x(), v.y()));
  }

  // The GL context and uploaded textures are made on first use: worlds that only simulate
  // (physics tests, evaluations without images) never pay for them.
  Renderer& render() {
    if (!renderer) renderer = std::make_unique<Renderer>(m);
    return *renderer;
  }

  void buildHeap();
  void buildSpread();
  void dropUntilSettled(int k, const std::function<Eigen::Isometry3d(int attempt)>& pose);
};

// ---- construction ---------------------------------------------------------------------------

World::World() : impl_(std::make_unique<Impl>()) {}
World::~World() = default;

std::unique_ptr<World> World::create(const SceneConfig& config) {
  if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL("scene: ", e);
  installMujocoHandlers();
  std::unique_ptr<World> world(new World());
  Impl& w = *world->impl_;
  w.config = config;
  Rng rng(config.seed * 0x9E3779B97F4A7C15ULL + 0x5eedULL);
  w.scene_rng = rng.split();
  w.sensor_rng = rng.split();

  // Objects: the requested set, or the procedural one; `count` drawn without replacement.
  std::vector<ObjectAsset> set = config.objects_dir.empty()
                                     ? proceduralObjectSet(config.seed, config.count)
                                     : loadObjectSet(config.objects_dir);
  std::vector<size_t> order(set.size());
  std::iota(order.begin(), order.end(), 0);
  for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.index(i)]);
  if (config.object_ids.empty()) {
    const size_t n = std::min<size_t>(set.size(), static_cast<size_t>(config.count));
    for (size_t i = 0; i < n; ++i) w.assets.push_back(set[order[i]]);
  } else {
    for (const std::string& id : config.object_ids) {
      const auto it = std::find_if(set.begin(), set.end(),
                                   [&](const ObjectAsset& a) { return a.id == id; });
      NUDGE_CHECK(it != set.end(), "scene: object '", id, "' is not in the object set ",
                  config.objects_dir.empty() ? "(procedural)" : config.objects_dir.string());
      w.assets.push_back(*it);
    }
  }

  // Environment drawn from the seed.
  const TableTexture kinds[] = {TableTexture::kWood, TableTexture::kGingham, TableTexture::kLinen,
                                TableTexture::kSpeckledLaminate, TableTexture::kStripedCloth};
  const char* kind_names[] = {"wood", "gingham", "linen", "speckled_laminate", "striped_cloth"};
  const size_t kind = rng.index(5);
  w.env.table_texture = kind_names[kind];
  const double distance = rng.uniform(config.camera_distance_min_m, config.camera_distance_max_m);
  w.env.head_W = Eigen::Vector3d(0.0, rng.uniform(-0.05, 0.05), 1.25);
  const double dz = w.env.head_W.z() - w.env.table_center_W.z();
  const double dx = std::sqrt(std::max(0.01, distance * distance - dz * dz));
  const double bearing = rng.uniform(-0.12, 0.12);
  w.env.heap_center_W = Eigen::Vector3d(w.env.head_W.x() + dx * std::cos(bearing),
                                        w.env.head_W.y() + dx * std::sin(bearing),
                                        w.env.table_center_W.z());
  const double light_az = rng.uniform(-M_PI, M_PI), light_el = rng.uniform(0.9, 1.4);
  w.env.light_dir_W = -Eigen::Vector3d(std::cos(light_el) * std::cos(light_az),
                                       std::cos(light_el) * std::sin(light_az), std::sin(light_el));
  w.env.light_intensity = rng.uniform(0.45, 0.85);

  // Calibration error: a fixed translation and rotation about random axes, exact in size.
  auto randomUnit = [&rng]() {
    Eigen::Vector3d v(rng.normal(), rng.normal(), rng.normal());
    return v.norm() > 1e-9 ? Eigen::Vector3d(v.normalized()) : Eigen::Vector3d::UnitX();
  };
  w.calibration.translation() = config.calibration_error_m * randomUnit();
  w.calibration.linear() =
      Eigen::AngleAxisd(config.calibration_error_deg * M_PI / 180.0, randomUnit()).toRotationMatrix();
  if (config.calibration_seed != 0) {
    // Its own stream: the scene's draws above and below stay those of `seed`.
    Rng cal(config.calibration_seed);
    auto unit = [&cal]() {
      Eigen::Vector3d v(cal.normal(), cal.normal(), cal.normal());
      return v.norm() > 1e-9 ? Eigen::Vector3d(v.normalized()) : Eigen::Vector3d::UnitX();
    };
    w.calibration.translation() = config.calibration_error_m * unit();
    w.calibration.linear() =
        Eigen::AngleAxisd(config.calibration_error_deg * M_PI / 180.0, unit()).toRotationMatrix();
  }

  // Textures for the environment, written next to the generated MJCF.
  w.temp_dir = makeTempDir();
  Rng tex_rng = rng.split();
  writePng(w.temp_dir / "table.png", makeTableTexture(kinds[kind], tex_rng, 1024));
  writePng(w.temp_dir / "wall.png", makeBackgroundTexture(tex_rng, 1024));
  writePng(w.temp_dir / "floor.png", makeTableTexture(TableTexture::kSpeckledLaminate, tex_rng, 512));

  MjcfInputs in;
  in.objects = w.assets;
  in.env = w.env;
  in.hand = w.hand;
  in.table_texture = w.temp_dir / "table.png";
  in.wall_texture = w.temp_dir / "wall.png";
  in.floor_texture = w.temp_dir / "floor.png";
  w.mjcf = buildSceneMjcf(in);
  const fs::path xml = w.temp_dir / "scene.xml";
  std::ofstream(xml) << w.mjcf;

  w.warnings_at_start = g_warnings.load();
  char error[1024] = {0};
  w.m = mj_loadXML(xml.c_str(), nullptr, error, sizeof(error));
  NUDGE_CHECK(w.m != nullptr, "MuJoCo could not load the scene: ", error);
  NUDGE_CHECK(error[0] == 0 && g_warnings.load() == w.warnings_at_start,
              "MuJoCo warned while loading the scene: ", error[0] ? error : g_last_warning.c_str());
  w.d = mj_makeData(w.m);

  // Look up every index once.
  auto id = [&](int type, const std::string& name) {
    const int i = mj_name2id(w.m, type, name.c_str());
    NUDGE_CHECK(i >= 0, "scene model lacks '", name, "'");
    return i;
  };
  const char* hand_joints[6] = {"hand_x", "hand_y", "hand_z", "hand_yaw", "hand_pitch", "hand_roll"};
  for (int i = 0; i < 6; ++i) {
    const int j = id(mjOBJ_JOINT, hand_joints[i]);
    w.hand_qpos[i] = w.m->jnt_qposadr[j];
    w.hand_dof[i] = w.m->jnt_dofadr[j];
    w.hand_act[i] = id(mjOBJ_ACTUATOR, std::string(hand_joints[i]) + "_servo");
  }
  const char* jaws[2] = {"jaw_thumb", "jaw_finger"};
  for (int j = 0; j < 2; ++j) {
    const int jt = id(mjOBJ_JOINT, jaws[j]);
    w.jaw_qpos[j] = w.m->jnt_qposadr[jt];
    w.jaw_dof[j] = w.m->jnt_dofadr[jt];
    w.jaw_act[j] = id(mjOBJ_ACTUATOR, std::string(jaws[j]) + "_servo");
  }
  w.gripper_body = id(mjOBJ_BODY, "gripper");
  // The hand: every body at or below the one that carries its joints.
  const int hand_root = w.m->jnt_bodyid[id(mjOBJ_JOINT, hand_joints[0])];
  w.hand_geom.assign(static_cast<size_t>(w.m->ngeom), 0);
  for (int g = 0; g < w.m->ngeom; ++g)
    for (int b = w.m->geom_bodyid[g]; b > 0; b = w.m->body_parentid[b])
      if (b == hand_root) {
        w.hand_geom[static_cast<size_t>(g)] = 1;
        break;
      }
  w.ft_force = w.m->sensor_adr[id(mjOBJ_SENSOR, "wrist_force")];
  w.ft_torque = w.m->sensor_adr[id(mjOBJ_SENSOR, "wrist_torque")];
  w.ft_site = id(mjOBJ_SITE, "wrist_ft");
  w.head_mocap = w.m->body_mocapid[id(mjOBJ_BODY, "head_camera")];
  w.cam_left = id(mjOBJ_CAMERA, "left");
  w.cam_right = id(mjOBJ_CAMERA, "right");
  w.table_geom = id(mjOBJ_GEOM, "table_top");
  w.geom_instance.assign(w.m->ngeom, 0);
  for (size_t k = 0; k < w.assets.size(); ++k) {
    const int body = id(mjOBJ_BODY, objectBodyName(static_cast<int>(k)));
    const int joint = w.m->body_jntadr[body];
    w.object_body.push_back(body);
    w.object_qpos.push_back(w.m->jnt_qposadr[joint]);
    w.object_dof.push_back(w.m->jnt_dofadr[joint]);
    for (int g = 0; g < w.m->ngeom; ++g)
      if (w.m->geom_bodyid[g] == body) w.geom_instance[g] = static_cast<int>(k) + 1;
  }

  // Initial state: hand parked, head looking at the heap, every object parked on the floor.
  mj_resetData(w.m, w.d);
  w.lookAt(w.env.heap_center_W + Eigen::Vector3d(0, 0, 0.05), &w.pan_target, &w.tilt_target);
  w.pan = w.pan_target;
  w.tilt = w.tilt_target;
  w.applyHead();
  world->resetHand(w.env.hand_park_W * w.calibration.inverse());
  w.on_table.assign(w.assets.size(), false);
  for (size_t k = 0; k < w.assets.size(); ++k) w.setObjectPose(static_cast<int>(k), w.parkingPose(static_cast<int>(k)));
  mj_forward(w.m, w.d);

  if (!config.build_layout) {
    // Objects stay parked.
  } else if (config.layout == Layout::kHeap) {
    w.buildHeap();
  } else {
    w.buildSpread();
  }
  for (int k = 0; k < static_cast<int>(w.assets.size()); ++k) {
    double ang = 0;
    if (w.on_table[k]) w.settle.max_speed_m_per_s = std::max(w.settle.max_speed_m_per_s, w.objectSpeed(k, &ang));
  }
  w.settle.sim_time_s = w.d->time;
  w.parked.assign(w.assets.size(), 0);
  for (int k = 0; k < static_cast<int>(w.assets.size()); ++k) w.parked[k] = !w.on_table[k];
  w.park_fallen = true;
  return world;
}

// ---- building the heap ----------------------------------------------------------------------

void World::Impl::dropUntilSettled(int k, const std::function<Eigen::Isometry3d(int)>& pose) {
  constexpr int kMaxAttempts = 4;
  std::vector<int> dropped;
  for (int i = 0; i < static_cast<int>(assets.size()); ++i)
    if (on_table[i] || i == k) dropped.push_back(i);
  for (int attempt = 0; attempt < kMaxAttempts; ++attempt) {
    setObjectPose(k, pose(attempt));
    mj_forward(m, d);
    ++settle.drops;
    if (attempt > 0) ++settle.redrops;
    const bool still = waitSettled(4.0, dropped);
    if (still && onTable(k)) {
      on_table[k] = true;
      return;
    }
    // Off the table or still moving after 4 s: take it away and drop it again elsewhere.
    setObjectPose(k, parkingPose(k));
    mj_forward(m, d);
  }
  settle.removed.push_back(assets[k].id);
}

void World::Impl::buildHeap() {
  // Dropped one after another onto the same spot, each from just above the current heap, in a
  // random orientation: they end up touching, leaning on and lying on each other (§6.1).
  for (int k = 0; k < static_cast<int>(assets.size()); ++k) {
    Rng rng = scene_rng.split();
    dropUntilSettled(k, [&](int attempt) {
      const double r = 0.035 + 0.02 * attempt, a = rng.uniform(0, 2 * M_PI);
      const Eigen::Vector3d xy = env.heap_center_W +
                                 rng.uniform(0.0, r) * Eigen::Vector3d(std::cos(a), std::sin(a), 0);
      double top = env.table_center_W.z();
      for (int i = 0; i < static_cast<int>(assets.size()); ++i) {
        if (!on_table[i]) continue;
        double zmin = 0, zmax = 0;
        objectZRange(i, &zmin, &zmax);
        top = std::max(top, zmax);
      }
      Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
      // Half the objects upright (their scanned resting pose), half in a random orientation.
      X.linear() = rng.uniform() < 0.5
                       ? Eigen::AngleAxisd(rng.uniform(-M_PI, M_PI), Eigen::Vector3d::UnitZ())
                             .toRotationMatrix()
                       : randomRotation(rng).toRotationMatrix();
      const Eigen::Vector3d c = 0.5 * (assets[k].bbox_min + assets[k].bbox_max);
      const Eigen::Vector3d drop(xy.x(), xy.y(), top + assets[k].radius() + 0.01);
      X.translation() = drop - X.linear() * c;
      return X;
    });
  }
  // Let the whole heap come to rest, then re-drop anything that slid off meanwhile.
  std::vector<int> all;
  for (int k = 0; k < static_cast<int>(assets.size()); ++k)
    if (on_table[k]) all.push_back(k);
  waitSettled(3.0, all);
  for (int k : all) {
    if (onTable(k)) continue;
    on_table[k] = false;
    Rng rng = scene_rng.split();
    dropUntilSettled(k, [&](int) {
      Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
      const Eigen::Vector3d c = 0.5 * (assets[k].bbox_min + assets[k].bbox_max);
      X.translation() = env.heap_center_W + Eigen::Vector3d(rng.uniform(-0.08, 0.08),
                                                            rng.uniform(-0.08, 0.08),
                                                            0.02 - assets[k].bbox_min.z()) -
                        Eigen::Vector3d(c.x(), c.y(), 0);
      return X;
    });
  }
}

void World::Impl::buildSpread() {
  // Upright, apart from each other (free-standing objects, §6.3.2): positions on a jittered
  // ring around the heap centre with at least 4 cm between bounding circles.
  std::vector<Eigen::Vector3d> placed;
  std::vector<double> radii;
  for (int k = 0; k < static_cast<int>(assets.size()); ++k) {
    Rng rng = scene_rng.split();
    const Eigen::Vector3d ext = assets[k].extent();
    const double r = 0.5 * std::hypot(ext.x(), ext.y());
    Eigen::Vector3d p = env.heap_center_W;
    for (int tries = 0; tries < 200; ++tries) {
      p = env.heap_center_W + Eigen::Vector3d(rng.uniform(-0.22, 0.22), rng.uniform(-0.28, 0.28), 0);
      bool free = true;
      for (size_t i = 0; i < placed.size(); ++i)
        if ((placed[i] - p).head<2>().norm() < radii[i] + r + 0.04) free = false;
      if (free) break;
    }
    placed.push_back(p);
    radii.push_back(r);
    dropUntilSettled(k, [&, p](int attempt) {
      Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
      X.linear() = Eigen::AngleAxisd(rng.uniform(-M_PI, M_PI), Eigen::Vector3d::UnitZ()).toRotationMatrix();
      const Eigen::Vector3d c = 0.5 * (assets[k].bbox_min + assets[k].bbox_max);
      const Eigen::Vector3d target(p.x(), p.y(), env.table_center_W.z() + 0.005 - assets[k].bbox_min.z());
      X.translation() = target - X.linear() * Eigen::Vector3d(c.x(), c.y(), 0);
      return X;
    });
  }
}

// ---- public interface -----------------------------------------------------------------------

const SceneConfig& World::config() const { return impl_->config; }
const Environment& World::environment() const { return impl_->env; }
const SettleReport& World::settleReport() const { return impl_->settle; }
const robot::HandGeometry& World::handGeometry() const { return impl_->hand; }
const std::string& World::mjcf() const { return impl_->mjcf; }
double World::time() const { return impl_->d->time; }
double World::timestep() const { return impl_->m->opt.timestep; }
void World::step(int n) { impl_->step(n); }

bool World::settle(double max_s) {
  std::vector<int> all;
  for (int k = 0; k < static_cast<int>(impl_->assets.size()); ++k)
    if (impl_->on_table[k]) all.push_back(k);
  return impl_->waitSettled(max_s, all);
}

CameraModel World::cameraModel() const {
  const Impl& w = *impl_;
  CameraModel c;
  c.width = w.m->vis.global.offwidth;
  c.height = w.m->vis.global.offheight;
  // MuJoCo's symmetric frustum: fy = (h/2) / tan(fovy/2), square pixels, principal point at the
  // image centre, which is ((w-1)/2, (h-1)/2) with pixel (0,0) at the top-left pixel's centre.
  const double fovy = w.m->cam_fovy[w.cam_left] * M_PI / 180.0;
  c.fy = 0.5 * c.height / std::tan(0.5 * fovy);
  c.fx = c.fy;
  c.cx = 0.5 * (c.width - 1);
  c.cy = 0.5 * (c.height - 1);
  return c;
}

Eigen::Isometry3d World::cameraPose() const {
  const Impl& w = *impl_;
  return w.headCameraPose(w.pan, w.tilt);
}

void World::renderIdeal(int camera, cv::Mat* color_bgr, cv::Mat* depth_m) {
  Impl& w = *impl_;
  mj_forward(w.m, w.d);
  w.render().render(w.d, camera == 0 ? w.cam_left : w.cam_right, color_bgr, depth_m);
}

RgbdFrame World::captureFrame() {
  Impl& w = *impl_;
  RgbdFrame f;
  f.camera = cameraModel();
  f.X_WC = cameraPose();
  f.stamp_s = w.d->time;
  cv::Mat color, depth;
  renderIdeal(0, &color, &depth);
  // Rendering samples each pixel once, at its centre (no multisampling, so that depth, colour
  // and instance ids are registered exactly); a real lens blurs edges over about a pixel.
  auto lens = [](const cv::Mat& in) {
    cv::Mat out;
    cv::GaussianBlur(in, out, cv::Size(3, 3), 0.6);
    return out;
  };
  if (!w.config.sensor_noise) {
    f.color = color;
    f.depth_m = depth;
    return f;
  }
  f.color = applyColorNoise(lens(color), ColorNoiseConfig{}, w.sensor_rng);
  if (w.config.depth == DepthMode::kRgbd) {
    f.depth_m = simulateRgbdDepth(depth, f.camera, RgbdDepthConfig{}, w.sensor_rng);
  } else {
    cv::Mat right;
    renderIdeal(1, &right, nullptr);
    right = applyColorNoise(lens(right), ColorNoiseConfig{}, w.sensor_rng);
    f.depth_m = stereoDepth(f.color, right, f.camera, StereoConfig{});
  }
  return f;
}

std::vector<GroundTruthObject> World::objects() const {
  const Impl& w = *impl_;
  std::vector<GroundTruthObject> out;
  for (size_t k = 0; k < w.assets.size(); ++k) {
    GroundTruthObject o;
    o.instance = static_cast<int>(k) + 1;
    o.asset = w.assets[k];
    o.X_WO = w.objectPose(static_cast<int>(k));
    o.lowest_z_W = w.objectLowestZ(static_cast<int>(k));
    o.on_table = w.on_table[k] && w.onTable(static_cast<int>(k));
    out.push_back(o);
  }
  return out;
}

cv::Mat World::renderInstances() {
  Impl& w = *impl_;
  mj_forward(w.m, w.d);
  const cv::Mat ids = w.render().renderGeomIds(w.d, w.cam_left);
  cv::Mat out(ids.size(), CV_16UC1);
  for (int y = 0; y < ids.rows; ++y)
    for (int x = 0; x < ids.cols; ++x) {
      const int g = ids.at<int>(y, x);
      out.at<uint16_t>(y, x) = static_cast<uint16_t>(g >= 0 ? w.geom_instance[g] : 0);
    }
  return out;
}

Eigen::Isometry3d World::trueHandPose() const { return bodyPose(impl_->d, impl_->gripper_body); }
Eigen::Isometry3d World::calibrationError() const { return impl_->calibration; }

void World::setObjectPose(int instance, const Eigen::Isometry3d& X_WO) {
  Impl& w = *impl_;
  NUDGE_CHECK(instance >= 1 && instance <= static_cast<int>(w.assets.size()),
              "no object with instance ", instance);
  w.setObjectPose(instance - 1, X_WO);
  if (!w.parked.empty()) w.parked[instance - 1] = 0;  // in play again (parked anew if it falls)
  mj_forward(w.m, w.d);
}

std::vector<int> World::objectsTouchingHand() const {
  const Impl& w = *impl_;
  std::vector<int> touching;
  for (int i = 0; i < w.d->ncon; ++i) {
    const mjContact& c = w.d->contact[i];
    for (const auto& [a, b] : {std::pair{c.geom1, c.geom2}, std::pair{c.geom2, c.geom1}})
      if (w.hand_geom[static_cast<size_t>(a)] && w.geom_instance[static_cast<size_t>(b)] > 0)
        touching.push_back(w.geom_instance[static_cast<size_t>(b)]);
  }
  std::sort(touching.begin(), touching.end());
  touching.erase(std::unique(touching.begin(), touching.end()), touching.end());
  return touching;
}

int World::warningCount() const { return g_warnings.load() - impl_->warnings_at_start; }

void World::setHandTarget(const Eigen::Isometry3d& X_WG_true) {
  Impl& w = *impl_;
  // The gripper frame G is the hand body rotated by pi about x (fingers down at zero angles).
  const Eigen::Matrix3d R_WH =
      X_WG_true.linear() * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  Eigen::Vector3d current;
  for (int i = 0; i < 3; ++i) current[i] = w.d->qpos[w.hand_qpos[3 + i]];
  w.hand_target_xyz = X_WG_true.translation();
  w.hand_target_rpy = eulerZyx(R_WH, current);
}

void World::resetHand(const Eigen::Isometry3d& X_WG_true) {
  Impl& w = *impl_;
  setHandTarget(X_WG_true);
  for (int i = 0; i < 3; ++i) w.d->qpos[w.hand_qpos[i]] = w.hand_target_xyz[i];
  for (int i = 0; i < 3; ++i) w.d->qpos[w.hand_qpos[3 + i]] = w.hand_target_rpy[i];
  for (int i = 0; i < 6; ++i) w.d->qvel[w.hand_dof[i]] = 0;
  for (int j = 0; j < 2; ++j) w.d->qpos[w.jaw_qpos[j]] = 0.5 * w.jaw_target;
  mj_forward(w.m, w.d);
}

void World::setGripperTarget(double width_m) {
  impl_->jaw_target = std::clamp(width_m, 0.0, impl_->hand.max_width_m);
}

double World::gripperWidth() const {
  return impl_->d->qpos[impl_->jaw_qpos[0]] + impl_->d->qpos[impl_->jaw_qpos[1]];
}

void World::wristWrench(Eigen::Vector3d* force_W, Eigen::Vector3d* torque_W) const {
  const Impl& w = *impl_;
  // MuJoCo's force/torque sensors report in the site frame; rotate into the world.
  Eigen::Matrix3d R;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R(r, c) = w.d->site_xmat[9 * w.ft_site + 3 * r + c];
  const Eigen::Vector3d f(w.d->sensordata[w.ft_force], w.d->sensordata[w.ft_force + 1],
                          w.d->sensordata[w.ft_force + 2]);
  const Eigen::Vector3d t(w.d->sensordata[w.ft_torque], w.d->sensordata[w.ft_torque + 1],
                          w.d->sensordata[w.ft_torque + 2]);
  *force_W = R * f;
  *torque_W = R * t;
}

void World::setHeadTarget(double pan_rad, double tilt_rad) {
  impl_->pan_target = std::clamp(pan_rad, -1.5, 1.5);
  impl_->tilt_target = std::clamp(tilt_rad, -0.2, 1.3);
}

void World::headAngles(double* pan_rad, double* tilt_rad) const {
  *pan_rad = impl_->pan;
  *tilt_rad = impl_->tilt;
}

void World::lookAtAngles(const Eigen::Vector3d& p_W, double* pan_rad, double* tilt_rad) const {
  impl_->lookAt(p_W, pan_rad, tilt_rad);
}

}  // namespace nudge::sim
