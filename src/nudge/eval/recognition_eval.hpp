#pragma once
// Evaluation of the object learning (thesis §6.1.3, Fig. 6.6 and 6.7). Per object of the set:
//   1. learning: a scene holding only that object (spread layout), a segmentation episode of
//      `pushes` pushes; the selected hypothesis's confirmed points after each push are the views
//      of its model (recognition/object_model.hpp);
//   2. "recognition was attempted in five scenes that contain the object and five that do not":
//      scenes (test_layout) of the object and `clutter` others drawn from the set, and of
//      clutter + 1 others without it; every view is localized in each (recognition/localizer.hpp);
//   3. F1 over the threshold sweep, where a localization counts as a true positive only when it is
//      accepted AND lies on the object (the majority of its pixels in the ground-truth instance
//      image): an accepted match elsewhere in a positive scene is a false positive and a false
//      negative. Curves: "pushes" -- the segmentation after push k alone (Fig. 6.6) -- and
//      "views" -- the best match of the first n views (Fig. 6.7).
// Ground truth is read here only; the episode and the localizer see what a real robot would.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "nudge/recognition/localizer.hpp"
#include "nudge/recognition/object_model.hpp"
#include "nudge/robot/segmentation_episode.hpp"
#include "nudge/sim/scene_config.hpp"

namespace nudge::eval {

/// Options of evaluateRecognition().
struct RecognitionEvalConfig {
  /// Object set folder; required (the procedural set changes with every scene's seed, so an
  /// object learned in one scene would not exist in the next).
  std::filesystem::path objects_dir;
  /// Objects to evaluate (ids of the set); empty = all of the set.
  std::vector<std::string> object_ids;
  std::uint64_t seed = 1;   ///< seeds of the learning and test scenes derive from it
  int pushes = 5;           ///< pushes of the learning episode (§6.1: 5)
  int positive_scenes = 5;  ///< scenes with the object (§6.1.3: 5)
  int negative_scenes = 5;  ///< scenes without it (§6.1.3: 5)
  /// Other objects in each test scene (positives: the object and these; negatives: one more, so
  /// that both have as many objects): 4 makes a heap of 5, cluttered but mostly visible.
  int clutter = 4;
  /// "Other poses and clutter": spread (upright, apart, at other places and turned about the
  /// vertical) by default. The localizer's starts turn a view about the vertical only, as the
  /// relocalization after a push does (§3.3.3); in a heap an object may lie on another face,
  /// which no view learned upright shows (a first heap run: correct matches at 8-12 mm, as high
  /// as the wrong ones).
  sim::Layout test_layout = sim::Layout::kSpread;
  robot::EpisodeConfig episode;  ///< num_pushes is set from `pushes`
  LocalizerConfig localizer;
  /// Error thresholds swept for F1 [m]: 1 to 15 mm in 0.25 mm steps (correct matches lie at
  /// 3-5 mm, the truncation is 15 mm).
  std::vector<double> thresholds_m = [] {
    std::vector<double> t;
    for (int i = 4; i <= 60; ++i) t.push_back(0.00025 * i);
    return t;
  }();
  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// One view localized in one test scene.
struct ViewTrial {
  double error_m = 0;      ///< match error [m] (max_match_distance_m when not aligned)
  bool on_object = false;  ///< the aligned view lies mostly on the object (ground truth)
  double ms = 0;           ///< wall time of the localization
};

/// One test scene: a trial per model view.
struct SceneTrial {
  std::uint64_t seed = 0;
  bool contains_object = false;
  std::vector<ViewTrial> views;
};

/// One object's learning and test scenes.
struct ObjectRecognition {
  std::string id;
  std::uint64_t learn_seed = 0;
  int pushes_done = 0;
  /// Per model view: the push it came from (1-based).
  std::vector<int> view_push;
  std::vector<int> view_points;
  bool segmentation_on_object = false;  ///< the final segmentation lies on the object
  std::vector<SceneTrial> scenes;
  std::string message;
};

/// One point of a curve: F1 per threshold and its maximum.
struct RecognitionCurve {
  int n = 0;               ///< pushes (Fig. 6.6) or views (Fig. 6.7)
  std::vector<double> f1;  ///< per threshold
  double f1_best = 0;
  double threshold_m = 0;  ///< where f1_best is reached (the smallest such)
};

struct RecognitionEvalResult {
  std::vector<double> thresholds_m;
  std::vector<RecognitionCurve> views;   ///< n = 1..pushes
  std::vector<RecognitionCurve> pushes;  ///< n = 1..pushes
  std::vector<ObjectRecognition> objects;
  double localization_ms_mean = 0, localization_ms_max = 0;  ///< per view and frame
};

using RecognitionProgress = std::function<void(const std::string& message)>;

/// Runs the evaluation (file comment). Throws nudge::Error for an invalid config or set.
RecognitionEvalResult evaluateRecognition(const RecognitionEvalConfig& config,
                                          const RecognitionProgress& progress = {});

/// Writes the result as JSON: views and pushes (lists of {n, f1_best, threshold, f1}),
/// thresholds, objects (per object: id, learn_seed, pushes_done, view_push, view_points,
/// segmentation_on_object, scenes with per-view error_m and on_object), localization_ms and
/// config.
void writeRecognitionEvalJson(const RecognitionEvalResult& result,
                              const RecognitionEvalConfig& config,
                              const std::filesystem::path& file);

}  // namespace nudge::eval
