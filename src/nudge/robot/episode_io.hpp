#pragma once
// Files of a segmentation episode (thesis §3.4, Fig. 3.10), the output of `nudge segment` and the
// input of later stages (recognition §3.5, shape completion ch. 4). Layout of an episode
// directory, all points in the world frame W [m]:
//
//   segmentation.json      summary: pushes, the final segmentation, per push what happened
//   segmentation.ply       the final segmentation's confirmed points (empty file if none)
//   initial/               the frame the initial hypotheses came from (frame directory format)
//   hypotheses.png         the initial hypotheses, one colour each, crosses (Fig. 3.10, first)
//   push-K/  (K = 1, 2, ...)
//     before/, after/      the first frame before the push and the frame after it
//     change.png           the after frame with the changed pixels (§3.3.1) tinted
//     overlay.png          every tracked hypothesis: confirmed points as crosses, candidates as
//                          dots, one colour per hypothesis, the selected one labelled (Fig. 3.10)
//     confirmed.ply        the selected hypothesis's confirmed points
//     candidates.ply       its candidates, to be verified by the next push
//     push.json            plan, execution, each hypothesis's update, the selected hypothesis's
//                          motion X_new_old and accumulated X_now_first, timings
//
// Recording of an episode: the frames a robot saw and the pushes it executed, nothing computed.
// `nudge segment --record DIR` writes one of a live (simulated) episode; `nudge segment-recorded
// --dir DIR` analyses one offline -- frames recorded on a real robot, say -- with the live
// episode's own analysis (replaySegmentationEpisode) and writes the episode directory above.
// Layout of a recording directory, all frames in the frame directory format (color.png,
// depth.png, camera.json with X_WC; docs/architecture.md), all of one size, points in W [m]:
//
//   initial/               the frame the initial hypotheses are made from (§3.1), hand out of view
//   push-K/  (K = 1, 2, ... without gaps; at least push-1)
//     before-1/ ... before-N/   the N frames recorded before the push, in capture order, hand out
//                          of view (§3.3.1: N = 5; at least the change detector's minimum, 2)
//     after/               the frame after the push, the scene at rest
//     push.json            the push executed, a JSON object:
//       start_W, end_W     required, 3 numbers each: the hand's fingertip-pad centre where the
//                          push began and where it ended
//       direction_W        optional, 3 numbers: the push's horizontal unit direction, or
//                          [0, 0, 0] if unknown; default end_W - start_W made horizontal, unit
//       hypothesis_id      optional integer: the hypothesis pushed, -1 (default) if unknown
//       target             optional string: what was pushed ("initial 3", "tracked 12"),
//                          default "recorded"
//       new_hypotheses_before  optional bool, default false: the episode made new hypotheses from
//                          the latest frame (push-(K-1)/after/, or initial/) before this push,
//                          because nothing tracked was pushable (§3.3.1)
//       outcome            optional: "pushed" (default), "slid" or "gave_up" (§3.2.2)
//       message            optional string: what the robot reported
//       push               optional integer; K if present
// push.json is written last by writeRecordedPush(), so its presence means push-K/ is complete.

#include <Eigen/Geometry>
#include <filesystem>
#include <opencv2/core/mat.hpp>
#include <string>
#include <utility>
#include <vector>

#include "nudge/core/rgbd_frame.hpp"
#include "nudge/robot/segmentation_episode.hpp"

namespace nudge::robot {

/// Fig. 3.10: `frame`'s colour image, dimmed, with each hypothesis's confirmed points as crosses
/// and its candidates as dots in a colour per id; the selected one's id written at its centre.
cv::Mat drawSegmentationOverlay(const RgbdFrame& frame,
                                const std::vector<TrackedHypothesis>& hypotheses, int selected_id);

/// The colour image with the changed pixels of `changed` (CV_8UC1) tinted red.
cv::Mat drawChangeOverlay(const RgbdFrame& frame, const cv::Mat& changed);

/// Writes push-K/ for `record` (K = record.index + 1) into `dir`.
void writePushRecord(const std::filesystem::path& dir, const PushRecord& record);

/// Writes the whole episode into `dir` (created if needed): push-K/ for every push, the initial
/// frame and hypotheses, segmentation.json and segmentation.ply. Each file is written atomically;
/// segmentation.json last, so its presence means the directory is complete.
void writeEpisode(const std::filesystem::path& dir, const EpisodeResult& episode);

/// What later stages (shape completion) read of an episode's segmentation.json.
struct EpisodeSummary {
  bool segmented = false;  ///< false: the other fields are not read
  int segmentation_id = -1;  ///< the final segmentation's hypothesis id
  /// Its motion since it was first seen (TrackedHypothesis::X_now_first).
  Eigen::Isometry3d X_now_first = Eigen::Isometry3d::Identity();
  int num_pushes = 0;  ///< >= 1 when segmented
};

/// Reads `file` (an episode's segmentation.json). Throws nudge::Error naming the file and the
/// field for anything missing or malformed (the segmentation's fields only when 'segmented').
EpisodeSummary readEpisodeSummary(const std::filesystem::path& file);

/// What later stages read of an episode's push-K/push.json.
struct PushSummary {
  int selected_id = -1;  ///< the hypothesis confirmed.ply holds; -1 none
  /// X_now_first of every tracked hypothesis after the push, by id.
  std::vector<std::pair<int, Eigen::Isometry3d>> X_now_first;
  /// X_now_first of hypothesis `id`, nullptr if the push does not list it.
  const Eigen::Isometry3d* motionOf(int id) const;
};

/// Reads `file` (an episode's push-K/push.json). Throws nudge::Error naming the file and field.
PushSummary readPushSummary(const std::filesystem::path& file);

/// A recording directory (layout above), its frames not yet loaded.
struct Recording {
  std::filesystem::path dir;
  std::filesystem::path initial;  ///< initial/
  int width = 0, height = 0;      ///< of every frame
  std::vector<ExecutedPush> pushes;
  /// Per push, the frame directories in RecordedFrameLoader's order: before-1/ ... before-N/,
  /// after/.
  std::vector<std::vector<std::filesystem::path>> frames;
};

/// Reads and checks a recording: every push-K/push.json (readRecordedPush), every frame's files
/// present and its camera.json of the initial frame's size with a camera pose, at least
/// max(1, min_background_frames) frames before each push, at least one push, no gap in the
/// push numbers. The images themselves are read by loadRecordedFrame(). Throws nudge::Error
/// with one line naming the file at fault.
Recording readRecording(const std::filesystem::path& dir, int min_background_frames = 1);

/// Reads a recording's push.json (layout above); `push` (1-based) is what its optional 'push'
/// field must say, 0 to accept any. Throws nudge::Error naming the file and the field.
ExecutedPush readRecordedPush(const std::filesystem::path& file, int push = 0);

/// Loads frame `index` of push `push` of `recording` (RecordedFrameLoader's numbering; push -1
/// the initial frame) and checks its size and camera pose. Throws nudge::Error naming the file.
RgbdFrame loadRecordedFrame(const Recording& recording, int push, int index);

/// Writes initial/ of a recording into `dir` (created if needed).
void writeRecordedInitial(const std::filesystem::path& dir, const RgbdFrame& initial);

/// Writes push-K/ of a recording (K = record.index + 1): record.background as before-1/ ...,
/// record.after as after/, then push.json. Call it from the episode's PushObserver, the only
/// time record.background is filled; throws nudge::Error if it is empty.
void writeRecordedPush(const std::filesystem::path& dir, const PushRecord& record);

}  // namespace nudge::robot
