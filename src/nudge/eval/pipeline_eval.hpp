#pragma once
// End-to-end evaluation of the pipeline (robot/pipeline.hpp) in simulated heaps: per scene,
// segmentation by pushing, the learned model, shape completion, the grasp plan and the reactive
// grasp with the lift, all on the world's robot and camera; then, here only, the ground truth:
//   segmented  the final segmentation's F1 (§6.1.1 at threshold 0.5, against the object it lies
//              on in the last push's frame) is >= min_f1 (0.8);
//   completed  segmented, and the completion's larger aligned mean distance (§6.2.1, either way
//              between completion and the true mesh at its pose after the pushes) is <= max_mm
//              (15 mm);
//   lifted     that same object (truth) rose by at least half the lift and the jaws still hold it
//              after the hold (the robot's own test).
// Each figure is a rate over the scenes; the wall time of every stage is averaged over the
// scenes that reached it.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>
#include <opencv2/core/mat.hpp>

#include "nudge/eval/shape_metrics.hpp"
#include "nudge/robot/pipeline.hpp"
#include "nudge/sim/scene_config.hpp"
#include "nudge/sim/world.hpp"

namespace nudge::eval {

/// Ground-truth thresholds of the figures (file comment).
struct PipelineCriteria {
  double min_f1 = 0.8;
  double max_completion_mm = 15.0;
  double min_rise_fraction = 0.5;  ///< of GraspExecutorConfig::lift_m
};

/// The segmentation after one push against the truth (§6.1.1 at threshold 0.5).
struct PushTruth {
  int push = 0;             ///< 1-based
  int confirmed_points = 0;
  int instance = 0;         ///< the object the confirmed points lie on; 0 = none
  std::string object_id;
  double precision = 0, recall = 0, f1 = 0;
};

/// One scene's run, scored.
struct PipelineSceneResult {
  std::uint64_t seed = 0;
  std::vector<PushTruth> pushes;
  std::string object_id;     ///< the segmented object (truth), empty if none
  double f1 = 0;             ///< of the final segmentation
  bool segmented = false;
  std::optional<ShapeMetricsResult> shape;  ///< completion vs the true mesh, if completed
  double completion_mm = 0;  ///< the larger aligned mean distance
  bool completed = false;
  /// Truth: how far the segmented object's lowest point rose during the grasp stage.
  double object_rise_m = 0;
  /// Truth: the other objects that rose as a lift would (min_rise_fraction of the lift) during
  /// the grasp stage -- a neighbour the jaws closed on instead, or one carried along.
  std::vector<std::string> others_lifted;
  bool held = false;         ///< the robot's own test
  bool lifted = false;
  int corrections = 0, collisions = 0;
  std::map<std::string, double> stage_seconds;  ///< per stage reached, summed over the attempts
  std::string reached;       ///< the last stage reached
  std::string message;       ///< the pipeline's one line
  /// Objects tried (robot::PipelineConfig::max_objects); the figures above are the last one's,
  /// earlier_attempts one line per earlier object (object, F1, the stage that failed).
  int attempts = 1;
  std::vector<std::string> earlier_attempts;
};

/// A pipeline run in a fresh world of `scene`, with the truth its scoring needs.
struct SimPipelineRun {
  robot::PipelineResult result;
  /// Per attempt (robot::PipelineResult::attempts), the truth its scoring needs.
  struct AttemptTruth {
    std::vector<cv::Mat> instances_after;  ///< CV_16UC1, per push, of its frame after
    std::vector<sim::GroundTruthObject> objects_segmented;  ///< after its segmentation stage
    std::vector<sim::GroundTruthObject> objects_final;      ///< after its last stage
  };
  std::vector<AttemptTruth> truth;
  std::vector<sim::GroundTruthObject> objects_initial;  ///< before the first push
  PipelineSceneResult score;  ///< of the last attempt (see PipelineSceneResult::attempts)
};

/// Builds the world of `scene`, runs robot::runPipeline on its robot and camera, records the
/// ground truth and scores the run. Throws nudge::Error for an invalid scene or config.
SimPipelineRun runSimPipeline(const sim::SceneConfig& scene, const robot::PipelineConfig& config,
                              const PipelineCriteria& criteria = {},
                              const robot::PushObserver& push_observer = {},
                              const robot::StageObserver& stage_observer = {});

/// Options of evaluatePipeline().
struct PipelineEvalConfig {
  std::filesystem::path objects_dir;  ///< empty = the built-in procedural set
  std::uint64_t seed = 1;             ///< scene k has seed + k
  int scenes = 20;
  int count = 8;                      ///< objects per heap
  sim::DepthMode depth = sim::DepthMode::kRgbd;
  robot::PipelineConfig pipeline;
  PipelineCriteria criteria;
  std::string validate() const;  ///< empty if valid, else the field at fault
};

/// Outcome of evaluatePipeline().
struct PipelineEvalResult {
  int scenes = 0;
  double segmented_rate = 0, completed_rate = 0, lifted_rate = 0;
  std::map<std::string, double> stage_seconds;  ///< mean over the scenes reaching the stage
  double seconds_mean = 0;                      ///< mean wall time per scene
  /// Scenes whose world failed (nudge::Error from the simulation, e.g. an unstable step): each
  /// counts as not lifted, with reached "error" and the message; the others go on.
  int errors = 0;
  std::vector<PipelineSceneResult> per_scene;
};

using PipelineEvalProgress = std::function<void(int k, int n, const PipelineSceneResult&)>;

/// Runs the scenes. Throws nudge::Error for an invalid config; an error in one scene's world is
/// recorded in that scene (PipelineEvalResult::errors), not thrown.
PipelineEvalResult evaluatePipeline(const PipelineEvalConfig& config,
                                    const PipelineEvalProgress& progress = {});

/// One scene's result as JSON (the per_scene entries, also demo's summary.json).
nlohmann::json pipelineSceneJson(const PipelineSceneResult& scene);

/// Writes the JSON: segmented_rate, completed_rate, lifted_rate, stage_seconds, scenes,
/// seconds_mean, criteria, per_scene.
void writePipelineEvalJson(const PipelineEvalResult& result, const PipelineEvalConfig& config,
                           const std::filesystem::path& file);

}  // namespace nudge::eval
