#include "nudge/robot/pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>
#include <utility>

#include "nudge/core/check.hpp"
#include "nudge/geometry/kdtree.hpp"
#include "nudge/geometry/point_cloud.hpp"

namespace nudge::robot {
namespace {

using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// The selected hypothesis of a push, or nullptr.
const TrackedHypothesis* selectedOf(const PushRecord& r) {
  for (const TrackedHypothesis& t : r.hypotheses)
    if (t.id == r.selected_id) return &t;
  return nullptr;
}

Eigen::Vector3d centroid(const std::vector<Eigen::Vector3f>& points) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3f& p : points) c += p.cast<double>();
  return points.empty() ? c : Eigen::Vector3d(c / static_cast<double>(points.size()));
}

/// The frame's dominant near-horizontal plane, if the frame has a pose and one.
std::optional<Plane> dominantPlaneOf(const RgbdFrame& frame, const HeightFilterConfig& config) {
  if (!frame.pose_known) return std::nullopt;
  const HeightMap map = computeHeightMap(frame, config);
  if (!map.valid) return std::nullopt;
  Plane plane;
  plane.normal = map.support_plane_W.head<3>();
  plane.d = map.support_plane_W[3];
  return plane;
}

/// The surface the object stands on in a frame (PipelineConfig::grasp_standing): of the planes
/// around `object_W` in `scene_W` (the frame's cloud; findSupportPlanes) and the frame's
/// `dominant` plane (dominantPlaneOf), the highest near-horizontal one under `seen_W`
/// (standingSurface) that reaches under the object (PipelineConfig::standing_max_outside_m) or
/// has no such plane below it; its normal up; `source` names which. The dominant plane (the
/// table) always reaches under it, and so does the lowest plane under the object: the table
/// around an object in a heap is often seen only in front of it, and a surface taken too low
/// only keeps the points of the true one as obstacles, where one taken too high lets the hand
/// grasp above the object's middle.
std::optional<Plane> standingSurfaceIn(const std::vector<Eigen::Vector3f>& scene_W,
                                       const std::vector<Eigen::Vector3f>& object_W,
                                       const std::vector<Eigen::Vector3f>& seen_W,
                                       const std::optional<Plane>& dominant,
                                       const PipelineConfig& config, const char** source) {
  if (object_W.empty() || seen_W.empty()) return std::nullopt;
  const Eigen::Vector3d gravity_W = -Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d object_center_W = centroid(object_W);
  double radius = 0.0;  // horizontal
  for (const Eigen::Vector3f& p : object_W)
    radius = std::max(radius, (p.cast<double>() - object_center_W).head<2>().norm());
  std::vector<Plane> candidates;
  std::vector<bool> reaches_under;
  for (const SupportPlane& s : findSupportPlanes(object_W, scene_W, gravity_W, config.grasp_planes).planes) {
    candidates.push_back(s.plane);
    reaches_under.push_back(distanceOutsideSurface(s.plane, s.inliers_W, object_center_W,
                                                   radius + config.standing_reach_m) <=
                            config.standing_max_outside_m);
  }
  if (dominant) {
    candidates.push_back(*dominant);
    reaches_under.push_back(true);
  }
  bool from_dominant = false;
  std::optional<Plane> chosen;
  while (true) {
    const int k = standingSurface(candidates, seen_W, gravity_W, config.grasp_standing);
    if (k < 0) break;
    const auto i = static_cast<std::size_t>(k);
    chosen = candidates[i];
    from_dominant = dominant && i + 1 == candidates.size();
    if (reaches_under[i]) break;
    // Not under the object: a plane below it is, unless none is.
    candidates.erase(candidates.begin() + k);
    reaches_under.erase(reaches_under.begin() + k);
  }
  if (!chosen) return std::nullopt;
  Plane plane = *chosen;
  if (plane.normal.z() < 0.0) plane = Plane{-plane.normal, -plane.d};
  *source = from_dominant ? "the frame's dominant plane" : "the plane under the object";
  return plane;
}

