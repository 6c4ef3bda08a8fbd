// nudge segment: one segmentation episode (thesis §3.2-3.4) in a simulated scene -- initial
// hypotheses, pushes, change detection, relocalization, verification, correction and extension --
// written as an episode directory (robot/episode_io.hpp). The quality against the simulator's
// ground truth is written separately, as evaluation.json, and never reaches the episode. With
// --record DIR it also writes a recording of the episode (the frames and the pushes executed;
// robot/episode_io.hpp), which `nudge segment-recorded` analyses offline.

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "command.hpp"
#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/eval/segmentation_eval.hpp"
#include "nudge/eval/segmentation_metrics.hpp"
#include "nudge/robot/episode_io.hpp"
#include "nudge/robot/segmentation_episode.hpp"

namespace nudge::cli {

Run registerSegment(CLI::App& app) {
  struct Options {
    std::uint64_t seed = 1;
    std::string objects;
    int count = 8;
    int pushes = 5;
    std::string layout = "heap";
    std::string depth = "rgbd";
    std::string out;
    std::string record;
    int backward_rounds = SegmenterConfig{}.backward_verification_rounds;
  };
  auto o = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand(
      "segment",
      "Segment an object by pushing it (§3.2-3.4) in a simulated scene; writes per push the "
      "confirmed points and candidates (PLY), push.json and overlay images, plus "
      "segmentation.json and evaluation.json (quality against the simulator's ground truth)");
  sub->add_option("--seed", o->seed, "Scene seed")->capture_default_str();
  sub->add_option("--objects", o->objects,
                  "Object set folder (format of ../shared/assets/ycb/README.md); default: the "
                  "built-in procedural set");
  sub->add_option("--count", o->count, "Number of objects in the heap")->capture_default_str();
  sub->add_option("--pushes", o->pushes, "Pushes to execute (1..20)")
      ->check(CLI::Range(1, 20))
      ->capture_default_str();
  sub->add_option("--layout", o->layout, "heap (touching, stacked) or spread (apart, upright)")
      ->check(CLI::IsMember({"heap", "spread"}))
      ->capture_default_str();
  sub->add_option("--depth", o->depth, "rgbd (structured-light-like noise) or stereo (SGBM)")
      ->check(CLI::IsMember({"rgbd", "stereo"}))
      ->capture_default_str();
  sub->add_option("--backward-rounds", o->backward_rounds,
                  "Rounds per push in which candidates the push shows moving with the object are "
                  "confirmed at once (0 = the thesis: every candidate waits for the next push)")
      ->check(CLI::Range(0, 10))
      ->capture_default_str();
  sub->add_option("--out", o->out, "Output directory")->required();
  sub->add_option("--record", o->record,
                  "Also write a recording of the episode into this directory (initial frame, "
                  "per push the frames before and after it and push.json) for nudge "
                  "segment-recorded (a new or empty directory)");
  return [o]() {
    sim::SceneConfig scene;
    scene.seed = o->seed;
    scene.objects_dir = o->objects;
    scene.count = o->count;
    scene.layout = sim::parseLayout(o->layout);
    scene.depth = sim::parseDepthMode(o->depth);
    if (std::string e = scene.validate(); !e.empty()) NUDGE_FAIL(e);
    ensureWritableDir(o->out);
    if (!o->record.empty()) {
      // A push-K/ left from a longer recording would be replayed as part of this one.
      NUDGE_CHECK(!std::filesystem::exists(o->record) ||
                      (std::filesystem::is_directory(o->record) &&
                       std::filesystem::is_empty(o->record)),
                  o->record, ": a recording needs a new or empty directory");
      ensureWritableDir(o->record);
    }
    robot::EpisodeConfig config;
    config.num_pushes = o->pushes;
    config.segmenter.backward_verification_rounds = o->backward_rounds;

    progress("segment", "building scene " + std::to_string(o->seed));
    const eval::SimEpisode sim_episode =
        eval::runSimEpisode(scene, config, [&](const robot::PushRecord& r) {
          char line[600];
          std::snprintf(line, sizeof line, "push %d of %d (%s, %s, %.1f s): %s", r.index + 1,
                        o->pushes, r.target.c_str(), toString(r.execution.outcome), r.seconds,
                        r.update.message.c_str());
          progress("segment", line);
          // Now or never: the episode releases the background frames after this call.
          if (!o->record.empty()) robot::writeRecordedPush(o->record, r);
        });
    const robot::EpisodeResult& ep = sim_episode.episode;
    const std::vector<cv::Mat>& instances = sim_episode.instances_after;  // evaluation.json only
    if (!o->record.empty()) robot::writeRecordedInitial(o->record, ep.initial_frame);
    robot::writeEpisode(o->out, ep);

    // Evaluation against the simulator's ground truth (§6.1.1 at threshold 0.5).
    Json per_push = Json::array();
    for (std::size_t k = 0; k < ep.pushes.size(); ++k) {
      const robot::PushRecord& r = ep.pushes[k];
      PointCloud confirmed;
      for (const TrackedHypothesis& t : r.hypotheses)
        if (t.id == r.selected_id) confirmed = t.confirmed();
      Json j = {{"push", k + 1}, {"confirmed_points", confirmed.size()}};
      const int inst =
          confirmed.empty()
              ? 0
              : eval::majorityInstance(confirmed, instances[k], r.after.camera, r.after.X_WC);
      j["object_instance"] = inst;
      if (inst > 0) {
        const cv::Mat density = eval::pointDensityImage(
            confirmed, r.after.camera, r.after.X_WC, config.segmenter.cloud.pixel_stride);
        const eval::MaskScore s =
            eval::scoreMask(eval::binarize(density, 0.5), eval::instanceMask(instances[k], inst));
        j["precision"] = s.precision;
        j["recall"] = s.recall;
        j["f1"] = s.f1;
        for (const auto& obj : sim_episode.objects)
          if (obj.instance == inst) j["object"] = obj.asset.id;
      }
      per_push.push_back(std::move(j));
    }
    writeJsonFile(std::filesystem::path(o->out) / "evaluation.json",
                  Json{{"note", "ground truth of the simulator; not seen by the episode"},
                       {"threshold", 0.5},
                       {"pushes", per_push}});
    std::printf("segment seed %llu: %s; wrote %s\n", static_cast<unsigned long long>(o->seed),
                ep.message.c_str(), o->out.c_str());
    return 0;
  };
}

}  // namespace nudge::cli
