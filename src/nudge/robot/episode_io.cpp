#include "nudge/robot/episode_io.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <tuple>
#include <opencv2/imgproc.hpp>
#include <string>

#include "nudge/core/files.hpp"
#include "nudge/core/frame_io.hpp"
#include "nudge/core/image_io.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/core/pose.hpp"
#include "nudge/geometry/point_cloud_io.hpp"

namespace nudge::robot {
namespace {

namespace fs = std::filesystem;

Json vec3(const Eigen::Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }

Json pose(const Eigen::Isometry3d& X) {
  const auto m = toRowMajor(X);
  return Json(std::vector<double>(m.begin(), m.end()));
}

Json planJson(const PushPlan& p) {
  Json j = {{"valid", p.valid}, {"hypothesis_id", p.hypothesis_id}};
  if (!p.valid) {
    j["reason"] = p.reason;
    return j;
  }
  j["object_center_W"] = vec3(p.object_center_W);
  j["object_radius_m"] = p.object_radius_m;
  j["start_W"] = vec3(p.start_W);
  j["end_W"] = vec3(p.end_W);
  j["direction_W"] = vec3(p.direction_W);
  j["offset_m"] = p.offset_m;
  return j;
}

Json hypothesisJson(const TrackedHypothesis& t) {
  return {{"id", t.id},
          {"origin", t.origin},
          {"initial_id", t.initial_id},
          {"confirmed", t.num_confirmed},
          {"candidates", t.numCandidates()},
          {"times_moved", t.times_moved},
          {"X_now_first", pose(t.X_now_first)}};
}

Json pushJson(const PushRecord& r) {
  Json updates = Json::array();
  for (const HypothesisUpdate& u : r.update.updates) {
    Json ju = {{"id", u.id},
               {"status", toString(u.status)},
               {"reason", u.reason},
               {"changed_fraction", u.changed_fraction}};
    if (u.status == HypothesisUpdate::Status::kMoved ||
        u.status == HypothesisUpdate::Status::kOverlapped ||
        u.status == HypothesisUpdate::Status::kRejected) {
      ju["X_new_old"] = pose(u.X_new_old);
      ju["translation_m"] = u.translation_m;
      ju["rotation_deg"] = u.rotation_deg;
    }
    if (u.status == HypothesisUpdate::Status::kMoved) {
      ju["confirmed"] = u.num_confirmed;
      ju["candidates"] = u.num_candidates;
      ju["confirmed_backward"] = u.num_confirmed_backward;
      ju["from_previous_motion"] = u.from_previous_motion;
      ju["from_old_pose"] = u.from_old_pose;
    }
    updates.push_back(std::move(ju));
  }
  Json hyps = Json::array();
  for (const TrackedHypothesis& t : r.hypotheses) hyps.push_back(hypothesisJson(t));
  Json j = {{"push", r.index + 1},
            {"target", r.target},
            {"plan", planJson(r.plan)},
            {"skipped", r.skipped},
            {"execution",
             {{"outcome", toString(r.execution.outcome)},
              {"descent_retries", r.execution.descent_retries},
              {"peak_force_N", r.execution.peak_force_N},
              {"message", r.execution.message}}},
            {"scene_changed", r.update.scene_changed},
            {"changed_fraction", r.update.change.changed_fraction},
            {"updates", updates},
            {"hypotheses", hyps},
            {"new_hypotheses", r.update.num_new_hypotheses},
            {"selected_id", r.selected_id},
            {"restarted", r.restarted},
            {"message", r.update.message},
            {"ms",
             {{"cloud", r.update.ms.cloud_ms},
              {"change", r.update.ms.change_ms},
              {"relocalize", r.update.ms.relocalize_ms},
              {"refine", r.update.ms.refine_ms},
              {"total", r.update.ms.total_ms}}},
            {"seconds", r.seconds}};
  for (const TrackedHypothesis& t : r.hypotheses) {
    if (t.id != r.selected_id) continue;
    j["selected"] = hypothesisJson(t);
    for (const HypothesisUpdate& u : r.update.updates)
      if (u.id == t.id) j["selected"]["X_new_old"] = pose(u.X_new_old);
  }
  return j;
}

void drawCross(cv::Mat& img, const cv::Point& p, const cv::Scalar& c) {
  cv::line(img, p - cv::Point(2, 2), p + cv::Point(2, 2), c, 1, cv::LINE_8);
  cv::line(img, p - cv::Point(2, -2), p + cv::Point(2, -2), c, 1, cv::LINE_8);
}

cv::Point pixelOf(const PointCloud& cloud, std::size_t i, const RgbdFrame& frame) {
  const Eigen::Vector2i px = cloud.pixels[i];
  if (px.x() >= 0) return {px.x(), px.y()};
  const Eigen::Vector3d p_C = frame.X_WC.inverse() * cloud.points_W[i].cast<double>();
  const auto uv = frame.camera.project(p_C);
  if (!uv) return {-1, -1};
  return {static_cast<int>(std::lround(uv->x())), static_cast<int>(std::lround(uv->y()))};
}

}  // namespace

cv::Mat drawSegmentationOverlay(const RgbdFrame& frame,
                                const std::vector<TrackedHypothesis>& hypotheses,
                                int selected_id) {
  cv::Mat out;
  frame.color.convertTo(out, -1, 0.6, 0.0);
  const cv::Rect bounds(0, 0, out.cols, out.rows);
  // Every other point is drawn: at stride 2 the crosses of all points would merge into a blob.
  auto draw = [&](const TrackedHypothesis& t) {
    const cv::Scalar c = distinctColor(t.id);
    for (std::size_t i = 0; i < t.points.size(); i += 2) {
      const cv::Point p = pixelOf(t.points, i, frame);
      if (!bounds.contains(p)) continue;
      if (static_cast<int>(i) < t.num_confirmed)
        drawCross(out, p, c);
      else
        cv::circle(out, p, 1, c, cv::FILLED, cv::LINE_8);
    }
  };
  for (const TrackedHypothesis& t : hypotheses)
    if (t.id != selected_id) draw(t);
  for (const TrackedHypothesis& t : hypotheses) {
    if (t.id != selected_id) continue;
    draw(t);
    double u = 0, v = 0;
    int n = 0;
    for (std::size_t i = 0; i < t.points.size(); ++i) {
      const cv::Point p = pixelOf(t.points, i, frame);
      if (!bounds.contains(p)) continue;
      u += p.x;
      v += p.y;
      ++n;
    }
    if (n > 0) {
      const cv::Point at(static_cast<int>(u / n), static_cast<int>(v / n));
      const std::string label = "#" + std::to_string(t.id);
      cv::putText(out, label, at, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 3,
                  cv::LINE_AA);
      cv::putText(out, label, at, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(255, 255, 255), 1,
                  cv::LINE_AA);
    }
  }
  return out;
}

cv::Mat drawChangeOverlay(const RgbdFrame& frame, const cv::Mat& changed) {
  cv::Mat out = frame.color.clone();
  if (changed.empty()) return out;
  cv::Mat red(out.size(), out.type(), cv::Scalar(0, 0, 255));
  cv::Mat tinted;
  cv::addWeighted(out, 0.4, red, 0.6, 0.0, tinted);
  tinted.copyTo(out, changed);
  return out;
}

void writePushRecord(const fs::path& dir, const PushRecord& r) {
  const fs::path d = dir / ("push-" + std::to_string(r.index + 1));
  ensureWritableDir(d);
  if (!r.before.color.empty()) saveFrame(r.before, d / "before");
  if (!r.after.color.empty()) saveFrame(r.after, d / "after");
  if (!r.after.color.empty()) {
    writePng(d / "change.png", drawChangeOverlay(r.after, r.update.change.changed));
    writePng(d / "overlay.png", drawSegmentationOverlay(r.after, r.hypotheses, r.selected_id));
  }
  PointCloud confirmed, candidates;
  for (const TrackedHypothesis& t : r.hypotheses) {
    if (t.id != r.selected_id) continue;
    confirmed = t.confirmed();
    std::vector<int> idx;
    for (int i = t.num_confirmed; i < static_cast<int>(t.points.size()); ++i) idx.push_back(i);
    candidates = t.points.subset(idx);
  }
  writePointCloudPly(d / "confirmed.ply", confirmed);
  writePointCloudPly(d / "candidates.ply", candidates);
  writeJsonFile(d / "push.json", pushJson(r));
}

void writeEpisode(const fs::path& dir, const EpisodeResult& e) {
  ensureWritableDir(dir);
  if (!e.initial_frame.color.empty()) {
    saveFrame(e.initial_frame, dir / "initial");
    std::vector<TrackedHypothesis> initial;
    for (const ObjectHypothesis& h : e.initial.hypotheses) {
      TrackedHypothesis t;
      t.id = h.id;
      t.points = h.points;
      t.num_confirmed = static_cast<int>(h.points.size());  // drawn as crosses, as Fig. 3.10
      initial.push_back(std::move(t));
    }
    writePng(dir / "hypotheses.png", drawSegmentationOverlay(e.initial_frame, initial, -1));
  }
  Json pushes = Json::array();
  for (const PushRecord& r : e.pushes) {
    writePushRecord(dir, r);
    pushes.push_back({{"push", r.index + 1},
                      {"target", r.target},
                      {"outcome", toString(r.execution.outcome)},
                      {"scene_changed", r.update.scene_changed},
                      {"selected_id", r.selected_id},
                      {"restarted", r.restarted},
                      {"message", r.update.message}});
  }
  writePointCloudPly(dir / "segmentation.ply", e.segmentation.confirmed());
  Json j = {{"pushes", pushes},
            {"restarts", e.restarts},
            {"segmented", e.segmented},
            {"initial_hypotheses", e.initial.hypotheses.size()},
            {"message", e.message}};
  if (e.segmented) j["segmentation"] = hypothesisJson(e.segmentation);
  writeJsonFile(dir / "segmentation.json", j);
}


// --- Reading episodes and recordings ------------------------------------------------------

namespace {

/// Field `key` of `j`: a row-major 4x4 rigid transform of 16 numbers.
Eigen::Isometry3d poseField(const Json& j, const char* key, const fs::path& file) {
  const auto it = j.find(key);
  NUDGE_CHECK(it != j.end(), file.string(), ": missing field '", key, "'");
  NUDGE_CHECK(it->is_array() && it->size() == 16, file.string(), ": field '", key,
              "' must be 16 numbers (row-major 4x4)");
  std::array<double, 16> m{};
  for (std::size_t i = 0; i < 16; ++i) {
    NUDGE_CHECK((*it)[i].is_number() && std::isfinite((*it)[i].get<double>()), file.string(),
                ": field '", key, "' must be 16 finite numbers (row-major 4x4)");
    m[i] = (*it)[i].get<double>();
  }
  const std::string what = file.string() + ": field '" + key + "'";
  return fromRowMajor(m, what.c_str());
}

/// Field `key` of `j`: 3 finite numbers.
Eigen::Vector3d vec3Field(const Json& j, const char* key, const fs::path& file) {
  const auto it = j.find(key);
  NUDGE_CHECK(it != j.end(), file.string(), ": missing field '", key, "'");
  NUDGE_CHECK(it->is_array() && it->size() == 3, file.string(), ": field '", key,
              "' must be 3 numbers");
  Eigen::Vector3d v;
  for (std::size_t i = 0; i < 3; ++i) {
    NUDGE_CHECK((*it)[i].is_number() && std::isfinite((*it)[i].get<double>()), file.string(),
                ": field '", key, "' must be 3 finite numbers");
    v[static_cast<Eigen::Index>(i)] = (*it)[i].get<double>();
  }
  return v;
}

/// Field `key` of `j` if present, else `fallback`.
template <typename T>
T optionalField(const Json& j, const char* key, const fs::path& file, T fallback) {
  return j.contains(key) ? jsonField<T>(j, key, file) : fallback;
}

PushExecutionResult::Outcome parseOutcome(const std::string& s, const fs::path& file) {
  using O = PushExecutionResult::Outcome;
  for (O o : {O::kPushed, O::kSlid, O::kGaveUp})
    if (s == toString(o)) return o;
  NUDGE_FAIL(file.string(), ": field 'outcome' must be \"pushed\", \"slid\" or \"gave_up\", not \"",
             s.substr(0, 40), "\"");
}

/// Checks the files of frame directory `dir` and returns the size its camera.json gives.
std::pair<int, int> checkFrameDir(const fs::path& dir) {
  NUDGE_CHECK(fs::is_directory(dir), dir.string(), ": frame directory not found");
  for (const char* name : {"color.png", "depth.png"})
    NUDGE_CHECK(fs::is_regular_file(dir / name), (dir / name).string(), ": file not found");
  const fs::path cam_file = dir / "camera.json";
  const Json cam = readJsonFile(cam_file);
  // As loadFrame reads them: whole numbers (640 or 640.0).
  const double wd = jsonNumber(cam, "width", cam_file), hd = jsonNumber(cam, "height", cam_file);
  NUDGE_CHECK(wd == std::floor(wd) && hd == std::floor(hd) && wd >= 1 && hd >= 1 &&
                  wd <= 16384 && hd <= 16384,
              cam_file.string(), ": width/height must be whole numbers in 1..16384, got ", wd,
              "x", hd);
  const int w = static_cast<int>(wd), h = static_cast<int>(hd);
  NUDGE_CHECK(cam.contains("X_WC"), cam_file.string(),
              ": missing field 'X_WC' (the segmentation needs the camera pose)");
  return {w, h};
}

}  // namespace

const Eigen::Isometry3d* PushSummary::motionOf(int id) const {
  for (const auto& [i, X] : X_now_first)
    if (i == id) return &X;
  return nullptr;
}

EpisodeSummary readEpisodeSummary(const fs::path& file) {
  const Json seg = readJsonFile(file);
  NUDGE_CHECK(seg.is_object() && seg.contains("segmented") && seg["segmented"].is_boolean(),
              file.string(), ": no boolean 'segmented'");
  EpisodeSummary s;
  s.segmented = seg["segmented"].get<bool>();
  if (!s.segmented) return s;
  NUDGE_CHECK(seg.contains("segmentation") && seg["segmentation"].is_object() &&
                  seg.contains("pushes") && seg["pushes"].is_array() && !seg["pushes"].empty(),
              file.string(), ": needs 'segmentation' and a non-empty 'pushes'");
  s.segmentation_id = jsonField<int>(seg["segmentation"], "id", file);
  s.X_now_first = poseField(seg["segmentation"], "X_now_first", file);
  s.num_pushes = static_cast<int>(seg["pushes"].size());
  return s;
}

PushSummary readPushSummary(const fs::path& file) {
  const Json push = readJsonFile(file);
  NUDGE_CHECK(push.is_object(), file.string(), ": expected a JSON object");
  PushSummary s;
  s.selected_id = jsonField<int>(push, "selected_id", file);
  const auto it = push.find("hypotheses");
  NUDGE_CHECK(it != push.end() && it->is_array(), file.string(),
              ": field 'hypotheses' must be an array");
  for (const Json& h : *it) {
    NUDGE_CHECK(h.is_object(), file.string(), ": field 'hypotheses' must hold objects");
    s.X_now_first.emplace_back(jsonField<int>(h, "id", file), poseField(h, "X_now_first", file));
  }
  return s;
}

ExecutedPush readRecordedPush(const fs::path& file, int push) {
  const Json j = readJsonFile(file);
  NUDGE_CHECK(j.is_object(), file.string(), ": expected a JSON object");
  if (push > 0 && j.contains("push")) {
    const int k = jsonField<int>(j, "push", file);
    NUDGE_CHECK(k == push, file.string(), ": field 'push' is ", k, " in push-", push, "/");
  }
  ExecutedPush e;
  e.plan.valid = true;
  e.plan.start_W = vec3Field(j, "start_W", file);
  e.plan.end_W = vec3Field(j, "end_W", file);
  // The live episode's directions are unit vectors to the last bit; only a direction clearly
  // off unit length is rescaled, so that a recording replays the live analysis exactly.
  if (j.contains("direction_W")) {
    Eigen::Vector3d d = vec3Field(j, "direction_W", file);
    const double n = d.norm();
    NUDGE_CHECK(n == 0.0 || (std::abs(n - 1.0) <= 1e-3 && std::abs(d.z()) <= 1e-3),
                file.string(),
                ": field 'direction_W' must be a horizontal unit vector or [0, 0, 0], got norm ",
                n, ", z ", d.z());
    if (n > 0.0 && std::abs(n - 1.0) > 1e-12) d /= n;
    e.plan.direction_W = d;
  } else {
    Eigen::Vector3d d = e.plan.end_W - e.plan.start_W;
    d.z() = 0.0;
    const double n = d.norm();
    e.plan.direction_W = n > 1e-6 ? Eigen::Vector3d(d / n) : Eigen::Vector3d::Zero();
  }
  e.plan.hypothesis_id = optionalField<int>(j, "hypothesis_id", file, -1);
  NUDGE_CHECK(e.plan.hypothesis_id >= -1, file.string(), ": field 'hypothesis_id' must be >= -1");
  e.target = optionalField<std::string>(j, "target", file, "recorded");
  e.new_hypotheses_before = optionalField<bool>(j, "new_hypotheses_before", file, false);
  e.execution.outcome =
      parseOutcome(optionalField<std::string>(j, "outcome", file, "pushed"), file);
  e.execution.message = optionalField<std::string>(j, "message", file, "");
  return e;
}

Recording readRecording(const fs::path& dir, int min_background_frames) {
  NUDGE_CHECK(fs::is_directory(dir), dir.string(), ": recording directory not found");
  Recording r;
  r.dir = dir;
  r.initial = dir / "initial";
  std::tie(r.width, r.height) = checkFrameDir(r.initial);
  const int min_before = std::max(1, min_background_frames);
  const auto checkSize = [&](const fs::path& frame_dir) {
    const auto [w, h] = checkFrameDir(frame_dir);
    NUDGE_CHECK(w == r.width && h == r.height, (frame_dir / "camera.json").string(),
                ": the frame is ", w, "x", h, " but initial/ is ", r.width, "x", r.height);
  };
  int k = 1;
  for (;; ++k) {
    const fs::path d = dir / ("push-" + std::to_string(k));
    if (!fs::exists(d)) break;
    NUDGE_CHECK(fs::is_directory(d), d.string(), ": not a directory");
    ExecutedPush e = readRecordedPush(d / "push.json", k);
    std::vector<fs::path> frames;
    for (int f = 1; fs::exists(d / ("before-" + std::to_string(f))); ++f)
      frames.push_back(d / ("before-" + std::to_string(f)));
    NUDGE_CHECK(static_cast<int>(frames.size()) >= min_before,
                (d / ("before-" + std::to_string(frames.size() + 1))).string(),
                ": frame directory not found; the change detector needs at least ", min_before,
                " frames before each push (before-1/ ... before-", min_before, "/)");
    e.num_background_frames = static_cast<int>(frames.size());
    frames.push_back(d / "after");
    for (const fs::path& f : frames) checkSize(f);
    r.pushes.push_back(std::move(e));
    r.frames.push_back(std::move(frames));
  }
  NUDGE_CHECK(!r.pushes.empty(), (dir / "push-1").string(),
              ": not found; a recording holds at least one push (push-1/ with before-1/ ..., "
              "after/ and push.json)");
  // A later push after a gap would be silently left out: name the missing one.
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("push-", 0) != 0) continue;
    const std::string num = name.substr(5);
    if (num.empty() || num.size() > 6 || num.find_first_not_of("0123456789") != std::string::npos)
      continue;
    NUDGE_CHECK(std::stoi(num) < k, (dir / ("push-" + std::to_string(k))).string(),
                ": not found, but ", entry.path().string(), " exists (pushes must be numbered "
                "1, 2, ... without gaps)");
  }
  return r;
}

