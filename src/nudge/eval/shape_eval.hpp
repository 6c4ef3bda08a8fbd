#pragma once
// Evaluation of the symmetry-based shape completion (thesis §6.2) against the true meshes of the
// simulated objects. Two inputs:
// - gt-mask: per object of the set, a scene with that object standing upright among two others
//   (spread layout, seed + index); the object's points are its pixels in the ground-truth instance
//   image (every second pixel, as the segmentation uses), i.e. a perfect single-view segmentation.
//   A second view comes from turning the object on the table by the ground-truth motion (what a
//   push whose motion was estimated exactly would give): the multi-view gain.
// - segmentation: per scene (a heap), the segmentation by pushing after `pushes` pushes
//   (robot/segmentation_episode); its confirmed points of the last frame are the single view, the
//   confirmed points after every push mapped by the estimated motions are the multi-view input.
//   The object it lies on (majority of the instance image) is the truth.
// Per object the completion's §6.2.1 measures (shape_metrics.hpp), both after the multi-start ICP
// alignment (the thesis's figures) and where the completion is, in W (what a grasp meets), and the
// milliseconds per step. A sweep over the symmetry sampling density gives Fig. 6.8.
// Ground truth is read here only.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "nudge/eval/shape_metrics.hpp"
#include "nudge/robot/segmentation_episode.hpp"
#include "nudge/shape/symmetry_completion.hpp"
#include "nudge/sim/scene_config.hpp"

namespace nudge::eval {

enum class ShapeInput { kGtMask, kSegmentation };
ShapeInput parseShapeInput(const std::string& s);  ///< "gt-mask" or "segmentation"
const char* toString(ShapeInput input);

/// Options of evaluateShapes().
struct ShapeEvalConfig {
  ShapeInput input = ShapeInput::kGtMask;
  std::filesystem::path objects_dir;  ///< empty = the built-in procedural set
  std::uint64_t seed = 1;             ///< scene k has seed + k
  /// gt-mask: the objects to evaluate (empty = every object of the set); segmentation: ignored.
  std::vector<std::string> object_ids;
  /// gt-mask: other objects standing beside the evaluated one (drawn from the set by the seed).
  int neighbours = 2;
  /// segmentation: heaps to run, objects per heap and pushes per episode (§6.2: 3).
  int scenes = 10;
  int count = 8;
  int pushes = 3;
  robot::EpisodeConfig episode;  ///< segmentation episode options (num_pushes set from pushes)
  sim::DepthMode depth = sim::DepthMode::kRgbd;
  /// gt-mask: pixel stride of the object's points (2, like the segmentation's clouds) and the
  /// fewest visible pixels an object needs to be evaluated (1500 px: ~4 x 4 cm at 70 cm).
  int pixel_stride = 2;
  int min_visible_px = 1500;
  /// gt-mask multi-view: the object is turned by this angle about the vertical for the second
  /// view [deg] (a push turns an object by 10-40 deg, §3.2).
  double second_view_turn_deg = 40.0;
  bool multi_view = true;  ///< also complete from two views (gt-mask) / every push (segmentation)
  /// If not empty: per object a folder <id>-<seed>/ with completed.ply (coloured by category),
  /// steps.png and views.png (the true shape in grey behind), for looking at the results.
  std::filesystem::path output_dir;
  SymmetryCompletionConfig completion;
  ShapeMetricsConfig metrics;
  /// Sweep of the sampling density (positions, orientations per support plane), Fig. 6.8; run on
  /// the single views. Empty = no sweep.
  std::vector<std::pair<int, int>> sweep{{2, 2}, {5, 2}, {5, 5}, {10, 5}, {20, 10}, {30, 15}};
  /// Empty string if valid, otherwise a message naming field, value and constraint.
  std::string validate() const;
};

/// The figures of one completion.
struct ShapeScore {
  bool completed = false;
  std::string status;                  ///< CompletionStatus as text
  ShapeScores aligned, unaligned;      ///< §6.2.1 after alignment / in W
  CompletionTimings ms;
  int original_points = 0, completed_points = 0;
};

/// One evaluated object.
struct ObjectShapeResult {
  std::string id;           ///< object id of the set
  std::uint64_t seed = 0;   ///< of its scene
  int visible_px = 0;       ///< gt-mask: its pixels in the instance image
  ShapeScore single;        ///< from the single (last) view
  ShapeScore multi;         ///< from several views (if multi_view)
  int views = 1;            ///< views fused for `multi`
  /// Per sweep entry: the single view completed at that density.
  std::vector<ShapeScore> sweep;
  std::string message;      ///< why it was not evaluated, or the completion's message
};

/// Means over the evaluated objects.
struct ShapeMean {
  int objects = 0;  ///< objects with a completion
  double completed_to_model_mm = 0, model_to_completed_mm = 0, iou = 0, zncc = 0;
  double unaligned_completed_to_model_mm = 0, unaligned_model_to_completed_mm = 0,
         unaligned_iou = 0;
  double max_distance_mm = 0;  ///< largest of the two aligned mean distances over the objects
  CompletionTimings ms;
};

struct ShapeEvalResult {
  std::vector<ObjectShapeResult> objects;
  ShapeMean single, multi;
  std::vector<ShapeMean> sweep;  ///< per sweep entry
  int attempted = 0;             ///< objects (gt-mask) or scenes (segmentation) tried
};

using ShapeProgress = std::function<void(int k, int n, const ObjectShapeResult& object)>;

/// Runs the evaluation. Throws nudge::Error for an invalid config or object set.
ShapeEvalResult evaluateShapes(const ShapeEvalConfig& config, const ShapeProgress& progress = {});

/// One completion view of object `instance` from the ground-truth instance mask of `frame`: the
/// mask's pixels on a `stride` grid with valid depth, in W, with the frame's depth and camera
/// (the gt-mask input of the evaluation; the grasp evaluation's completed models). `visible_px`
/// (optional) gets the mask's full pixel count.
CompletionView maskView(const RgbdFrame& frame, const cv::Mat& instances, int instance, int stride,
                        int* visible_px = nullptr);

/// The mean of the given scores (those that completed).
ShapeMean meanOf(const std::vector<const ShapeScore*>& scores);

/// Writes the JSON of ShapeEvalResult: objects (list of {id, completed_to_model_mm,
/// model_to_completed_mm, iou, zncc, ms: {support, symmetry, sides_bottom, total}, unaligned,
/// multi_view, ...}), mean (same fields), multi_view_mean, sweep, config.
void writeShapeEvalJson(const std::filesystem::path& file, const ShapeEvalConfig& config,
                        const ShapeEvalResult& result);

}  // namespace nudge::eval
