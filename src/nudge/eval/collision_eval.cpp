#include "nudge/eval/collision_eval.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <sstream>
#include <utility>

#include "nudge/core/check.hpp"
#include "nudge/core/json_io.hpp"

namespace nudge::eval {

namespace {

using robot::MonitorResult;
using robot::MonitorStatus;

sim::GroundTruthObject findObject(const sim::World& world, int instance) {
  for (const sim::GroundTruthObject& o : world.objects())
    if (o.instance == instance) return o;
  NUDGE_FAIL("collision eval: no object with instance ", instance);
}

Eigen::Vector3d boxCentreW(const sim::GroundTruthObject& o) {
  return o.X_WO * (0.5 * (o.asset.bbox_min + o.asset.bbox_max));
}

/// Half-extent of the object's rotated bounding box along unit direction u [m].
double halfExtentAlong(const sim::GroundTruthObject& o, const Eigen::Vector3d& u) {
  const Eigen::Vector3d half = 0.5 * o.asset.extent();
  const Eigen::Matrix3d R = o.X_WO.linear();
  double h = 0;
  for (int i = 0; i < 3; ++i) h += std::abs(R.col(i).dot(u)) * half[i];
  return h;
}

/// Top of the object's rotated bounding box [m].
double topZ(const sim::GroundTruthObject& o) {
  return boxCentreW(o).z() + halfExtentAlong(o, Eigen::Vector3d::UnitZ());
}

/// Largest extent of the object's rotated bounding box, axis-aligned in W [m].
double largestExtent(const sim::GroundTruthObject& o) {
  double e = 0;
  for (int k = 0; k < 3; ++k) e = std::max(e, 2.0 * halfExtentAlong(o, Eigen::Vector3d::Unit(k)));
  return e;
}

/// The monitor's frame-rate figures.
struct Timing {
  int frames = 0;
  double tracker = 0, flow = 0, detect = 0, total = 0;
  void add(const MonitorResult& r) {
    if (r.status != MonitorStatus::kOk && r.status != MonitorStatus::kHandNotInView) return;
    ++frames;
    tracker += r.ms.tracker_ms;
    flow += r.ms.flow_ms;
    detect += r.ms.detect_ms;
    total += r.ms.total_ms;
  }
};

/// Shared approach: see approachBeside(); head_pan/tilt turn the head during the move.
HandBesideObject approach(sim::World& world, sim::SimRobot& robot, robot::CollisionMonitor& monitor,
                          int instance, double gap_m, double width_m, int facing_jaw,
                          double approach_m, double speed_m_per_s, double frame_period_s,
                          double head_pan_rad, double head_tilt_rad,
                          std::vector<MonitorResult>* results,
                          const CollisionEvalFrameObserver* observer = nullptr,
                          const char* phase_name = "", std::uint64_t seed = 0,
                          bool window_from_object = false,
                          std::vector<double>* moved_m = nullptr,
                          std::vector<char>* touching = nullptr) {
  const sim::GroundTruthObject o = findObject(world, instance);
  if (window_from_object) monitor.setObjectExtent(largestExtent(o));
  const robot::HandGeometry& hand = world.handGeometry();
  const Eigen::Vector3d c = boxCentreW(o);
  // The side of the object perpendicular to the view (hand and object do not hide each other),
  // on the side with more room to the other objects.
  Eigen::Vector3d view = c - world.cameraPose().translation();
  view.z() = 0;
  view.normalize();
  Eigen::Vector3d s = Eigen::Vector3d::UnitZ().cross(view).normalized();
  auto room = [&](const Eigen::Vector3d& side) {
    double nearest = std::numeric_limits<double>::infinity();
    for (const sim::GroundTruthObject& other : world.objects()) {
      if (other.instance == instance || !other.on_table) continue;
      const Eigen::Vector3d p = c + side * 0.15;
      nearest = std::min(nearest, (boxCentreW(other) - p).head<2>().norm() - other.asset.radius());
    }
    return nearest;
  };
  if (room(-s) > room(s)) s = -s;

  // Fingers down, closing axis along s; the facing jaw on the object's side.
  Eigen::Isometry3d X_WG = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d z_G = -Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d y_G = facing_jaw == 1 ? Eigen::Vector3d(-s) : s;
  X_WG.linear().col(0) = y_G.cross(z_G);
  X_WG.linear().col(1) = y_G;
  X_WG.linear().col(2) = z_G;
  const double table_z = world.environment().table_center_W.z();
  // Pads 2 cm above the table at least; on a tall object 7 cm below its top, so that the palm
  // (9.6 cm above the pad centres, reaching further sideways than the pads) stays above it.
  const double gz = std::max(table_z + 0.02, std::min(c.z(), topZ(o) - 0.07));
  const double offset = halfExtentAlong(o, s) + gap_m + 0.5 * width_m + 2.0 * hand.fingertip_half_m.y();
  Eigen::Vector3d g = c + s * offset;
  g.z() = gz;
  X_WG.translation() = g + s * approach_m;

  world.setGripperTarget(width_m);
  world.resetHand(X_WG);
  double pan = 0, tilt = 0;
  world.lookAtAngles(0.5 * (g + c), &pan, &tilt);
  world.setHeadTarget(pan, tilt);
  world.step(500);  // 2 s: head and jaws settle

  // Move in by approach_m (believed target = true target * E, SimRobot's convention).
  robot::LinearMove move;
  Eigen::Isometry3d X_WG_end = X_WG;
  X_WG_end.translation() = g;
  move.X_WG_target = X_WG_end * world.calibrationError();
  move.speed_m_per_s = speed_m_per_s;
  monitor.reset();
  // Truth for the false-positive count: how far any object has moved since the move began.
  std::vector<Eigen::Vector3d> start;
  if (moved_m != nullptr)
    for (const sim::GroundTruthObject& other : world.objects())
      start.push_back(other.X_WO.translation());
  const double t0 = world.time();
  const double duration = approach_m / speed_m_per_s;
  int phase = 0;
  robot.moveLinear(
      move,
      [&](const robot::Proprioception& p) {
        if (head_pan_rad != 0 || head_tilt_rad != 0) {
          // Head out to +amplitude at the start, to -amplitude from the middle of the move.
          const int want = (p.time_s - t0) < 0.5 * duration ? 1 : 2;
          if (want != phase) {
            phase = want;
            const double sgn = phase == 1 ? 1.0 : -1.0;
            world.setHeadTarget(pan + sgn * head_pan_rad, tilt + sgn * head_tilt_rad);
          }
        }
        const RgbdFrame frame = world.captureFrame();
        const MonitorResult r = monitor.update(frame, p);
        if (observer != nullptr && *observer) (*observer)(phase_name, seed, frame, r);
        if (results != nullptr) results->push_back(r);
        if (moved_m != nullptr) {
          // One snapshot per frame (objects() keeps its order), not one per object.
          const std::vector<sim::GroundTruthObject> now = world.objects();
          double moved = 0;
          for (std::size_t j = 0; j < start.size() && j < now.size(); ++j)
            moved = std::max(moved, (now[j].X_WO.translation() - start[j]).norm());
          moved_m->push_back(moved);
        }
        if (touching != nullptr) touching->push_back(!world.objectsTouchingHand().empty());
        return true;
      },
      frame_period_s);
  if (head_pan_rad != 0 || head_tilt_rad != 0) world.setHeadTarget(pan, tilt);

  HandBesideObject setup;
  setup.instance = instance;
  setup.side_W = s;
  setup.gap_m = gap_m;
  setup.width_m = width_m;
  setup.facing_jaw = facing_jaw;
  setup.X_WO = findObject(world, instance).X_WO;
  setup.object_id = o.asset.id;
  return setup;
}

}  // namespace

std::string CollisionEvalConfig::validate() const {
  std::ostringstream os;
  if (std::string e = monitor.validate(); !e.empty()) return "monitor: " + e;
  if (trials < 1) os << "trials = " << trials << " must be >= 1";
  else if (count < 1) os << "count = " << count << " must be >= 1";
  else if (!(gap_min_m > 0 && gap_max_m >= gap_min_m))
    os << "gap_min_m/gap_max_m = " << gap_min_m << "/" << gap_max_m << " must satisfy 0 < min <= max";
  else if (!(width_min_m > 0 && width_max_m >= width_min_m && width_max_m <= 0.1))
    os << "width_min_m/width_max_m = " << width_min_m << "/" << width_max_m
       << " must satisfy 0 < min <= max <= 0.1";
  else if (!(settle_approach_m > 0)) os << "settle_approach_m = " << settle_approach_m << " must be > 0";
  else if (!(approach_speed_m_per_s > 0))
    os << "approach_speed_m_per_s = " << approach_speed_m_per_s << " must be > 0";
  else if (approaches_per_trial < 0) os << "approaches_per_trial = " << approaches_per_trial << " must be >= 0";
  else if (pushes_per_trial < 0) os << "pushes_per_trial = " << pushes_per_trial << " must be >= 0";
  else if (!(fp_approach_m > 0 && fp_gap_min_m > 0 && fp_gap_max_m >= fp_gap_min_m))
    os << "fp_approach_m/fp_gap_min_m/fp_gap_max_m = " << fp_approach_m << "/" << fp_gap_min_m << "/"
       << fp_gap_max_m << " must be > 0 with min <= max";
  else if (!(frame_period_s > 0)) os << "frame_period_s = " << frame_period_s << " must be > 0";
  else if (!(angle_displacement_mm > 0))
    os << "angle_displacement_mm = " << angle_displacement_mm << " must be > 0";
  else if (!(push_beyond_contact_m > 0 && pushed_min_m > 0))
    os << "push_beyond_contact_m/pushed_min_m must be > 0";
  else if (!(contact_moved_m > 0 && std::isfinite(contact_moved_m)))
    os << "contact_moved_m = " << contact_moved_m << " must be finite and > 0";
  else if (confirm_frames < 1)
    os << "confirm_frames = " << confirm_frames << " must be >= 1";
  for (double d : displacements_mm)
    if (os.tellp() == 0 && !(d > 0)) os << "displacements_mm holds " << d << ", must be > 0";
  for (double a : angles_deg)
    if (os.tellp() == 0 && !(a >= 0 && a <= 90)) os << "angles_deg holds " << a << ", must be in [0, 90]";
  return os.str();
}

HandBesideObject approachBeside(sim::World& world, sim::SimRobot& robot,
                                robot::CollisionMonitor& monitor, int instance, double gap_m,
                                double width_m, int facing_jaw, double approach_m,
                                double speed_m_per_s, double frame_period_s,
                                std::vector<MonitorResult>* results) {
  return approach(world, robot, monitor, instance, gap_m, width_m, facing_jaw, approach_m,
                  speed_m_per_s, frame_period_s, 0.0, 0.0, results);
}

MonitorResult displaceAndCheck(sim::World& world, sim::SimRobot& robot,
                               robot::CollisionMonitor& monitor, const HandBesideObject& setup,
                               const Eigen::Vector3d& d_W, RgbdFrame* displaced_frame) {
  monitor.update(world.captureFrame(), robot.sense());  // a static frame: the base of the flow
  Eigen::Isometry3d X = setup.X_WO;
  X.translation() += d_W;
  world.setObjectPose(setup.instance, X);
  const RgbdFrame frame = world.captureFrame();
  const MonitorResult r = monitor.update(frame, robot.sense());
  if (displaced_frame != nullptr) *displaced_frame = frame;
  world.setObjectPose(setup.instance, setup.X_WO);
  monitor.update(world.captureFrame(), robot.sense());  // the move back, not scored
  return r;
}

CollisionEvalResult evaluateCollision(const CollisionEvalConfig& config,
                                      const CollisionEvalProgress& progress) {
  if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL("CollisionEvalConfig: ", e);
  CollisionEvalResult result;
  Timing timing;
  std::vector<int> disp_hits(config.displacements_mm.size(), 0);
  std::vector<int> angle_hits(config.angles_deg.size(), 0);
  int detected_total = 0, jaw_correct_total = 0;
  int fp_approaches = 0, fp_confirmed = 0;

  for (int k = 0; k < config.trials; ++k) {
    const std::uint64_t seed = config.seed + static_cast<std::uint64_t>(k);
    sim::SceneConfig sc;
    sc.seed = seed;
    sc.objects_dir = config.objects_dir;
    sc.count = config.count;
    sc.layout = sim::Layout::kSpread;
    std::unique_ptr<sim::World> world = sim::World::create(sc);
    sim::SimRobot robot(*world);
    robot::CollisionMonitor monitor(world->handGeometry(), config.monitor);
    Rng rng(seed * 7919 + 17);
    std::vector<int> on_table;
    for (const sim::GroundTruthObject& o : world->objects())
      if (o.on_table) on_table.push_back(o.instance);
    NUDGE_CHECK(!on_table.empty(), "collision eval: scene ", seed, " has no object on the table");
    auto pick = [&]() { return on_table[rng.index(on_table.size())]; };
    auto record = [&](std::vector<MonitorResult>& rs) {
      for (const MonitorResult& r : rs) timing.add(r);
    };
    int det = 0, trials_here = 0;

    // (a), (b): displacements next to the hand.
    if (config.run_sensitivity || config.run_angle) {
      const int instance = pick();
      const int jaw = static_cast<int>(rng.index(2));
      std::vector<MonitorResult> rs;
      const HandBesideObject setup =
          approach(*world, robot, monitor, instance, rng.uniform(config.gap_min_m, config.gap_max_m),
                   rng.uniform(config.width_min_m, config.width_max_m), jaw, config.settle_approach_m,
                   config.approach_speed_m_per_s, config.frame_period_s, 0, 0, &rs,
                   &config.frame_observer, "settle", seed, config.window_from_object);
      record(rs);
      const Eigen::Isometry3d X_WC = world->cameraPose();
      const Eigen::Vector3d z_C = X_WC.linear().col(2);
      Eigen::Vector3d away = -setup.side_W;  // horizontal, away from the hand
      Eigen::Vector3d u = away - away.dot(z_C) * z_C;  // in the image plane
      u.normalize();
      auto run = [&](const std::string& kind, double value, const Eigen::Vector3d& d_W) {
        RgbdFrame frame;
        const MonitorResult r = displaceAndCheck(*world, robot, monitor, setup, d_W, &frame);
        if (config.frame_observer) config.frame_observer("displacement", seed, frame, r);
        timing.add(r);
        DisplacementTrial t;
        t.trial = k;
        t.seed = seed;
        t.object_id = setup.object_id;
        t.kind = kind;
        t.value = value;
        t.detected = r.detection.vision_collision;
        t.facing_jaw = setup.facing_jaw;
        t.colliding_jaw = r.colliding_jaw;
        t.jaw_correct = t.detected && r.colliding_jaw == setup.facing_jaw;
        t.status = robot::toString(r.status);
        t.message = r.message;
        if (t.detected) {
          ++detected_total;
          ++det;
          if (t.jaw_correct) ++jaw_correct_total;
        }
        ++trials_here;
        result.displacement_trials.push_back(t);
        return t.detected;
      };
      if (config.run_sensitivity)
        for (std::size_t i = 0; i < config.displacements_mm.size(); ++i)
          if (run("displacement", config.displacements_mm[i], 1e-3 * config.displacements_mm[i] * away))
            ++disp_hits[i];
      if (config.run_angle)
        for (std::size_t i = 0; i < config.angles_deg.size(); ++i) {
          const double a = config.angles_deg[i] * M_PI / 180.0;
          // Towards the camera (-z_C) for the depth part: the object rises instead of sinking
          // into the table.
          const Eigen::Vector3d d = std::cos(a) * u - std::sin(a) * z_C;
          if (run("angle", config.angles_deg[i], 1e-3 * config.angle_displacement_mm * d)) ++angle_hits[i];
        }
    }

    // (c): approaches that stop short, the head moving.
    int fp_here = 0;
    if (config.run_false_positives)
      for (int a = 0; a < config.approaches_per_trial; ++a) {
        const int instance = pick();
        std::vector<MonitorResult> rs;
        std::vector<double> moved;
        std::vector<char> touching;
        const double pan = (rng.uniform() < 0.5 ? -1.0 : 1.0) * config.head_pan_rad;
        const double tilt = (rng.uniform() < 0.5 ? -1.0 : 1.0) * config.head_tilt_rad;
        const HandBesideObject setup = approach(
            *world, robot, monitor, instance, rng.uniform(config.fp_gap_min_m, config.fp_gap_max_m),
            rng.uniform(config.width_min_m, config.width_max_m), static_cast<int>(rng.index(2)),
            config.fp_approach_m, config.approach_speed_m_per_s, config.frame_period_s, pan, tilt, &rs,
            &config.frame_observer, "false_positive", seed, config.window_from_object, &moved,
            &touching);
        record(rs);
        MotionTrial t;
        t.trial = k;
        t.seed = seed;
        t.object_id = setup.object_id;
        t.frames = static_cast<int>(rs.size());
        // A detection is false until the hand touches an object or one has moved (truth); an
        // approach that does (a palm brushing a tall object, a pad a rotated box's corner) is a
        // contact from then on, counted as such.
        bool contact = false;
        int run = 0;
        for (std::size_t i = 0; i < rs.size(); ++i) {
          const MonitorResult& r = rs[i];
          contact = contact || touching[i] || moved[i] >= config.contact_moved_m;
          t.object_moved_m = std::max(t.object_moved_m, moved[i]);
          t.touched = t.touched || contact;
          if (contact) continue;
          run = r.detection.vision_collision ? run + 1 : 0;
          t.longest_vision_run = std::max(t.longest_vision_run, run);
          if (r.detection.vision_collision) {
            ++t.vision_frames;
            if (t.message.empty()) t.message = r.message;
          }
          if (r.wrist_force_n > config.monitor.detector.ft_threshold_n) ++t.ft_frames;
        }
        if (t.touched) ++result.approaches_with_contact;
        t.any_detection = t.vision_frames > 0 || t.ft_frames > 0;
        if (t.any_detection) {
          ++fp_approaches;
          ++fp_here;
        }
        if (t.ft_frames > 0 || t.longest_vision_run >= config.confirm_frames) ++fp_confirmed;
        result.approaches.push_back(t);
      }

    // (d): light pushes: does the F/T sensor miss them, does vision catch them?
    int pushes_missed_here = 0, caught_here = 0;
    if (config.run_pushes)
      for (int p = 0; p < config.pushes_per_trial; ++p) {
        const int instance = pick();
        const HandBesideObject setup = approach(
            *world, robot, monitor, instance, rng.uniform(config.gap_min_m, config.gap_max_m),
            rng.uniform(config.width_min_m, config.width_max_m), static_cast<int>(rng.index(2)),
            config.settle_approach_m, config.approach_speed_m_per_s, config.frame_period_s, 0, 0,
            nullptr, &config.frame_observer, "settle", seed, config.window_from_object);
        const robot::Proprioception start = robot.sense();
        robot::LinearMove push;
        push.X_WG_target = start.X_WG;
        push.X_WG_target.translation() -= setup.side_W * (setup.gap_m + config.push_beyond_contact_m);
        push.speed_m_per_s = config.approach_speed_m_per_s;
        MotionTrial t;
        t.trial = k;
        t.seed = seed;
        t.object_id = setup.object_id;
        const Eigen::Vector3d p0 = setup.X_WO.translation();
        robot.moveLinear(
            push,
            [&](const robot::Proprioception& pr) {
              const RgbdFrame frame = world->captureFrame();
              const MonitorResult r = monitor.update(frame, pr);
              if (config.frame_observer) config.frame_observer("push", seed, frame, r);
              timing.add(r);
              ++t.frames;
              const double moved = (findObject(*world, instance).X_WO.translation() - p0).norm();
              t.peak_force_n = std::max(t.peak_force_n, r.wrist_force_n);
              if (r.wrist_force_n > config.monitor.detector.ft_threshold_n) ++t.ft_frames;
              if (r.detection.vision_collision) {
                ++t.vision_frames;
                // Caught only once the object has begun to move (0.5 mm: above settling jitter).
                if (moved > 0.0005) t.vision_caught = true;
              }
              return true;
            },
            config.frame_period_s);
        t.object_moved_m = (findObject(*world, instance).X_WO.translation() - p0).norm();
        t.any_detection = t.vision_frames > 0 || t.ft_frames > 0;
        t.ft_missed = t.object_moved_m > config.pushed_min_m && t.ft_frames == 0;
        char line[160];
        std::snprintf(line, sizeof line, "moved %.1f mm, peak force %.2f N, vision %d of %d frames",
                      1e3 * t.object_moved_m, t.peak_force_n, t.vision_frames, t.frames);
        t.message = line;
        ++result.pushes;
        if (t.ft_missed) {
          ++result.ft_missed;
          ++pushes_missed_here;
          if (t.vision_caught) {
            ++result.ft_missed_caught_by_vision;
            ++caught_here;
          }
        }
        result.push_trials.push_back(t);
        robot.wait(0.5);
      }
    NUDGE_CHECK(world->warningCount() == 0, "collision eval: MuJoCo warnings in scene ", seed);
    if (progress) {
      char line[240];
      std::snprintf(line, sizeof line,
                    "seed %llu: %d of %d displacements detected, %d of %d approaches with a false "
                    "detection, %d F/T-missed pushes (%d caught by vision)",
                    static_cast<unsigned long long>(seed), det, trials_here, fp_here,
                    config.run_false_positives ? config.approaches_per_trial : 0, pushes_missed_here,
                    caught_here);
      progress(k, config.trials, line);
    }
  }

  const double n = static_cast<double>(config.trials);
  for (std::size_t i = 0; i < config.displacements_mm.size() && config.run_sensitivity; ++i)
    result.displacement_rate.emplace_back(config.displacements_mm[i], disp_hits[i] / n);
  for (std::size_t i = 0; i < config.angles_deg.size() && config.run_angle; ++i)
    result.angle_rate.emplace_back(config.angles_deg[i], angle_hits[i] / n);
  result.jaw_accuracy = detected_total > 0 ? static_cast<double>(jaw_correct_total) / detected_total : 0.0;
  result.false_positive_rate =
      result.approaches.empty() ? 0.0 : static_cast<double>(fp_approaches) / result.approaches.size();
  result.false_positive_rate_confirmed =
      result.approaches.empty() ? 0.0 : static_cast<double>(fp_confirmed) / result.approaches.size();
  result.frames = timing.frames;
  if (timing.frames > 0) {
    const double f = timing.frames;
    result.mean_ms_tracker = timing.tracker / f;
    result.mean_ms_flow = timing.flow / f;
    result.mean_ms_detect = timing.detect / f;
    result.mean_ms_total = timing.total / f;
    result.fps = timing.total > 0 ? 1000.0 * f / timing.total : 0.0;
  }
  return result;
}

void writeCollisionEvalJson(const CollisionEvalResult& result, const CollisionEvalConfig& config,
                            const std::filesystem::path& file) {
  auto key = [](double v) {
    char s[32];
    std::snprintf(s, sizeof s, "%g", v);
    return std::string(s);
  };
  Json displacement = Json::object(), angle = Json::object();
  for (const auto& [mm, rate] : result.displacement_rate) displacement[key(mm)] = rate;
  for (const auto& [deg, rate] : result.angle_rate) angle[key(deg)] = rate;
  Json trials = Json::array();
  for (const DisplacementTrial& t : result.displacement_trials)
    trials.push_back({{"trial", t.trial}, {"seed", t.seed}, {"object", t.object_id}, {"kind", t.kind},
                      {"value", t.value}, {"detected", t.detected}, {"jaw_correct", t.jaw_correct},
                      {"facing_jaw", t.facing_jaw}, {"colliding_jaw", t.colliding_jaw},
                      {"status", t.status}, {"message", t.message}});
  auto motion = [](const std::vector<MotionTrial>& v) {
    Json a = Json::array();
    for (const MotionTrial& t : v)
      a.push_back({{"trial", t.trial}, {"seed", t.seed}, {"object", t.object_id}, {"frames", t.frames},
                   {"vision_frames", t.vision_frames}, {"ft_frames", t.ft_frames},
                   {"any_detection", t.any_detection}, {"object_moved_m", t.object_moved_m},
                   {"peak_force_n", t.peak_force_n}, {"ft_missed", t.ft_missed},
                   {"vision_caught", t.vision_caught}, {"touched", t.touched},
                   {"longest_vision_run", t.longest_vision_run},
                   {"message", t.message}});
    return a;
  };
  writeJsonFile(file,
                Json{{"displacement", displacement},
                     {"angle", angle},
                     {"false_positive_rate", result.false_positive_rate},
                     {"false_positive_rate_confirmed", result.false_positive_rate_confirmed},
                     {"confirm_frames", config.confirm_frames},
                     {"approaches_with_contact", result.approaches_with_contact},
                     {"ft_missed", result.ft_missed},
                     {"ft_missed_caught_by_vision", result.ft_missed_caught_by_vision},
                     {"pushes", result.pushes},
                     {"jaw_accuracy", result.jaw_accuracy},
                     {"fps", result.fps},
                     {"ms_per_frame",
                      {{"tracker", result.mean_ms_tracker},
                       {"flow", result.mean_ms_flow},
                       {"detect", result.mean_ms_detect},
                       {"total", result.mean_ms_total},
                       {"frames", result.frames}}},
                     {"trials", config.trials},
                     {"per_trial", trials},
                     {"approaches", motion(result.approaches)},
                     {"pushes_detail", motion(result.push_trials)},
                     {"config",
                      {{"seed", config.seed},
                       {"objects", config.objects_dir.empty() ? std::string("procedural")
                                                              : config.objects_dir.string()},
                       {"count", config.count},
                       {"window", config.window_from_object ? "object" : "fixed"},
                       {"min_photometric_support", config.monitor.detector.min_photometric_support},
                       {"flow", config.monitor.flow.method == collision::FlowMethod::kDis ? "dis"
                                                                                           : "farneback"}}}});
}

}  // namespace nudge::eval