/// The vertices of `mesh` (with its normals) within max_distance_m of some of `points`: a
/// Poisson surface also closes what the points leave open, far from any of them.
PointCloud meshVerticesNear(const TriangleMesh& mesh, const std::vector<Eigen::Vector3f>& points,
                            double max_distance_m) {
  PointCloud out;
  if (points.empty() || mesh.normals.size() != mesh.vertices.size()) return out;
  const KdTree3f tree(points);
  const float max2 = static_cast<float>(max_distance_m * max_distance_m);
  out.reserve(mesh.vertices.size(), true);
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3f v = mesh.vertices[i].cast<float>();
    if (v.allFinite() && tree.nearest(v).sq_dist <= max2)
      out.push_back(v, mesh.normals[i].cast<float>(), Rgb8::Zero(), PointCloud::noPixel());
  }
  return out;
}

}  // namespace

const char* toString(PipelineStage stage) {
  switch (stage) {
    case PipelineStage::kSegment: return "segment";
    case PipelineStage::kLearn: return "learn";
    case PipelineStage::kComplete: return "complete";
    case PipelineStage::kMesh: return "mesh";
    case PipelineStage::kPlan: return "plan";
    case PipelineStage::kGrasp: return "grasp";
  }
  return "?";
}

std::string PipelineConfig::validate() const {
  std::ostringstream e;
  if (const std::string s = episode.validate(); !s.empty())
    e << "episode." << s;
  else if (const std::string s1 = planner.validate(); !s1.empty())
    e << "planner." << s1;
  else if (const std::string s2 = executor.validate(); !s2.empty())
    e << "executor." << s2;
  else if (const std::string s3 = grasp_planes.validate(); !s3.empty())
    e << "grasp_planes." << s3;
  else if (const std::string s4 = grasp_table.validate(); !s4.empty())
    e << "grasp_table." << s4;
  else if (const std::string s5 = grasp_standing.validate(); !s5.empty())
    e << "grasp_standing." << s5;
  else if (!(standing_reach_m >= 0.0 && std::isfinite(standing_reach_m)))
    e << "standing_reach_m = " << standing_reach_m << " must be >= 0 and finite";
  else if (!(standing_max_outside_m >= 0.0 && std::isfinite(standing_max_outside_m)))
    e << "standing_max_outside_m = " << standing_max_outside_m << " must be >= 0 and finite";
  else if (!(object_clearance_m >= 0.0 && object_clearance_m <= 0.1))
    e << "object_clearance_m = " << object_clearance_m << " must be in [0, 0.1]";
  else if (!(look_settle_s >= 0.0 && look_settle_s <= 10.0))
    e << "look_settle_s = " << look_settle_s << " must be in [0, 10]";
  else if (!(max_objects >= 1 && max_objects <= 10))
    e << "max_objects = " << max_objects << " must be in [1, 10]";
  else if (!(max_grasp_candidates >= 1 && max_grasp_candidates <= 20))
    e << "max_grasp_candidates = " << max_grasp_candidates << " must be in [1, 20]";
  else if (!(distinct_grasp_angle_deg >= 0.0 && distinct_grasp_angle_deg <= 90.0))
    e << "distinct_grasp_angle_deg = " << distinct_grasp_angle_deg << " must be in [0, 90]";
  else if (!(distinct_grasp_distance_m >= 0.0 && std::isfinite(distinct_grasp_distance_m)))
    e << "distinct_grasp_distance_m = " << distinct_grasp_distance_m << " must be >= 0";
  else if (!(mesh_vertex_max_distance_m > 0.0 && mesh_vertex_max_distance_m <= 0.1))
    e << "mesh_vertex_max_distance_m = " << mesh_vertex_max_distance_m << " must be in (0, 0.1]";
  return e.str();
}

const StageReport* ObjectAttempt::stage(PipelineStage s) const {
  for (const StageReport& r : stages)
    if (r.stage == s) return &r;
  return nullptr;
}

double ObjectAttempt::seconds() const {
  double s = 0;
  for (const StageReport& r : stages) s += r.seconds;
  return s;
}

