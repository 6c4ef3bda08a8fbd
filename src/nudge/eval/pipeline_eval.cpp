#include "nudge/eval/pipeline_eval.hpp"

#include <algorithm>
#include <chrono>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/core/triangle_mesh.hpp"
#include "nudge/eval/segmentation_metrics.hpp"
#include "nudge/sim/object_set.hpp"
#include "nudge/sim/sim_robot.hpp"

namespace nudge::eval {
namespace {

const sim::GroundTruthObject* findInstance(const std::vector<sim::GroundTruthObject>& objects,
                                           int instance) {
  for (const sim::GroundTruthObject& o : objects)
    if (o.instance == instance) return &o;
  return nullptr;
}

/// §6.1.1 at threshold 0.5 for the selected hypothesis of every push.
std::vector<PushTruth> scorePushes(const robot::EpisodeResult& episode,
                                   const std::vector<cv::Mat>& instances_after,
                                   const std::vector<sim::GroundTruthObject>& objects, int stride) {
  std::vector<PushTruth> out;
  for (std::size_t k = 0; k < episode.pushes.size() && k < instances_after.size(); ++k) {
    const robot::PushRecord& r = episode.pushes[k];
    PushTruth t;
    t.push = static_cast<int>(k) + 1;
    PointCloud confirmed;
    for (const TrackedHypothesis& h : r.hypotheses)
      if (h.id == r.selected_id) confirmed = h.confirmed();
    t.confirmed_points = static_cast<int>(confirmed.size());
    if (!confirmed.empty())
      t.instance = majorityInstance(confirmed, instances_after[k], r.after.camera, r.after.X_WC);
    if (t.instance > 0) {
      const cv::Mat density = pointDensityImage(confirmed, r.after.camera, r.after.X_WC, stride);
      const MaskScore s =
          scoreMask(binarize(density, 0.5), instanceMask(instances_after[k], t.instance));
      t.precision = s.precision;
      t.recall = s.recall;
      t.f1 = s.f1;
      if (const sim::GroundTruthObject* o = findInstance(objects, t.instance))
        t.object_id = o->asset.id;
    }
    out.push_back(t);
  }
  return out;
}

}  // namespace

namespace {

/// One attempt scored against its truth.
PipelineSceneResult scoreAttempt(const robot::ObjectAttempt& r, const SimPipelineRun::AttemptTruth& truth,
                                 const robot::PipelineConfig& config, const PipelineCriteria& criteria) {
  PipelineSceneResult score;
  score.message = r.message;
  for (const robot::StageReport& s : r.stages) {
    score.stage_seconds[robot::toString(s.stage)] += s.seconds;
    score.reached = robot::toString(s.stage);
  }
  score.pushes = scorePushes(r.episode, truth.instances_after, truth.objects_segmented,
                             config.episode.segmenter.cloud.pixel_stride);
  int instance = 0;
  if (r.episode.segmented && !score.pushes.empty()) {
    score.f1 = score.pushes.back().f1;
    score.object_id = score.pushes.back().object_id;
    instance = score.pushes.back().instance;
  }
  score.segmented = r.episode.segmented && score.f1 >= criteria.min_f1;
  const sim::GroundTruthObject* before = findInstance(truth.objects_segmented, instance);
  if (before != nullptr && r.completion.status == CompletionStatus::kCompleted) {
    const TriangleMesh mesh = transformed(readObj(before->asset.visual), before->X_WO);
    score.shape = compareShapes(r.completion.points_R, mesh);
    score.completion_mm =
        std::max(score.shape->aligned.completed_to_model_mm, score.shape->aligned.model_to_completed_mm);
    score.completed = score.segmented && score.completion_mm <= criteria.max_completion_mm;
  }
  score.held = r.grasp.held();
  score.corrections = r.grasp.corrections;
  score.collisions = static_cast<int>(r.grasp.collisions.size());
  if (before != nullptr && r.stage(robot::PipelineStage::kGrasp) != nullptr) {
    const sim::GroundTruthObject* after = findInstance(truth.objects_final, instance);
    score.object_rise_m = after != nullptr ? after->lowest_z_W - before->lowest_z_W : 0.0;
    score.lifted =
        score.held && score.object_rise_m >= criteria.min_rise_fraction * config.executor.lift_m;
    for (const sim::GroundTruthObject& o : truth.objects_final) {
      const sim::GroundTruthObject* was = findInstance(truth.objects_segmented, o.instance);
      if (o.instance != instance && was != nullptr &&
          o.lowest_z_W - was->lowest_z_W >=
              criteria.min_rise_fraction * config.executor.lift_m)
        score.others_lifted.push_back(o.asset.id);
    }
  }
  return score;
}

}  // namespace

SimPipelineRun runSimPipeline(const sim::SceneConfig& scene, const robot::PipelineConfig& config,
                              const PipelineCriteria& criteria,
                              const robot::PushObserver& push_observer,
                              const robot::StageObserver& stage_observer) {
  if (const std::string e = scene.validate(); !e.empty()) NUDGE_FAIL(e);
  if (const std::string e = config.validate(); !e.empty()) NUDGE_FAIL("PipelineConfig: ", e);
  const auto world = sim::World::create(scene);
  sim::SimRobot robot(*world);
  sim::SimCamera camera(*world);
  SimPipelineRun run;
  robot.park();  // the episode's first frame is taken with the hand parked
  run.objects_initial = world->objects();
  run.result = robot::runPipeline(
      robot, camera, world->handGeometry(), config,
      [&](const robot::PushRecord& r) {
        if (r.index == 0) run.truth.emplace_back();  // a new attempt's first push
        run.truth.back().instances_after.push_back(world->renderInstances());
        if (push_observer) push_observer(r);
      },
      [&](const robot::StageReport& s, const robot::ObjectAttempt& partial, int attempt) {
        while (static_cast<int>(run.truth.size()) <= attempt) run.truth.emplace_back();
        SimPipelineRun::AttemptTruth& t = run.truth[static_cast<std::size_t>(attempt)];
        // The grasp stage moves the object: its pose for the completion's truth is this one.
        if (s.stage == robot::PipelineStage::kSegment) t.objects_segmented = world->objects();
        t.objects_final = world->objects();
        if (stage_observer) stage_observer(s, partial, attempt);
      });

  // Scoring against the truth: every attempt, the last one's figures for the scene.
  std::vector<PipelineSceneResult> scores;
  for (std::size_t k = 0; k < run.result.attempts.size(); ++k)
    scores.push_back(scoreAttempt(run.result.attempts[k], run.truth.at(k), config, criteria));
  run.score = scores.back();
  run.score.seed = scene.seed;
  run.score.attempts = static_cast<int>(scores.size());
  run.score.message = run.result.message;
  for (std::size_t k = 0; k + 1 < scores.size(); ++k) {
    const PipelineSceneResult& e = scores[k];
    for (const auto& [stage, seconds] : e.stage_seconds) run.score.stage_seconds[stage] += seconds;
    std::ostringstream line;
    line << (e.object_id.empty() ? "-" : e.object_id) << ", F1 " << e.f1 << ": " << e.message;
    run.score.earlier_attempts.push_back(line.str());
  }
  return run;
}

std::string PipelineEvalConfig::validate() const {
  std::ostringstream e;
  if (scenes < 1)
    e << "scenes = " << scenes << " must be >= 1";
  else if (count < 1)
    e << "count = " << count << " must be >= 1";
  else if (const std::string s = pipeline.validate(); !s.empty())
    e << "pipeline." << s;
  return e.str();
}

PipelineEvalResult evaluatePipeline(const PipelineEvalConfig& config,
                                    const PipelineEvalProgress& progress) {
  if (const std::string e = config.validate(); !e.empty()) NUDGE_FAIL("PipelineEvalConfig: ", e);
  // A missing or broken object set is the user's input, not a world that failed: it ends the
  // evaluation with its one-line error before the first scene.
  if (!config.objects_dir.empty()) sim::loadObjectSet(config.objects_dir);
  PipelineEvalResult out;
  std::map<std::string, int> reached;
  double total_seconds = 0;
  for (int k = 0; k < config.scenes; ++k) {
    sim::SceneConfig scene;
    scene.seed = config.seed + static_cast<std::uint64_t>(k);
    scene.objects_dir = config.objects_dir;
    scene.count = config.count;
    scene.depth = config.depth;
    const auto t0 = std::chrono::steady_clock::now();
    PipelineSceneResult s;
    try {
      s = runSimPipeline(scene, config.pipeline, config.criteria).score;
    } catch (const Error& e) {
      // The world failed (a simulation that went unstable), not the robot: the scene counts as
      // failed, with the reason, and the evaluation goes on.
      s = PipelineSceneResult{};
      s.seed = scene.seed;
      s.reached = "error";
      s.message = std::string("error: ") + e.what();
      ++out.errors;
    }
    total_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    out.segmented_rate += s.segmented;
    out.completed_rate += s.completed;
    out.lifted_rate += s.lifted;
    for (const auto& [stage, seconds] : s.stage_seconds) {
      out.stage_seconds[stage] += seconds;
      ++reached[stage];
    }
    out.per_scene.push_back(s);
    if (progress) progress(k, config.scenes, s);
  }
  out.scenes = config.scenes;
  out.segmented_rate /= config.scenes;
  out.completed_rate /= config.scenes;
  out.lifted_rate /= config.scenes;
  for (auto& [stage, seconds] : out.stage_seconds) seconds /= reached[stage];
  out.seconds_mean = total_seconds / config.scenes;
  return out;
}

nlohmann::json pipelineSceneJson(const PipelineSceneResult& s) {
  Json pushes = Json::array();
  for (const PushTruth& p : s.pushes)
    pushes.push_back({{"push", p.push},
                      {"confirmed_points", p.confirmed_points},
                      {"object", p.object_id},
                      {"precision", p.precision},
                      {"recall", p.recall},
                      {"f1", p.f1}});
  Json j = {{"seed", s.seed},
            {"object", s.object_id},
            {"f1", s.f1},
            {"segmented", s.segmented},
            {"completion_mm", s.completion_mm},
            {"completed", s.completed},
            {"object_rise_m", s.object_rise_m},
            {"others_lifted", s.others_lifted},
            {"held", s.held},
            {"lifted", s.lifted},
            {"corrections", s.corrections},
            {"collisions", s.collisions},
            {"reached", s.reached},
            {"stage_seconds", s.stage_seconds},
            {"pushes", pushes},
            {"attempts", s.attempts},
            {"earlier_attempts", s.earlier_attempts},
            {"message", s.message}};
  if (s.shape)
    j["shape"] = {{"aligned_completed_to_model_mm", s.shape->aligned.completed_to_model_mm},
                  {"aligned_model_to_completed_mm", s.shape->aligned.model_to_completed_mm},
                  {"aligned_iou", s.shape->aligned.iou},
                  {"unaligned_completed_to_model_mm", s.shape->unaligned.completed_to_model_mm},
                  {"unaligned_model_to_completed_mm", s.shape->unaligned.model_to_completed_mm}};
  return j;
}

void writePipelineEvalJson(const PipelineEvalResult& result, const PipelineEvalConfig& config,
                           const std::filesystem::path& file) {
  Json per_scene = Json::array();
  for (const PipelineSceneResult& s : result.per_scene) per_scene.push_back(pipelineSceneJson(s));
  writeJsonFile(file, Json{{"segmented_rate", result.segmented_rate},
                           {"completed_rate", result.completed_rate},
                           {"lifted_rate", result.lifted_rate},
                           {"stage_seconds", result.stage_seconds},
                           {"scenes", result.scenes},
                           {"errors", result.errors},
                           {"seconds_mean", result.seconds_mean},
                           {"criteria",
                            {{"min_f1", config.criteria.min_f1},
                             {"max_completion_mm", config.criteria.max_completion_mm},
                             {"min_rise_fraction", config.criteria.min_rise_fraction},
                             {"threshold", 0.5}}},
                           {"config",
                            {{"seed", config.seed},
                             {"count", config.count},
                             {"objects", config.objects_dir.string()},
                             {"depth", sim::toString(config.depth)},
                             {"pushes", config.pipeline.episode.num_pushes},
                             {"max_objects", config.pipeline.max_objects}}},
                           {"per_scene", per_scene}});
}

}  // namespace nudge::eval