RgbdFrame loadRecordedFrame(const Recording& recording, int push, int index) {
  NUDGE_CHECK(push >= -1 && push < static_cast<int>(recording.frames.size()),
              recording.dir.string(), ": no push ", push + 1, " in the recording");
  fs::path dir = recording.initial;
  if (push >= 0) {
    const auto& frames = recording.frames[static_cast<std::size_t>(push)];
    NUDGE_CHECK(index >= 0 && index < static_cast<int>(frames.size()), recording.dir.string(),
                ": push ", push + 1, " has no frame ", index);
    dir = frames[static_cast<std::size_t>(index)];
  }
  RgbdFrame frame = loadFrame(dir);
  NUDGE_CHECK(frame.camera.width == recording.width && frame.camera.height == recording.height,
              (dir / "camera.json").string(), ": the frame is ", frame.camera.width, "x",
              frame.camera.height, " but initial/ is ", recording.width, "x", recording.height);
  NUDGE_CHECK(frame.pose_known, (dir / "camera.json").string(),
              ": missing field 'X_WC' (the segmentation needs the camera pose)");
  return frame;
}

void writeRecordedInitial(const fs::path& dir, const RgbdFrame& initial) {
  ensureWritableDir(dir);
  saveFrame(initial, dir / "initial");
}

void writeRecordedPush(const fs::path& dir, const PushRecord& r) {
  NUDGE_CHECK(!r.background.empty(), "writeRecordedPush: push ", r.index + 1,
              " holds no background frames (they are kept only while the PushObserver runs)");
  const fs::path d = dir / ("push-" + std::to_string(r.index + 1));
  ensureWritableDir(d);
  for (std::size_t f = 0; f < r.background.size(); ++f)
    saveFrame(r.background[f], d / ("before-" + std::to_string(f + 1)));
  saveFrame(r.after, d / "after");
  writeJsonFile(d / "push.json",
                Json{{"push", r.index + 1},
                     {"target", r.target},
                     {"hypothesis_id", r.plan.hypothesis_id},
                     {"start_W", vec3(r.plan.start_W)},
                     {"end_W", vec3(r.plan.end_W)},
                     {"direction_W", vec3(r.plan.direction_W)},
                     {"new_hypotheses_before", r.new_hypotheses_before},
                     {"outcome", toString(r.execution.outcome)},
                     {"message", r.execution.message}});
}

}  // namespace nudge::robot