double PipelineResult::seconds() const {
  double s = 0;
  for (const ObjectAttempt& a : attempts) s += a.seconds();
  return s;
}

CompletionInput completionInputFromEpisode(const EpisodeResult& episode, bool fuse) {
  CompletionInput input;
  if (!episode.segmented || episode.pushes.empty()) return input;
  const PushRecord& last = episode.pushes.back();
  const int id = episode.segmentation.id;
  {
    CompletionView view;
    view.object_W = episode.segmentation.confirmed();
    view.camera = last.after.camera;
    view.X_WC = last.after.X_WC;
    view.depth_m = last.after.depth_m;
    input.views.push_back(std::move(view));
  }
  CloudConfig cloud;
  cloud.pixel_stride = 2;
  input.scene_R = makeOrganizedCloud(last.after, cloud).cloud.points_W;
  if (!fuse) return input;
  const Eigen::Isometry3d& X_final_first = episode.segmentation.X_now_first;
  for (std::size_t k = episode.pushes.size() - 1; k-- > 0;) {
    const PushRecord& r = episode.pushes[k];
    const TrackedHypothesis* t = selectedOf(r);
    if (t == nullptr || t->id != id) continue;  // another hypothesis was selected then
    CompletionView view;
    view.object_W = t->confirmed();
    if (view.object_W.size() < 30) continue;
    view.camera = r.after.camera;
    view.X_WC = r.after.X_WC;
    view.depth_m = r.after.depth_m;
    view.X_RW = X_final_first * t->X_now_first.inverse();
    input.views.push_back(std::move(view));
  }
  return input;
}

ObjectModel objectModelFromEpisode(const EpisodeResult& episode, const std::string& name) {
  std::vector<SegmentationView> inputs;
  for (const PushRecord& r : episode.pushes) {
    const TrackedHypothesis* t = selectedOf(r);
    if (t == nullptr) continue;
    SegmentationView v;
    v.confirmed_W = t->confirmed();
    v.X_now_first = t->X_now_first;
    v.hypothesis_id = t->id;
    v.camera = r.after.camera;
    v.X_WC = r.after.X_WC;
    v.push = r.index + 1;
    inputs.push_back(std::move(v));
  }
  return buildObjectModel(name, inputs);
}

