#include "nudge/eval/hypotheses_eval.hpp"

#include <algorithm>
#include <map>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/sim/world.hpp"

namespace nudge::eval {

std::string HypothesesEvalConfig::validate() const {
  std::ostringstream os;
  if (scenes < 1)
    os << "scenes = " << scenes << " must be >= 1";
  else if (count < 1)
    os << "count = " << count << " must be >= 1";
  else if (min_visible_px < 1)
    os << "min_visible_px = " << min_visible_px << " must be >= 1";
  else if (!(min_on_object_fraction > 0.0 && min_on_object_fraction <= 1.0))
    os << "min_on_object_fraction = " << min_on_object_fraction << " must be in (0, 1]";
  else if (std::string e = hypotheses.validate(); !e.empty())
    os << "hypotheses." << e;
  return os.str();
}

FrameRecall objectRecall(const std::vector<ObjectHypothesis>& hypotheses, const cv::Mat& instances,
                         const HypothesesEvalConfig& config) {
  NUDGE_CHECK(instances.type() == CV_16UC1, "objectRecall: the instance image must be CV_16UC1");
  FrameRecall out;
  std::map<int, int> visible_px;
  for (int v = 0; v < instances.rows; ++v) {
    const auto* row = instances.ptr<std::uint16_t>(v);
    for (int u = 0; u < instances.cols; ++u) {
      if (row[u] != 0) ++visible_px[row[u]];
    }
  }
  std::map<int, bool> found;
  for (const auto& [k, n] : visible_px) {
    if (n >= config.min_visible_px) found[k] = false;
  }
  const cv::Rect bounds(0, 0, instances.cols, instances.rows);
  for (const ObjectHypothesis& h : hypotheses) {
    std::map<int, int> on;
    for (const Eigen::Vector2i& px : h.points.pixels) {
      NUDGE_CHECK(bounds.contains(cv::Point(px.x(), px.y())), "objectRecall: hypothesis ", h.id,
                  " has pixel (", px.x(), ", ", px.y(), ") outside the ", instances.cols, "x",
                  instances.rows, " instance image");
      ++on[instances.at<std::uint16_t>(px.y(), px.x())];
    }
    const double n = std::max<double>(1.0, static_cast<double>(h.points.size()));
    int lies_on = -1;
    for (const auto& [k, c] : on) {
      if (k != 0 && c / n >= config.min_on_object_fraction) lies_on = k;
    }
    out.lies_on.push_back(lies_on);
    out.background_fraction.push_back(on.count(0) ? on[0] / n : 0.0);
    if (lies_on > 0 && found.count(lies_on)) found[lies_on] = true;
  }
  out.objects_visible = static_cast<int>(found.size());
  for (const auto& [k, f] : found) out.objects_found += f ? 1 : 0;
  out.recall =
      out.objects_visible == 0 ? 1.0 : static_cast<double>(out.objects_found) / out.objects_visible;
  return out;
}

HypothesesEvalResult evaluateHypotheses(const HypothesesEvalConfig& config,
                                        const SceneProgress& progress) {
  if (std::string e = config.validate(); !e.empty()) NUDGE_FAIL("HypothesesEvalConfig: ", e);
  HypothesesEvalResult out;
  for (int k = 0; k < config.scenes; ++k) {
    sim::SceneConfig scene;
    scene.seed = config.seed + static_cast<std::uint64_t>(k);
    scene.objects_dir = config.objects_dir;
    scene.count = config.count;
    scene.layout = config.layout;
    scene.depth = config.depth;
    if (std::string e = scene.validate(); !e.empty()) NUDGE_FAIL(e);
    const auto world = sim::World::create(scene);
    const RgbdFrame frame = world->captureFrame();
    const HypothesisResult hyps = generateHypotheses(frame, config.hypotheses);
    const cv::Mat instances = world->renderInstances();
    const FrameRecall recall = objectRecall(hyps.hypotheses, instances, config);
    SceneHypothesesResult s;
    s.seed = scene.seed;
    s.object_recall = recall.recall;
    s.hypotheses = static_cast<int>(hyps.hypotheses.size());
    s.ms = hyps.ms.total_ms;
    s.objects_visible = recall.objects_visible;
    s.objects_found = recall.objects_found;
    out.per_scene.push_back(s);
    if (progress) progress(k, config.scenes, s);
  }
  const double n = static_cast<double>(out.per_scene.size());
  for (const SceneHypothesesResult& s : out.per_scene) {
    out.object_recall_mean += s.object_recall / n;
    out.hypotheses_mean += s.hypotheses / n;
    out.ms_mean += s.ms / n;
    out.ms_max = std::max(out.ms_max, s.ms);
  }
  return out;
}

void writeHypothesesEvalJson(const HypothesesEvalResult& result, const HypothesesEvalConfig& config,
                             const std::filesystem::path& file) {
  Json scenes = Json::array();
  for (const SceneHypothesesResult& s : result.per_scene) {
    scenes.push_back({{"seed", s.seed},
                      {"object_recall", s.object_recall},
                      {"hypotheses", s.hypotheses},
                      {"ms", s.ms},
                      {"objects_visible", s.objects_visible},
                      {"objects_found", s.objects_found}});
  }
  writeJsonFile(file, Json{{"object_recall_mean", result.object_recall_mean},
                           {"hypotheses_mean", result.hypotheses_mean},
                           {"ms_mean", result.ms_mean},
                           {"ms_max", result.ms_max},
                           {"per_scene", scenes},
                           {"config",
                            {{"scenes", config.scenes},
                             {"seed", config.seed},
                             {"objects", config.objects_dir.empty() ? std::string("procedural")
                                                                    : config.objects_dir.string()},
                             {"count", config.count},
                             {"layout", sim::toString(config.layout)},
                             {"depth", sim::toString(config.depth)},
                             {"min_visible_px", config.min_visible_px},
                             {"min_on_object_fraction", config.min_on_object_fraction}}}});
}

}  // namespace nudge::eval
