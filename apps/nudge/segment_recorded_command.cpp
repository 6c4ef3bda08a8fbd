// nudge segment-recorded: offline mode for real robots. Analyses a recording (robot/episode_io.hpp
// layout: the initial frame, per push the frames before and after it and the push executed) with
// the live episode's own analysis (robot::replaySegmentationEpisode: initial hypotheses §3.1,
// change detection §3.3.1, relocalization §3.3.3, verification and refinement §3.3.4-3.4) and
// writes the episode directory `nudge segment` writes. `nudge segment --record DIR` makes such a
// recording in the simulator.

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <system_error>

#include "command.hpp"
#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"
#include "nudge/robot/episode_io.hpp"
#include "nudge/robot/segmentation_episode.hpp"

namespace nudge::cli {

Run registerSegmentRecorded(CLI::App& app) {
  struct Options {
    std::string dir;
    std::string out;
  };
  auto o = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand(
      "segment-recorded",
      "Segment an object offline from recorded frames (e.g. of a real robot): initial/, and per "
      "push push-K/before-1..N/, after/ and push.json (layout in README.md, 'Offline mode on "
      "recorded frames'); writes what nudge segment writes, without evaluation.json");
  sub->add_option("--dir", o->dir, "Recording directory (nudge segment --record writes one)")
      ->required();
  sub->add_option("--out", o->out, "Output directory; default: DIR/segmentation");
  return [o]() {
    const std::filesystem::path dir = o->dir;
    const std::filesystem::path out =
        o->out.empty() ? dir / "segmentation" : std::filesystem::path(o->out);
    robot::EpisodeConfig config;
    // The episode directory's push-K/push.json would overwrite the recording's.
    std::error_code ec;
    NUDGE_CHECK(!std::filesystem::exists(out) || !std::filesystem::equivalent(out, dir, ec),
                out.string(), ": the output directory must not be the recording directory");
    const robot::Recording rec =
        robot::readRecording(dir, config.segmenter.change.min_background_frames);
    ensureWritableDir(out);
    const int n = static_cast<int>(rec.pushes.size());
    progress("segment-recorded", std::to_string(n) + " pushes of " +
                                     std::to_string(rec.width) + "x" +
                                     std::to_string(rec.height) + " frames in " + dir.string());
    const robot::EpisodeResult ep = robot::replaySegmentationEpisode(
        rec.pushes,
        [&](int push, int index) { return robot::loadRecordedFrame(rec, push, index); }, config,
        [&](const robot::PushRecord& r) {
          char line[600];
          std::snprintf(line, sizeof line, "push %d of %d (%s, %s, %.1f s): %s", r.index + 1, n,
                        r.target.c_str(), toString(r.execution.outcome), r.seconds,
                        r.update.message.c_str());
          progress("segment-recorded", line);
        });
    robot::writeEpisode(out, ep);
    std::printf("segment-recorded %s: %s; wrote %s\n", dir.string().c_str(), ep.message.c_str(),
                out.string().c_str());
    return 0;
  };
}

}  // namespace nudge::cli