namespace {

/// One object through every stage; `episode` excludes the objects tried before.
ObjectAttempt runAttempt(Robot& robot, Camera& camera, const HandGeometry& hand,
                         const PipelineConfig& config, const EpisodeConfig& episode,
                         const PushObserver& push_observer, const StageObserver& stage_observer,
                         int attempt) {
  ObjectAttempt out;
  // Records a finished stage; returns `ok` so that a failed stage can end the run in one line.
  const auto finish = [&](PipelineStage stage, Clock::time_point t0, bool ok,
                          std::string message) {
    out.stages.push_back({stage, ok, secondsSince(t0), std::move(message)});
    if (!ok) out.message = std::string(toString(stage)) + " failed: " + out.stages.back().message;
    if (stage_observer) stage_observer(out.stages.back(), out, attempt);
    return ok;
  };

  // 1. Segmentation by pushing.
  Clock::time_point t0 = Clock::now();
  out.episode = runSegmentationEpisode(robot, camera, episode, push_observer);
  if (!finish(PipelineStage::kSegment, t0, out.episode.segmented, out.episode.message))
    return out;

  // 2. The learned descriptor.
  t0 = Clock::now();
  out.model = objectModelFromEpisode(out.episode, "pipeline");
  {
    std::ostringstream m;
    m << out.model.views.size() << " view(s)";
    if (!out.model.views.empty()) m << ", " << out.model.views.back().points_W.size() << " points in the last";
    if (!finish(PipelineStage::kLearn, t0, !out.model.views.empty(), m.str())) return out;
  }

  // 3. Shape completion and 4. its mesh.
  t0 = Clock::now();
  out.completion_input = completionInputFromEpisode(out.episode, config.fuse_push_views);
  const char* completion_support = "its own support plane search";
  if (config.complete_on_standing_surface) {
    const char* source = "";
    const RgbdFrame& last = out.episode.pushes.back().after;
    out.completion_input.support_R = standingSurfaceIn(
        out.completion_input.scene_R, out.episode.segmentation.confirmed().points_W,
        out.episode.segmentation.points.points_W, dominantPlaneOf(last, config.grasp_table), config,
        &source);
    if (out.completion_input.support_R) completion_support = source;
  }
  out.completion = completeShape(out.completion_input, config.completion);
  {
    std::ostringstream m;
    if (out.completion.status == CompletionStatus::kCompleted)
      m << out.completion.points_R.size() << " points from " << out.completion_input.views.size()
        << " view(s): " << out.completion.num_original << " seen, " << out.completion.num_mirrored
        << " mirrored, " << out.completion.num_side << " sides, " << out.completion.num_bottom
        << " bottom; on " << completion_support;
    else
      m << toString(out.completion.status) << ": " << out.completion.message;
    if (!finish(PipelineStage::kComplete, t0,
                out.completion.status == CompletionStatus::kCompleted, m.str()))
      return out;
  }
  t0 = Clock::now();
  out.mesh = shape::meshFromPoints(out.completion.points_R, {}, config.mesh);
  if (!finish(PipelineStage::kMesh, t0, !out.mesh.mesh.faces.empty(), out.mesh.message))
    return out;

  // 5. The grasp plan, on a frame with the head turned to the object. The object has not moved
  // since the last push's frame after, in which the completion is expressed (R = W).
  t0 = Clock::now();
  const Eigen::Vector3d center = centroid(out.completion.points_R);
  robot.park();
  robot.lookAt(center);
  robot.wait(config.look_settle_s);
  out.grasp_frame = camera.capture();
  CloudConfig grasp_cloud;
  grasp_cloud.pixel_stride = 2;
  const OrganizedCloud organized = makeOrganizedCloud(out.grasp_frame, grasp_cloud);
  const std::optional<Plane> grasp_dominant = dominantPlaneOf(out.grasp_frame, config.grasp_table);
  // Plans on `completion` against the grasp frame: the frame's points away from it are the
  // obstacles, above the surface the object stands on in this frame.
  const auto planOn = [&](const CompletionResult& completion, grasp::GraspInput& input,
                          std::string& support_source) {
    const KdTree3f object_tree(completion.points_R);
    std::vector<int> keep;
    keep.reserve(organized.cloud.size());
    const float clearance2 = static_cast<float>(config.object_clearance_m * config.object_clearance_m);
    for (int i = 0; i < static_cast<int>(organized.cloud.size()); ++i)
      if (object_tree.nearest(organized.cloud.points_W[i]).sq_dist > clearance2) keep.push_back(i);
    input.scene_W = organized.cloud.subset(keep);
    const char* source = "";
    input.support_W = standingSurfaceIn(organized.cloud.points_W, completion.points_R,
                                        out.episode.segmentation.points.points_W, grasp_dominant,
                                        config, &source);
    if (input.support_W) {
      support_source = std::string("above ") + source;
    } else if (completion.symmetry.support_index >= 0) {
      input.support_W =
          completion.support.planes[static_cast<std::size_t>(completion.symmetry.support_index)].plane;
      support_source = "above the completion's support plane (no plane under the object in the frame)";
    } else {
      support_source = "without a support plane";
    }
    input.object_W = PointCloud::fromPoints(completion.points_R);
    input.robot_W = out.grasp_frame.X_WC.translation();
    return grasp::planGrasps(input, out.gripper, config.planner);
  };
  out.gripper = toGripperModel(hand);
  std::string support_source;
  out.plan = planOn(out.completion, out.grasp_input, support_source);
  // PipelineConfig::plan_alternatives: the completion's mesh, the completion from the last view
  // alone, the completion over its own support plane; the first that plans is kept.
  std::string alternative;
  for (int a = 0; a < 3 && config.plan_alternatives &&
                  out.plan.status == grasp::GraspPlanStatus::kNoCandidate;
       ++a) {
    CompletionInput input;
    CompletionResult completion;
    grasp::GraspInput grasp_input;
    std::string source;
    grasp::GraspPlan plan;
    if (a == 0) {
      // The same completion: the same obstacles and support, the mesh's vertices as the object.
      grasp_input = out.grasp_input;
      grasp_input.object_W =
          meshVerticesNear(out.mesh.mesh, out.completion.points_R, config.mesh_vertex_max_distance_m);
      if (grasp_input.object_W.size() < 10) continue;
      source = support_source;
      plan = grasp::planGrasps(grasp_input, out.gripper, config.planner);
    } else {
      input = out.completion_input;
      if (a == 1 && input.views.size() > 1) {
        input.views.resize(1);
      } else if (a == 2 && input.support_R) {
        input.support_R.reset();
      } else {
        continue;
      }
      completion = completeShape(input, config.completion);
      if (completion.status != CompletionStatus::kCompleted) continue;
      plan = planOn(completion, grasp_input, source);
    }
    if (plan.status != grasp::GraspPlanStatus::kPlanned) continue;
    alternative = std::string(a == 0   ? "on the completion's mesh"
                              : a == 1 ? "on the completion from the last view alone"
                                       : "on the completion over its own support plane") +
                  " (the completed points had none: " + out.plan.message + ")";
    if (a > 0) {
      out.completion_input = std::move(input);
      out.completion = std::move(completion);
      out.mesh = shape::meshFromPoints(out.completion.points_R, {}, config.mesh);
    }
    out.grasp_input = std::move(grasp_input);
    out.plan = std::move(plan);
    support_source = std::move(source);
  }
  {
    std::ostringstream m;
    if (out.plan.status == grasp::GraspPlanStatus::kPlanned) {
      const grasp::GraspCandidate& b = out.plan.best();
      m << out.plan.candidates.size() << " candidates " << support_source << "; best score "
        << b.score << ", width " << 1000.0 * b.width_m << " mm, tilt " << b.tilt_deg << " deg";
      if (!alternative.empty()) m << "; " << alternative;
    } else {
      m << out.plan.message << " (" << support_source << ")";
    }
    if (!finish(PipelineStage::kPlan, t0, out.plan.status == grasp::GraspPlanStatus::kPlanned,
                m.str()))
      return out;
  }

  // 6. The reactive grasp and the lift; after a grasp that never held the object (corrected
  // until the executor gave up, or closed beside it) or did not lift it (the lift check set it
  // down), the next candidate that differs from every one tried
  // (PipelineConfig::max_grasp_candidates).
  t0 = Clock::now();
  std::vector<const grasp::GraspCandidate*> tried;
  std::string earlier;
  for (const grasp::GraspCandidate& c : out.plan.candidates) {
    if (static_cast<int>(tried.size()) >= config.max_grasp_candidates) break;
    if (!std::all_of(tried.begin(), tried.end(), [&](const grasp::GraspCandidate* t) {
          return distinctGrasps(*t, c, config.distinct_grasp_angle_deg, config.distinct_grasp_distance_m);
        }))
      continue;
    if (!tried.empty()) {
      earlier += std::string(earlier.empty() ? "" : ", ") + toString(out.grasp.outcome);
      // From where the last attempt backed off, low beside the object, the executor's transit to
      // the next pregrasp pose would sweep the hand, turning, across the object and its
      // neighbours (YCB heap 7: a top grasp given up, the tilted one after it blocked at 33 N
      // on its way in). Every candidate starts as the first did: from the parking pose, above
      // the heap.
      robot.park();
    }
    tried.push_back(&c);
    const GraspTarget target = GraspTarget::fromCandidate(c, out.grasp_input.object_W.points_W, out.gripper);
    out.grasp = executeGrasp(robot, camera, hand, target, config.executor, config.monitor);
    using Outcome = GraspExecutionResult::Outcome;
    if (out.grasp.outcome != Outcome::kGaveUp && out.grasp.outcome != Outcome::kClosedOnNothing &&
        out.grasp.outcome != Outcome::kNotLifted)
      break;
  }
  out.grasp_candidates_tried = static_cast<int>(tried.size());
  out.lift_frame = camera.capture();
  out.lifted = out.grasp.held();
  {
    std::ostringstream m;
    m << toString(out.grasp.outcome) << " after " << out.grasp.corrections << " correction(s), "
      << out.grasp.collisions.size() << " collision(s): " << out.grasp.message;
    if (tried.size() > 1) m << " (candidate " << tried.size() << " tried; before: " << earlier << ")";
    finish(PipelineStage::kGrasp, t0, out.lifted, m.str());
  }
  if (out.lifted) {
    std::ostringstream m;
    m << "lifted the object after " << out.grasp.corrections << " correction(s)";
    out.message = m.str();
  }
  return out;
}

}  // namespace

