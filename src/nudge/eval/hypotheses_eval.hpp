#pragma once
// Evaluation of the initial object hypotheses (thesis §3.1) on simulated heaps: how many of the
// visible objects get a hypothesis that lies on them, how many hypotheses a scene produces and how
// long a frame takes. Ground truth (the instance image) is read here only, never by hypotheses/.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <opencv2/core/mat.hpp>
#include <vector>

#include "nudge/hypotheses/hypothesis_generator.hpp"
#include "nudge/sim/scene_config.hpp"

namespace nudge::eval {

/// Options of objectRecall() and evaluateHypotheses().
struct HypothesesEvalConfig {
  int scenes = 20;                    ///< scenes with seeds seed .. seed + scenes - 1
  std::uint64_t seed = 1;             ///< first scene seed
  std::filesystem::path objects_dir;  ///< object set; empty = the built-in procedural set
  int count = 8;                      ///< objects per scene (all of the set if it is smaller)
  sim::Layout layout = sim::Layout::kHeap;
  sim::DepthMode depth = sim::DepthMode::kRgbd;
  /// Objects with fewer visible pixels than this are not counted: at 640x480 1000 px are about
  /// 3 x 3 cm at 0.7 m, a sliver of an object buried in the heap that no cue can be expected to
  /// find.
  int min_visible_px = 1000;
  /// A hypothesis lies on an object if at least this fraction of its pixels shows that object in
  /// the instance image; an object is found if some hypothesis lies on it.
  double min_on_object_fraction = 0.8;
  HypothesisConfig hypotheses;  ///< the generator's options

  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// The recall of one frame's hypotheses against its instance image.
struct FrameRecall {
  int objects_visible = 0;  ///< objects with >= min_visible_px pixels
  int objects_found = 0;    ///< of those, objects some hypothesis lies on
  /// objects_found / objects_visible; 1 if no object is visible.
  double recall = 1.0;
  /// Per hypothesis: the instance it lies on (>= min_on_object_fraction of its pixels), or -1.
  std::vector<int> lies_on;
  /// Per hypothesis: the fraction of its pixels on the background / table (instance 0).
  std::vector<double> background_fraction;
};

/// Object recall of `hypotheses` against a 16-bit instance image (0 = background, k = object k):
/// a hypothesis's pixels are its points' pixels. Throws nudge::Error if the image is not CV_16UC1
/// or a pixel lies outside it.
FrameRecall objectRecall(const std::vector<ObjectHypothesis>& hypotheses, const cv::Mat& instances,
                         const HypothesesEvalConfig& config = {});

/// One scene's figures.
struct SceneHypothesesResult {
  std::uint64_t seed = 0;
  double object_recall = 0.0;
  int hypotheses = 0;
  double ms = 0.0;  ///< generateHypotheses() wall-clock time
  int objects_visible = 0;
  int objects_found = 0;
};

/// The evaluation's figures: means over the scenes and each scene's.
struct HypothesesEvalResult {
  double object_recall_mean = 0.0;
  double hypotheses_mean = 0.0;
  double ms_mean = 0.0;
  double ms_max = 0.0;
  std::vector<SceneHypothesesResult> per_scene;
};

/// Called after each scene with its index k (0-based), the number of scenes and its figures.
using SceneProgress = std::function<void(int k, int n, const SceneHypothesesResult&)>;

/// For each seed: builds the world (config.layout, config.depth, config.count objects from
/// config.objects_dir), captures one frame, generates hypotheses and scores them against
/// World::renderInstances(). Throws nudge::Error for an invalid config or object set.
HypothesesEvalResult evaluateHypotheses(const HypothesesEvalConfig& config,
                                        const SceneProgress& progress = {});

/// Writes the result as JSON: object_recall_mean, hypotheses_mean, ms_mean, ms_max, per_scene
/// (seed, object_recall, hypotheses, ms, objects_visible, objects_found) and, under "config",
/// what was run (scenes, seed, objects, count, layout, depth, min_visible_px,
/// min_on_object_fraction).
void writeHypothesesEvalJson(const HypothesesEvalResult& result, const HypothesesEvalConfig& config,
                             const std::filesystem::path& file);

}  // namespace nudge::eval
