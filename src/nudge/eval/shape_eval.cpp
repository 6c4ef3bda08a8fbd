#include "nudge/eval/shape_eval.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/core/triangle_mesh.hpp"
#include "nudge/eval/segmentation_eval.hpp"
#include "nudge/eval/segmentation_metrics.hpp"
#include "nudge/core/files.hpp"
#include "nudge/core/image_io.hpp"
#include "nudge/geometry/point_cloud_io.hpp"
#include "nudge/shape/completion_images.hpp"
#include "nudge/sim/object_set.hpp"
#include "nudge/sim/sim_robot.hpp"
#include "nudge/sim/world.hpp"

namespace nudge::eval {

ShapeInput parseShapeInput(const std::string& s) {
  if (s == "gt-mask") return ShapeInput::kGtMask;
  if (s == "segmentation") return ShapeInput::kSegmentation;
  NUDGE_FAIL("input '", s, "' is neither gt-mask nor segmentation");
}

const char* toString(ShapeInput input) {
  return input == ShapeInput::kGtMask ? "gt-mask" : "segmentation";
}

std::string ShapeEvalConfig::validate() const {
  std::ostringstream e;
  if (neighbours < 0 || neighbours > 10) e << "neighbours = " << neighbours << " must be in [0, 10]; ";
  if (scenes < 1) e << "scenes = " << scenes << " must be >= 1; ";
  if (count < 1) e << "count = " << count << " must be >= 1; ";
  if (pushes < 1 || pushes > 20) e << "pushes = " << pushes << " must be in [1, 20]; ";
  if (pixel_stride < 1 || pixel_stride > 8)
    e << "pixel_stride = " << pixel_stride << " must be in [1, 8]; ";
  if (min_visible_px < 1) e << "min_visible_px = " << min_visible_px << " must be >= 1; ";
  if (!(std::abs(second_view_turn_deg) <= 180.0))
    e << "second_view_turn_deg = " << second_view_turn_deg << " must be in [-180, 180]; ";
  const std::string c = completion.validate();
  if (!c.empty()) e << "completion: " << c << "; ";
  const std::string m = metrics.validate();
  if (!m.empty()) e << "metrics: " << m << "; ";
  for (const auto& [p, o] : sweep)
    if (p < 1 || o < 1) e << "sweep entry (" << p << ", " << o << ") must be positive; ";
  std::string s = e.str();
  if (!s.empty()) s.resize(s.size() - 2);
  return s;
}

namespace {

/// The completion of `input` scored against `truth_W`.
ShapeScore score(const CompletionInput& input, const TriangleMesh& truth_W,
                 const SymmetryCompletionConfig& completion, const ShapeMetricsConfig& metrics,
                 std::string* message, const std::filesystem::path& output = {},
                 const RgbdFrame* frame = nullptr) {
  ShapeScore s;
  const CompletionResult r = completeShape(input, completion);
  if (!output.empty() && r.status == CompletionStatus::kCompleted) {
    ensureWritableDir(output);
    writePointCloudPly(output / "completed.ply", r.categoryCloud());
    const CompletionView& v = input.views[0];
    writePng(output / "views.png",
             drawCompletionViews(r, v.X_RW * v.X_WC, -input.gravity_R,
                                 samplePointsOnMeshAtSpacing(truth_W, 0.004, 1)));
    if (frame) writePng(output / "steps.png", drawCompletionSteps(*frame, r, v.X_RW));
  }
  s.status = toString(r.status);
  s.ms = r.ms;
  s.original_points = r.num_original;
  s.completed_points = static_cast<int>(r.points_R.size());
  if (r.status != CompletionStatus::kCompleted) {
    if (message) *message = r.message;
    return s;
  }
  const ShapeMetricsResult m = compareShapes(r.points_R, truth_W, metrics);
  s.completed = true;
  s.aligned = m.aligned;
  s.unaligned = m.unaligned;
  return s;
}

std::vector<Eigen::Vector3f> sceneCloud(const RgbdFrame& frame) {
  CloudConfig cloud;
  cloud.pixel_stride = 2;
  return makeOrganizedCloud(frame, cloud).cloud.points_W;
}

TriangleMesh trueMesh(const sim::GroundTruthObject& object) {
  return transformed(readObj(object.asset.visual), object.X_WO);
}

const sim::GroundTruthObject* findObject(const std::vector<sim::GroundTruthObject>& objects,
                                         const std::string& id) {
  for (const auto& o : objects)
    if (o.asset.id == id && o.on_table) return &o;
  return nullptr;
}

void runSweep(const ShapeEvalConfig& config, const CompletionInput& input,
              const TriangleMesh& truth, ObjectShapeResult* out) {
  for (const auto& [positions, orientations] : config.sweep) {
    SymmetryCompletionConfig c = config.completion;
    c.num_positions = positions;
    c.num_orientations = orientations;
    out->sweep.push_back(score(input, truth, c, config.metrics, nullptr));
  }
}

/// Object `id`, the k-th of the set `ids`, in scene seed + k (so that evaluating a subset of the
/// set reproduces the same scenes).
ObjectShapeResult gtMaskObject(const ShapeEvalConfig& config, const std::vector<std::string>& ids,
                               const std::string& id) {
  ObjectShapeResult out;
  out.id = id;
  const auto at = std::find(ids.begin(), ids.end(), id);
  NUDGE_CHECK(at != ids.end(), "object '", id, "' is not in the object set ",
              config.objects_dir.empty() ? std::string("(procedural)") : config.objects_dir.string());
  out.seed = config.seed + static_cast<std::uint64_t>(at - ids.begin());
  sim::SceneConfig scene;
  scene.seed = out.seed;
  scene.objects_dir = config.objects_dir;
  scene.layout = sim::Layout::kSpread;
  scene.depth = config.depth;
  scene.object_ids = {out.id};
  scene.count = static_cast<int>(ids.size());  // the procedural set is generated with this count
  // Neighbours drawn by the scene's seed from the other objects of the set.
  std::vector<std::string> others;
  for (const auto& other : ids)
    if (other != out.id) others.push_back(other);
  Rng rng(out.seed * 7919 + 13);
  for (int i = 0; i < config.neighbours && !others.empty(); ++i) {
    const auto j = static_cast<std::size_t>(rng.index(others.size()));
    scene.object_ids.push_back(others[j]);
    others.erase(others.begin() + static_cast<std::ptrdiff_t>(j));
  }
  const auto world = sim::World::create(scene);
  const std::vector<sim::GroundTruthObject> objects_0 = world->objects();
  const sim::GroundTruthObject* object = findObject(objects_0, out.id);
  if (!object) {
    out.message = "the object did not stay on the table";
    return out;
  }
  const int instance = object->instance;
  // The robot looks at the object it models (a spread scene is wider than the view: objects at
  // its edge would be cut by the image border, and no completion can recover what the camera's
  // field of view cut off).
  const TriangleMesh truth = trueMesh(*object);
  {
    Eigen::Vector3d center = Eigen::Vector3d::Zero();
    for (const auto& v : truth.vertices) center += v;
    center /= static_cast<double>(truth.vertices.size());
    sim::SimRobot robot(*world);
    robot.lookAt(center);
    robot.wait(2.0);
  }
  const RgbdFrame frame = world->captureFrame();
  const cv::Mat instances = world->renderInstances();
  CompletionInput input;
  input.views.push_back(maskView(frame, instances, instance, config.pixel_stride, &out.visible_px));
  if (out.visible_px < config.min_visible_px) {
    out.message = "only " + std::to_string(out.visible_px) + " visible pixels";
    return out;
  }
  input.scene_R = sceneCloud(frame);
  auto folder = [&](const char* suffix) {
    return config.output_dir.empty()
               ? std::filesystem::path()
               : config.output_dir / (out.id + "-" + std::to_string(out.seed) + suffix);
  };
  out.single = score(input, truth, config.completion, config.metrics, &out.message, folder(""),
                     &frame);
  runSweep(config, input, truth, &out);
  if (!config.multi_view) return out;

  // A second view: the object turned about the vertical through its centre, as an exact push.
  const Eigen::Isometry3d X_WO_0 = object->X_WO;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  for (const auto& v : truth.vertices) center += v;
  center /= static_cast<double>(truth.vertices.size());
  const Eigen::Isometry3d turn =
      Eigen::Translation3d(center) *
      Eigen::AngleAxisd(config.second_view_turn_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()) *
      Eigen::Translation3d(-center);
  world->setObjectPose(instance, turn * X_WO_0);
  world->settle(1.0);
  const std::vector<sim::GroundTruthObject> objects_1 = world->objects();
  const sim::GroundTruthObject* turned = findObject(objects_1, out.id);
  if (!turned) {
    out.message = "the object fell off the table when turned for the second view";
    return out;
  }
  const RgbdFrame frame_1 = world->captureFrame();
  const cv::Mat instances_1 = world->renderInstances();
  CompletionInput multi;
  int visible_1 = 0;
  multi.views.push_back(maskView(frame_1, instances_1, instance, config.pixel_stride, &visible_1));
  CompletionView earlier = input.views[0];
  earlier.X_RW = turned->X_WO * X_WO_0.inverse();  // the true motion of the object
  multi.views.push_back(earlier);
  multi.scene_R = sceneCloud(frame_1);
  out.views = 2;
  std::string message;
  out.multi = score(multi, trueMesh(*turned), config.completion, config.metrics, &message,
                    folder("-multi"), &frame_1);
  if (out.message.empty()) out.message = message;
  return out;
}

ObjectShapeResult segmentationScene(const ShapeEvalConfig& config, int k) {
  ObjectShapeResult out;
  out.seed = config.seed + static_cast<std::uint64_t>(k);
  sim::SceneConfig scene;
  scene.seed = out.seed;
  scene.objects_dir = config.objects_dir;
  scene.count = config.count;
  scene.layout = sim::Layout::kHeap;
  scene.depth = config.depth;
  robot::EpisodeConfig episode = config.episode;
  episode.num_pushes = config.pushes;
  const SimEpisode sim_episode = runSimEpisode(scene, episode);
  const robot::EpisodeResult& ep = sim_episode.episode;
  if (!ep.segmented || ep.pushes.empty()) {
    out.message = "no object segmented: " + ep.message;
    return out;
  }
  const robot::PushRecord& last = ep.pushes.back();
  const PointCloud confirmed = ep.segmentation.confirmed();
  const int instance = majorityInstance(confirmed, sim_episode.instances_after.back(),
                                        last.after.camera, last.after.X_WC);
  const sim::GroundTruthObject* object = nullptr;
  for (const auto& o : sim_episode.objects)
    if (o.instance == instance) object = &o;
  if (!object) {
    out.message = "the segmentation lies on no object";
    return out;
  }
  out.id = object->asset.id;
  const TriangleMesh truth = trueMesh(*object);
  CompletionInput input;
  CompletionView view;
  view.object_W = confirmed;
  view.camera = last.after.camera;
  view.X_WC = last.after.X_WC;
  view.depth_m = last.after.depth_m;
  input.views.push_back(view);
  input.scene_R = sceneCloud(last.after);
  auto folder = [&](const char* suffix) {
    return config.output_dir.empty()
               ? std::filesystem::path()
               : config.output_dir / (out.id + "-" + std::to_string(out.seed) + suffix);
  };
  out.single = score(input, truth, config.completion, config.metrics, &out.message, folder(""),
                     &last.after);
  runSweep(config, input, truth, &out);
  if (!config.multi_view) return out;
  // Every earlier push's confirmed points, mapped by the estimated motion since then.
  CompletionInput multi = input;
  for (int p = static_cast<int>(ep.pushes.size()) - 2; p >= 0; --p) {
    const robot::PushRecord& record = ep.pushes[static_cast<std::size_t>(p)];
    for (const TrackedHypothesis& h : record.hypotheses) {
      if (h.id != ep.segmentation.id || h.num_confirmed < config.completion.min_points) continue;
      CompletionView v;
      v.object_W = h.confirmed();
      v.camera = record.after.camera;
      v.X_WC = record.after.X_WC;
      v.depth_m = record.after.depth_m;
      v.X_RW = ep.segmentation.X_now_first * h.X_now_first.inverse();
      multi.views.push_back(v);
    }
  }
  out.views = static_cast<int>(multi.views.size());
  std::string message;
  out.multi = score(multi, truth, config.completion, config.metrics, &message, folder("-multi"),
                    &last.after);
  if (out.message.empty()) out.message = message;
  return out;
}

Json scoresJson(const ShapeScores& s) {
  return {{"completed_to_model_mm", s.completed_to_model_mm},
          {"model_to_completed_mm", s.model_to_completed_mm},
          {"iou", s.iou},
          {"zncc", s.zncc},
          {"iou_axis", s.iou_axis},
          {"zncc_axis", s.zncc_axis}};
}

Json msJson(const CompletionTimings& t) {
  return {{"support", t.support},
          {"symmetry", t.symmetry},
          {"sides_bottom", t.sides_bottom},
          {"total", t.total}};
}

Json meanJson(const ShapeMean& m) {
  return {{"objects", m.objects},
          {"completed_to_model_mm", m.completed_to_model_mm},
          {"model_to_completed_mm", m.model_to_completed_mm},
          {"iou", m.iou},
          {"zncc", m.zncc},
          {"max_distance_mm", m.max_distance_mm},
          {"unaligned",
           {{"completed_to_model_mm", m.unaligned_completed_to_model_mm},
            {"model_to_completed_mm", m.unaligned_model_to_completed_mm},
            {"iou", m.unaligned_iou}}},
          {"ms", msJson(m.ms)}};
}

Json scoreJson(const ShapeScore& s) {
  Json j = scoresJson(s.aligned);
  j["status"] = s.status;
  j["ms"] = msJson(s.ms);
  j["unaligned"] = scoresJson(s.unaligned);
  j["original_points"] = s.original_points;
  j["completed_points"] = s.completed_points;
  return j;
}

}  // namespace

CompletionView maskView(const RgbdFrame& frame, const cv::Mat& instances, int instance, int stride,
                        int* visible_px) {
  CompletionView view;
  view.camera = frame.camera;
  view.X_WC = frame.X_WC;
  view.depth_m = frame.depth_m;
  int visible = 0;
  for (int v = 0; v < instances.rows; ++v)
    for (int u = 0; u < instances.cols; ++u) {
      if (instances.at<std::uint16_t>(v, u) != instance) continue;
      ++visible;
      if (u % stride != 0 || v % stride != 0) continue;
      const float z = frame.depth_m.at<float>(v, u);
      if (!(z > 0.0f)) continue;
      const cv::Vec3b bgr = frame.color.at<cv::Vec3b>(v, u);
      view.object_W.push_back((frame.X_WC * frame.camera.backProject(u, v, z)).cast<float>(),
                              Rgb8(bgr[2], bgr[1], bgr[0]), {u, v});
    }
  if (visible_px) *visible_px = visible;
  return view;
}


ShapeMean meanOf(const std::vector<const ShapeScore*>& scores) {
  ShapeMean m;
  for (const ShapeScore* s : scores) {
    if (!s->completed) continue;
    ++m.objects;
    m.completed_to_model_mm += s->aligned.completed_to_model_mm;
    m.model_to_completed_mm += s->aligned.model_to_completed_mm;
    m.iou += s->aligned.iou;
    m.zncc += s->aligned.zncc;
    m.unaligned_completed_to_model_mm += s->unaligned.completed_to_model_mm;
    m.unaligned_model_to_completed_mm += s->unaligned.model_to_completed_mm;
    m.unaligned_iou += s->unaligned.iou;
    m.max_distance_mm = std::max({m.max_distance_mm, s->aligned.completed_to_model_mm,
                                  s->aligned.model_to_completed_mm});
    m.ms.support += s->ms.support;
    m.ms.symmetry += s->ms.symmetry;
    m.ms.sides_bottom += s->ms.sides_bottom;
    m.ms.total += s->ms.total;
  }
  if (m.objects > 0) {
    const double n = m.objects;
    for (double* v : {&m.completed_to_model_mm, &m.model_to_completed_mm, &m.iou, &m.zncc,
                      &m.unaligned_completed_to_model_mm, &m.unaligned_model_to_completed_mm,
                      &m.unaligned_iou, &m.ms.support, &m.ms.symmetry, &m.ms.sides_bottom,
                      &m.ms.total})
      *v /= n;
  }
  return m;
}

ShapeEvalResult evaluateShapes(const ShapeEvalConfig& config, const ShapeProgress& progress) {
  const std::string error = config.validate();
  NUDGE_CHECK(error.empty(), "ShapeEvalConfig: ", error);
  ShapeEvalResult result;
  if (config.input == ShapeInput::kGtMask) {
    // The procedural set depends on the scene seed; its ids (and count) do not.
    std::vector<std::string> all;
    const std::vector<sim::ObjectAsset> set = config.objects_dir.empty()
                                                  ? sim::proceduralObjectSet(config.seed, 12)
                                                  : sim::loadObjectSet(config.objects_dir);
    for (const auto& a : set) all.push_back(a.id);
    NUDGE_CHECK(!all.empty(), "the object set is empty");
    const std::vector<std::string> ids = config.object_ids.empty() ? all : config.object_ids;
    result.attempted = static_cast<int>(ids.size());
    for (int k = 0; k < result.attempted; ++k) {
      result.objects.push_back(gtMaskObject(config, all, ids[static_cast<std::size_t>(k)]));
      if (progress) progress(k, result.attempted, result.objects.back());
    }
  } else {
    result.attempted = config.scenes;
    for (int k = 0; k < config.scenes; ++k) {
      result.objects.push_back(segmentationScene(config, k));
      if (progress) progress(k, config.scenes, result.objects.back());
    }
  }
  std::vector<const ShapeScore*> single, multi;
  for (const auto& o : result.objects) {
    single.push_back(&o.single);
    if (o.views > 1) multi.push_back(&o.multi);
  }
  result.single = meanOf(single);
  result.multi = meanOf(multi);
  for (std::size_t i = 0; i < config.sweep.size(); ++i) {
    std::vector<const ShapeScore*> at;
    for (const auto& o : result.objects)
      if (i < o.sweep.size()) at.push_back(&o.sweep[i]);
    result.sweep.push_back(meanOf(at));
  }
  return result;
}

void writeShapeEvalJson(const std::filesystem::path& file, const ShapeEvalConfig& config,
                        const ShapeEvalResult& result) {
  Json objects = Json::array();
  for (const auto& o : result.objects) {
    Json j = o.single.completed ? scoreJson(o.single) : Json::object();
    j["id"] = o.id;
    j["seed"] = o.seed;
    j["completed"] = o.single.completed;
    j["status"] = o.single.status;
    if (!o.single.completed) j["ms"] = msJson(o.single.ms);
    j["visible_px"] = o.visible_px;
    j["message"] = o.message;
    if (config.multi_view && o.views > 1) {
      j["multi_view"] = scoreJson(o.multi);
      j["multi_view"]["views"] = o.views;
    }
    objects.push_back(std::move(j));
  }
  Json sweep = Json::array();
  for (std::size_t i = 0; i < config.sweep.size() && i < result.sweep.size(); ++i) {
    Json j = meanJson(result.sweep[i]);
    j["positions"] = config.sweep[i].first;
    j["orientations"] = config.sweep[i].second;
    j["candidates_per_support_plane"] = config.sweep[i].first * config.sweep[i].second;
    sweep.push_back(std::move(j));
  }
  Json gain = Json::object();
  if (config.multi_view && result.multi.objects > 0) {
    // Over the objects that have both, so that the comparison is paired.
    std::vector<const ShapeScore*> single, multi;
    for (const auto& o : result.objects)
      if (o.views > 1 && o.single.completed && o.multi.completed) {
        single.push_back(&o.single);
        multi.push_back(&o.multi);
      }
    const ShapeMean a = meanOf(single), b = meanOf(multi);
    gain = {{"objects", a.objects},
            {"single", meanJson(a)},
            {"multi", meanJson(b)},
            {"completed_to_model_mm", b.completed_to_model_mm - a.completed_to_model_mm},
            {"model_to_completed_mm", b.model_to_completed_mm - a.model_to_completed_mm},
            {"iou", b.iou - a.iou}};
  }
  writeJsonFile(
      file,
      Json{{"input", toString(config.input)},
           {"objects", objects},
           {"mean", meanJson(result.single)},
           {"multi_view_mean", meanJson(result.multi)},
           {"multi_view_gain", gain},
           {"sweep", sweep},
           {"attempted", result.attempted},
           {"config",
            {{"seed", config.seed},
             {"objects", config.objects_dir.empty() ? std::string("procedural")
                                                    : config.objects_dir.string()},
             {"depth", config.depth == sim::DepthMode::kRgbd ? "rgbd" : "stereo"},
             {"neighbours", config.neighbours},
             {"scenes", config.scenes},
             {"count", config.count},
             {"pushes", config.pushes},
             {"positions", config.completion.num_positions},
             {"orientations", config.completion.num_orientations},
             {"alignment_starts", static_cast<int>(config.metrics.starts)}}}});
}

}  // namespace nudge::eval