std::optional<Eigen::Vector3d> lookPoint(const RgbdFrame& frame, int half_window_px) {
  if (frame.depth_m.empty() || frame.depth_m.type() != CV_32FC1) return std::nullopt;
  const int u0 = static_cast<int>(std::lround(frame.camera.cx));
  const int v0 = static_cast<int>(std::lround(frame.camera.cy));
  std::vector<float> depths;
  for (int v = std::max(0, v0 - half_window_px); v <= std::min(frame.depth_m.rows - 1, v0 + half_window_px); ++v)
    for (int u = std::max(0, u0 - half_window_px); u <= std::min(frame.depth_m.cols - 1, u0 + half_window_px); ++u) {
      const float z = frame.depth_m.at<float>(v, u);
      if (z > 0.0f && std::isfinite(z)) depths.push_back(z);
    }
  if (depths.empty()) return std::nullopt;
  std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
  return frame.X_WC * Eigen::Vector3d(0.0, 0.0, depths[depths.size() / 2]);
}

bool distinctGrasps(const grasp::GraspCandidate& a, const grasp::GraspCandidate& b, double angle_deg,
                    double distance_m) {
  const double cos_max = std::cos(angle_deg * M_PI / 180.0);
  const Eigen::Matrix3d& Ra = a.X_WG.linear();
  const Eigen::Matrix3d& Rb = b.X_WG.linear();
  return Ra.col(2).dot(Rb.col(2)) < cos_max || std::abs(Ra.col(1).dot(Rb.col(1))) < cos_max ||
         (a.X_WG.translation() - b.X_WG.translation()).norm() > distance_m;
}

