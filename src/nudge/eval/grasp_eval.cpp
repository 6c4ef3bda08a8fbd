#include "nudge/eval/grasp_eval.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/core/triangle_mesh.hpp"
#include "nudge/eval/shape_eval.hpp"
#include "nudge/geometry/point_cloud.hpp"
#include "nudge/shape/symmetry_completion.hpp"
#include "nudge/sim/object_set.hpp"
#include "nudge/sim/sim_robot.hpp"
#include "nudge/sim/world.hpp"

namespace nudge::eval {
namespace {

using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// The five known objects of a YCB-format set (§6.3.2 used five): two cylinders of different
/// size, a tall bottle, a box graspable only across its narrow side, and a 28 g foam brick that
/// the wrist sensor barely feels (where vision must detect the collision).
const std::vector<std::string> kDefaultYcbObjects{"005_tomato_soup_can", "006_mustard_bottle",
                                                  "010_potted_meat_can", "004_sugar_box",
                                                  "061_foam_brick"};

/// `count` points drawn area-uniformly over the mesh with their face normals, in the mesh frame.
PointCloud sampleWithNormals(const TriangleMesh& mesh, int count, std::uint64_t seed) {
  std::vector<double> cumulative;
  cumulative.reserve(mesh.faces.size());
  double total = 0;
  for (const Eigen::Vector3i& f : mesh.faces) {
    const Eigen::Vector3d& a = mesh.vertices[f[0]];
    total += 0.5 * (mesh.vertices[f[1]] - a).cross(mesh.vertices[f[2]] - a).norm();
    cumulative.push_back(total);
  }
  NUDGE_CHECK(total > 0, "the object's mesh has no area");
  Rng rng(seed);
  PointCloud cloud;
  cloud.reserve(count, true);
  for (int k = 0; k < count; ++k) {
    const double r = rng.uniform(0.0, total);
    const std::size_t i = std::min<std::size_t>(
        std::lower_bound(cumulative.begin(), cumulative.end(), r) - cumulative.begin(),
        mesh.faces.size() - 1);
    const Eigen::Vector3i& f = mesh.faces[i];
    const Eigen::Vector3d &a = mesh.vertices[f[0]], &b = mesh.vertices[f[1]], &c = mesh.vertices[f[2]];
    double u = rng.uniform(), v = rng.uniform();
    if (u + v > 1) {
      u = 1 - u;
      v = 1 - v;
    }
    const Eigen::Vector3d p = a + u * (b - a) + v * (c - a);
    Eigen::Vector3d n = (b - a).cross(c - a);
    n = n.norm() > 0 ? Eigen::Vector3d(n.normalized()) : Eigen::Vector3d::Zero();
    cloud.push_back(p.cast<float>(), n.cast<float>(), Rgb8::Zero(), PointCloud::noPixel());
  }
  return cloud;
}

const sim::GroundTruthObject* findInstance(const std::vector<sim::GroundTruthObject>& objects,
                                           int instance) {
  for (const sim::GroundTruthObject& o : objects)
    if (o.instance == instance) return &o;
  return nullptr;
}

/// One plan-and-execute attempt in a fresh world.
GraspAttempt runAttempt(const GraspEvalConfig& config, const sim::SceneConfig& scene,
                        std::string* object_id) {
  const Clock::time_point t0 = Clock::now();
  GraspAttempt a;
  a.calibration_seed = scene.calibration_seed;
  std::unique_ptr<sim::World> world = sim::World::create(scene);
  const std::vector<sim::GroundTruthObject> objects = world->objects();
  NUDGE_CHECK(!objects.empty(), "the grasp scene has no object");
  const sim::GroundTruthObject object = objects.front();
  *object_id = object.asset.id;
  sim::SimRobot robot(*world);
  sim::SimCamera camera(*world);

  // What the head camera sees, the object's own pixels removed: the obstacles.
  robot.lookAt(object.X_WO * (0.5 * (object.asset.bbox_min + object.asset.bbox_max)));
  robot.wait(2.0);
  const RgbdFrame frame = camera.capture();
  const cv::Mat instances = world->renderInstances();
  CloudConfig cc;
  cc.pixel_stride = 2;
  const OrganizedCloud organized = makeOrganizedCloud(frame, cc);
  std::vector<int> keep;
  for (int i = 0; i < static_cast<int>(organized.cloud.size()); ++i) {
    const Eigen::Vector2i px = organized.cloud.pixels[i];
    if (instances.at<std::uint16_t>(px.y(), px.x()) != object.instance) keep.push_back(i);
  }

  // The object: the known model at its (true) pose, or the completion of its visible pixels.
  PointCloud model;
  if (config.model == GraspModel::kKnown) {
    model = sampleWithNormals(readObj(object.asset.visual), config.model_points, scene.seed)
                .transformed(object.X_WO);
  } else {
    CompletionInput completion;
    completion.views.push_back(maskView(frame, instances, object.instance, config.mask_stride));
    completion.scene_R = organized.cloud.points_W;
    const CompletionResult c = completeShape(completion);
    if (c.status != CompletionStatus::kCompleted) {
      a.message = "no completed shape: " + c.message;
      a.seconds = secondsSince(t0);
      return a;
    }
    model = PointCloud::fromPoints(c.points_R);
  }
  a.model_points = static_cast<int>(model.size());
  grasp::GraspInput input;
  input.object_W = std::move(model);
  input.scene_W = organized.cloud.subset(keep);
  Plane table;
  table.normal = Eigen::Vector3d::UnitZ();
  table.d = -world->environment().table_center_W.z();
  input.support_W = table;
  input.robot_W = world->environment().head_W;
  const grasp::GraspPlan plan =
      grasp::planGrasps(input, robot::toGripperModel(world->handGeometry()), config.planner);
  a.plan_ms = plan.ms;
  a.plan_message = plan.message;
  if (plan.status != grasp::GraspPlanStatus::kPlanned) {
    a.message = std::string("no grasp: ") + plan.message;
    a.seconds = secondsSince(t0);
    return a;
  }
  a.planned = true;
  const grasp::GraspCandidate& best = plan.best();
  a.grasp_score = best.score;
  a.grasp_width_m = best.width_m;
  a.grasp_tilt_deg = best.tilt_deg;

  robot::GraspExecutorConfig ec = config.executor;
  ec.strategy = config.strategy;
  ec.seed = scene.seed * 7919 + scene.calibration_seed;
  const robot::GraspExecutionResult r =
      robot::executeGrasp(robot, camera, world->handGeometry(),
                          robot::GraspTarget::fromCandidate(best, input.object_W.points_W,
                                                            robot::toGripperModel(world->handGeometry())),
                          ec, config.monitor);
  a.outcome = r.outcome;
  a.collisions = static_cast<int>(r.collisions.size());
  a.ignored_far = r.ignored_far;
  a.unconfirmed = r.unconfirmed;
  a.corrections = r.corrections;
  const std::vector<Eigen::Vector3f>& model_points = input.object_W.points_W;
  const robot::HandGeometry& hand = world->handGeometry();
  for (const robot::GraspCollisionEvent& e : r.collisions) {
    if (e.source == collision::CollisionSource::kVision) ++a.vision_collisions;
    else ++a.ft_collisions;
    GraspCollisionRecord rec;
    rec.source = collision::toString(e.source);
    rec.jaw = e.colliding_jaw;
    rec.jaw_from_vision = e.jaw_from_vision;
    rec.wrist_force_n = e.wrist_force_n;
    const Eigen::Isometry3d X_true = e.X_WG_believed * world->calibrationError().inverse();
    std::array<double, 2> distance{};  // per jaw: its pad centre to the nearest model point
    for (int jaw = 0; jaw < 2; ++jaw) {
      const Eigen::Vector3f pad = (X_true * hand.fingertipCenter(jaw, a.grasp_width_m)).cast<float>();
      distance[jaw] = std::numeric_limits<double>::infinity();
      for (const Eigen::Vector3f& p : model_points)
        distance[jaw] = std::min(distance[jaw], static_cast<double>((p - pad).norm()));
    }
    rec.true_jaw = distance[1] < distance[0] ? 1 : 0;
    rec.true_jaw_distance_m = distance[rec.true_jaw];
    rec.other_jaw_distance_m = distance[1 - rec.true_jaw];
    a.collision_records.push_back(rec);
  }
  const sim::GroundTruthObject* after = findInstance(world->objects(), object.instance);
  a.object_rise_m = after ? after->lowest_z_W - object.lowest_z_W : 0.0;
  a.object_left_table = after == nullptr || !after->on_table;
  a.lifted = r.held() && a.object_rise_m >= 0.5 * ec.lift_m;
  a.message = r.message;
  a.seconds = secondsSince(t0);
  return a;
}

}  // namespace

const char* toString(GraspModel model) {
  return model == GraspModel::kKnown ? "known" : "completed";
}

std::string GraspEvalConfig::validate() const {
  std::ostringstream os;
  if (poses < 1 || poses > 1000) os << "poses = " << poses << " must be in [1, 1000]";
  else if (objects < 1 || objects > 100) os << "objects = " << objects << " must be in [1, 100]";
  else if (!(forced_calibration_error_m >= 0 && forced_calibration_error_m <= 0.1))
    os << "forced_calibration_error_m = " << forced_calibration_error_m << " must be in [0, 0.1]";
  else if (!(forced_calibration_error_deg >= 0 && forced_calibration_error_deg <= 30))
    os << "forced_calibration_error_deg = " << forced_calibration_error_deg
       << " must be in [0, 30]";
  else if (max_attempts < 1 || max_attempts > 100)
    os << "max_attempts = " << max_attempts << " must be in [1, 100]";
  else if (model_points < 100) os << "model_points = " << model_points << " must be >= 100";
  else if (mask_stride < 1 || mask_stride > 16)
    os << "mask_stride = " << mask_stride << " must be in [1, 16]";
  else if (std::string e = planner.validate(); !e.empty()) os << e;
  else if (std::string e2 = executor.validate(); !e2.empty()) os << e2;
  else if (std::string e3 = monitor.validate(); !e3.empty()) os << e3;
  return os.str();
}

GraspEvalResult evaluateGrasp(const GraspEvalConfig& config, const GraspEvalProgress& progress) {
  if (std::string e = config.validate(); !e.empty()) throw Error("grasp evaluation: " + e);
  const Clock::time_point t0 = Clock::now();
  // The known objects: the given ids, the YCB defaults, or each scene's procedural object.
  std::vector<std::string> ids = config.object_ids;
  if (!config.objects_dir.empty()) {
    const std::vector<sim::ObjectAsset> set = sim::loadObjectSet(config.objects_dir);
    auto inSet = [&](const std::string& id) {
      return std::any_of(set.begin(), set.end(), [&](const sim::ObjectAsset& a) { return a.id == id; });
    };
    if (ids.empty()) {
      for (const std::string& id : kDefaultYcbObjects)
        if (inSet(id) && static_cast<int>(ids.size()) < config.objects) ids.push_back(id);
      // A set without those: its first objects.
      for (std::size_t k = 0; k < set.size() && static_cast<int>(ids.size()) < config.objects; ++k)
        if (std::find(ids.begin(), ids.end(), set[k].id) == ids.end()) ids.push_back(set[k].id);
    }
    for (const std::string& id : ids)
      NUDGE_CHECK(inSet(id), "object '", id, "' is not in ", config.objects_dir.string());
  }
  const int num_objects = ids.empty() ? config.objects : static_cast<int>(ids.size());
  const int n = num_objects * config.poses;

  GraspEvalResult result;
  result.strategy = config.strategy;
  result.realistic = config.realistic;
  int attempts = 0, attempts_first_try = 0;
  for (int t = 0; t < n; ++t) {
    GraspTrial trial;
    trial.trial = t;
    trial.seed = config.seed + static_cast<std::uint64_t>(t);
    sim::SceneConfig scene;
    scene.seed = trial.seed;
    scene.objects_dir = config.objects_dir;
    scene.count = 1;
    if (!ids.empty()) scene.object_ids = {ids[t % num_objects]};
    scene.layout = sim::Layout::kSpread;
    const int max_attempts = config.realistic ? 1 : config.max_attempts;
    if (!config.realistic) {
      scene.calibration_error_m = config.forced_calibration_error_m;
      scene.calibration_error_deg = config.forced_calibration_error_deg;
    }
    for (int k = 0; k < max_attempts; ++k) {
      if (!config.realistic) scene.calibration_seed = trial.seed * 1000 + static_cast<std::uint64_t>(k) + 1;
      GraspAttempt a = runAttempt(config, scene, &trial.object_id);
      ++attempts;
      if (a.planned && a.collisions == 0 && a.lifted) ++attempts_first_try;
      const bool planned = a.planned, collided = a.collisions > 0;
      trial.attempts.push_back(std::move(a));
      if (!planned) break;  // the plan does not depend on the calibration error
      if (config.realistic || collided) {
        trial.counted = true;
        break;
      }
      ++result.set_aside;
    }
    if (!trial.attempts.back().planned) ++result.not_planned;
    else if (!trial.counted) ++result.never_collided;
    if (progress) {
      const GraspAttempt& a = trial.attempts.back();
      std::ostringstream os;
      os << trial.object_id << " (seed " << trial.seed << "): " << trial.attempts.size()
         << " attempt(s), " << (trial.counted ? "" : "not counted, ") << a.corrections
         << " correction(s), " << (a.lifted ? "lifted" : "not lifted") << " - " << a.message
         << " [" << static_cast<int>(a.seconds) << " s]";
      progress(t, n, os.str());
    }
    result.per_trial.push_back(std::move(trial));
  }

  result.success_after.assign(5, 0.0);
  int counted = 0, lifted = 0, first = 0;
  for (const GraspTrial& trial : result.per_trial) {
    if (!trial.counted) continue;
    ++counted;
    const GraspAttempt& a = trial.last();
    if (a.lifted) ++lifted;
    if (a.lifted && a.corrections == 0) ++first;
    for (int k = 1; k <= 5; ++k)
      if (a.lifted && a.corrections <= k) result.success_after[k - 1] += 1;
  }
  result.trials = counted;
  if (counted > 0)
    for (double& s : result.success_after) s /= counted;
  result.final_success = counted > 0 ? static_cast<double>(lifted) / counted : 0.0;
  result.first_try_success = config.realistic
                                 ? (counted > 0 ? static_cast<double>(first) / counted : 0.0)
                                 : (attempts > 0 ? static_cast<double>(attempts_first_try) / attempts : 0.0);
  result.seconds = secondsSince(t0);
  return result;
}

namespace {
Json records(const GraspAttempt& a) {
  Json j = Json::array();
  for (const GraspCollisionRecord& r : a.collision_records)
    j.push_back({{"source", r.source}, {"jaw", r.jaw}, {"jaw_from_vision", r.jaw_from_vision},
                 {"true_jaw", r.true_jaw}, {"true_jaw_distance_m", r.true_jaw_distance_m},
                 {"other_jaw_distance_m", r.other_jaw_distance_m},
                 {"wrist_force_n", r.wrist_force_n}});
  return j;
}
}  // namespace

void writeGraspEvalJson(const GraspEvalResult& result, const GraspEvalConfig& config,
                        const std::filesystem::path& file) {
  Json success = Json::object();
  for (std::size_t k = 0; k < result.success_after.size(); ++k)
    success[std::to_string(k + 1)] = result.success_after[k];
  Json trials = Json::array();
  for (const GraspTrial& t : result.per_trial) {
    Json attempts = Json::array();
    for (const GraspAttempt& a : t.attempts)
      attempts.push_back({{"calibration_seed", a.calibration_seed},
                          {"planned", a.planned},
                          {"model_points", a.model_points},
                          {"plan_message", a.plan_message},
                          {"plan_ms", a.plan_ms},
                          {"grasp_score", a.grasp_score},
                          {"grasp_width_m", a.grasp_width_m},
                          {"grasp_tilt_deg", a.grasp_tilt_deg},
                          {"outcome", robot::toString(a.outcome)},
                          {"collisions", a.collisions},
                          {"vision_collisions", a.vision_collisions},
                          {"ft_collisions", a.ft_collisions},
                          {"ignored_far_vision", a.ignored_far},
                          {"unconfirmed_vision", a.unconfirmed},
                          {"collision_records", records(a)},
                          {"corrections", a.corrections},
                          {"lifted", a.lifted},
                          {"object_rise_m", a.object_rise_m},
                          {"object_left_table", a.object_left_table},
                          {"seconds", a.seconds},
                          {"message", a.message}});
    trials.push_back({{"trial", t.trial},
                      {"seed", t.seed},
                      {"object", t.object_id},
                      {"counted", t.counted},
                      {"attempts", attempts}});
  }
  writeJsonFile(file, Json{{"strategy", robot::toString(result.strategy)},
                           {"mode", result.realistic ? "realistic" : "forced"},
                           {"model", toString(config.model)},
                           {"trials", result.trials},
                           {"success_after", success},
                           {"first_try_success", result.first_try_success},
                           {"final_success", result.final_success},
                           {"set_aside", result.set_aside},
                           {"not_planned", result.not_planned},
                           {"never_collided", result.never_collided},
                           {"seconds", result.seconds},
                           {"calibration_error",
                            {{"m", config.realistic ? sim::SceneConfig{}.calibration_error_m
                                                    : config.forced_calibration_error_m},
                             {"deg", config.realistic ? sim::SceneConfig{}.calibration_error_deg
                                                      : config.forced_calibration_error_deg}}},
                           {"max_corrections", config.executor.max_corrections},
                           {"per_trial", trials}});
}

}  // namespace nudge::eval