PipelineResult runPipeline(Robot& robot, Camera& camera, const HandGeometry& hand,
                           const PipelineConfig& config, const PushObserver& push_observer,
                           const StageObserver& stage_observer) {
  if (const std::string e = config.validate(); !e.empty()) NUDGE_FAIL("PipelineConfig: ", e);
  PipelineResult out;
  EpisodeConfig episode = config.episode;
  // Where the head looked at the start (the first episode's first frame): the heap. The grasp
  // turns it to the object; the next object's hypotheses need the overview again.
  std::optional<Eigen::Vector3d> overview;
  for (int k = 0; k < config.max_objects; ++k) {
    if (k == 1) overview = lookPoint(out.attempts.front().episode.initial_frame);
    if (k > 0 && overview) {
      robot.park();
      robot.lookAt(*overview);
      robot.wait(config.look_settle_s);
    }
    out.attempts.push_back(
        runAttempt(robot, camera, hand, config, episode, push_observer, stage_observer, k));
    const ObjectAttempt& a = out.attempts.back();
    out.lifted = a.lifted;
    if (a.lifted) break;
    // The next episode must not start on this object again: where it was last seen (the
    // completion, else the segmentation).
    const std::vector<Eigen::Vector3f>& seen =
        !a.completion.points_R.empty() ? a.completion.points_R : a.episode.segmentation.points.points_W;
    episode.excluded_W.insert(episode.excluded_W.end(), seen.begin(), seen.end());
  }
  std::ostringstream m;
  m << (out.attempts.size() == 1 ? "" : "object " + std::to_string(out.attempts.size()) + ": ")
    << out.final().message;
  out.message = m.str();
  return out;
}

}  // namespace nudge::robot
