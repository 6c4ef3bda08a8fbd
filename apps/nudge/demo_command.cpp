// nudge demo: the whole pipeline on one simulated heap (robot/pipeline.hpp) -- hypotheses, pushes,
// segmentation, the learned model, shape completion, the mesh, the grasp plan, the reactive grasp
// and the lift -- with one progress line per stage, the outputs of every stage, summary.json and
// a self-contained report.html. The quality against the simulator's ground truth is computed
// after the run (eval/pipeline_eval.hpp) and marked as evaluation in the report.

#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>

#include "command.hpp"
#include "html_report.hpp"
#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"
#include "nudge/core/image_io.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/core/triangle_mesh.hpp"
#include "nudge/eval/pipeline_eval.hpp"
#include "nudge/geometry/point_cloud_io.hpp"
#include "nudge/robot/episode_io.hpp"
#include "nudge/robot/pipeline_images.hpp"
#include "nudge/shape/completion_images.hpp"

namespace nudge::cli {
namespace {

namespace fs = std::filesystem;

std::string fmt(double v, int digits = 2) {
  char s[64];
  std::snprintf(s, sizeof s, "%.*f", digits, v);
  return s;
}

cv::Mat depthImage(const cv::Mat& depth_m) {
  cv::Mat valid = depth_m > 0.0f;
  double lo = 0, hi = 1;
  cv::minMaxLoc(depth_m, &lo, &hi, nullptr, nullptr, valid);
  cv::Mat scaled;
  depth_m.convertTo(scaled, CV_8UC1, 255.0 / std::max(hi - lo, 1e-3), -255.0 * lo / std::max(hi - lo, 1e-3));
  cv::Mat out;
  cv::applyColorMap(scaled, out, cv::COLORMAP_VIRIDIS);
  out.setTo(cv::Scalar(0, 0, 0), ~valid);
  return out;
}

Json poseJson(const Eigen::Isometry3d& X) {
  Json a = Json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a.push_back(X.matrix()(r, c));
  return a;
}

Json graspJson(const robot::ObjectAttempt& r) {
  Json candidates = Json::array();
  for (std::size_t i = 0; i < r.plan.candidates.size() && i < 5; ++i) {
    const grasp::GraspCandidate& c = r.plan.candidates[i];
    candidates.push_back({{"X_WG", poseJson(c.X_WG)},
                          {"width_m", c.width_m},
                          {"score", c.score},
                          {"tilt_deg", c.tilt_deg}});
  }
  Json collisions = Json::array();
  for (const robot::GraspCollisionEvent& e : r.grasp.collisions)
    collisions.push_back({{"approach", e.approach + 1},
                          {"source", collision::toString(e.source)},
                          {"jaw", e.colliding_jaw},
                          {"jaw_from_vision", e.jaw_from_vision},
                          {"wrist_force_n", e.wrist_force_n},
                          {"offset_mm", 1000.0 * e.offset.translation().norm()},
                          {"X_WG_believed", poseJson(e.X_WG_believed)}});
  return Json{{"plan",
               {{"status", grasp::toString(r.plan.status)},
                {"message", r.plan.message},
                {"ms", r.plan.ms},
                {"candidates", candidates}}},
              {"execution",
               {{"outcome", robot::toString(r.grasp.outcome)},
                {"corrections", r.grasp.corrections},
                {"message", r.grasp.message},
                {"closed_width_m", r.grasp.closed_width_m},
                {"held_width_m", r.grasp.held_width_m},
                {"frames", r.grasp.frames},
                {"monitor_ms_mean", r.grasp.monitor_ms_mean},
                {"close_correction_mm", 1000.0 * r.grasp.close_correction.translation().norm()},
                {"close_correction_deg",
                 Eigen::AngleAxisd(r.grasp.close_correction.linear()).angle() * 180.0 / M_PI},
                {"close_correction_frames", r.grasp.close_correction_frames},
                {"X_WG_final", poseJson(r.grasp.X_WG_final)},
                {"collisions", collisions}}},
              {"frame", "W"}};
}

/// The report (report.html): every stage with its pictures, then the evaluation.
void writeReport(const fs::path& out, const eval::SimPipelineRun& run, std::uint64_t seed,
                 const std::string& objects, double wall_s) {
  const robot::PipelineResult& all = run.result;
  const robot::ObjectAttempt& r = all.final();
  const eval::PipelineSceneResult& s = run.score;
  HtmlReport page("nudge demo: scene " + std::to_string(seed));
  page.html("<p>" + std::string(all.lifted ? "<span class=\"ok\">lifted</span>"
                                           : "<span class=\"fail\">not lifted</span>") +
            " &mdash; " + htmlEscape(all.message.empty() ? "no stage ran" : all.message) +
            ". Objects: " + htmlEscape(objects.empty() ? "built-in procedural set" : objects) +
            ". Wall time " + fmt(wall_s, 1) + " s. Files: <a href=\"summary.json\">summary.json</a>, "
            "<a href=\"segmentation/segmentation.json\">segmentation/</a>, "
            "<a href=\"model/model.json\">model/</a>, <a href=\"completed.ply\">completed.ply</a>, "
            "<a href=\"mesh.ply\">mesh.ply</a>, <a href=\"grasp.json\">grasp.json</a>.</p>");

  page.beginSection("Stages");
  {
    std::vector<std::vector<std::string>> rows;
    std::string data;
    for (std::size_t k = 0; k < all.attempts.size(); ++k)
      for (const robot::StageReport& st : all.attempts[k].stages) {
        rows.push_back({std::to_string(k + 1), robot::toString(st.stage), st.ok ? "ok" : "FAILED",
                        fmt(st.seconds, 1), st.message});
        data += (all.attempts.size() > 1 ? std::to_string(k + 1) + ":" : std::string()) +
                robot::toString(st.stage) + " " + fmt(st.seconds, 3) + "\n";
      }
    if (all.attempts.size() > 1)
      page.paragraph("The first " + std::to_string(all.attempts.size() - 1) +
                     " object(s) were not lifted, so the robot segmented another one; the "
                     "sections below show the last object.");
    page.table({"object", "stage", "result", "seconds", "what happened"}, rows);
    if (!data.empty())
      page.plot({{data},
                 "set style fill solid 0.75 border -1\nset boxwidth 0.6\nset ylabel 'wall time [s]'\n"
                 "set yrange [0:*]\nplot $d0 using 0:2:xtic(1) with boxes lc rgb '#4a7ab5' notitle",
                 640, 260},
                "Wall time per stage");
  }
  page.endSection();

  const robot::EpisodeResult& ep = r.episode;
  page.beginSection("Scene and initial hypotheses (§3.1)");
  page.imageRow({{ep.initial_frame.color, "The head camera's colour image"},
                 {depthImage(ep.initial_frame.depth_m), "Its depth (near yellow, far blue)"},
                 {readColorPng(out / "segmentation" / "hypotheses.png"),
                  std::to_string(ep.initial.hypotheses.size()) + " initial hypotheses"}});
  page.endSection();

  page.beginSection("Pushes: change detection, relocalization, correction and extension (§3.2-3.4)");
  page.paragraph(ep.message);
  for (const robot::PushRecord& p : ep.pushes) {
    const fs::path dir = out / "segmentation" / ("push-" + std::to_string(p.index + 1));
    const TrackedHypothesis* sel = nullptr;
    for (const TrackedHypothesis& t : p.hypotheses)
      if (t.id == p.selected_id) sel = &t;
    std::ostringstream m;
    m << "Push " << p.index + 1 << " (" << p.target << ", " << robot::toString(p.execution.outcome)
      << ", " << fmt(p.seconds, 1) << " s): " << p.update.message;
    if (sel != nullptr)
      m << ". Selected hypothesis " << sel->id << ": " << sel->num_confirmed << " confirmed, "
        << sel->numCandidates() << " candidates.";
    page.html("<h3>Push " + std::to_string(p.index + 1) + "</h3>");
    page.paragraph(m.str());
    page.imageRow({{p.before.color, "Before"},
                   {readColorPng(dir / "change.png"), "After, changed pixels red"},
                   {readColorPng(dir / "overlay.png"), "Confirmed points (crosses), candidates (dots)"}});
  }
  if (!ep.pushes.empty()) {
    std::string data;
    for (const robot::PushRecord& p : ep.pushes)
      for (const TrackedHypothesis& t : p.hypotheses)
        if (t.id == p.selected_id)
          data += std::to_string(p.index + 1) + " " + std::to_string(t.num_confirmed) + " " +
                  std::to_string(t.numCandidates()) + "\n";
    if (!data.empty())
      page.plot({{data},
                 "set xlabel 'push'\nset ylabel 'points'\nset xtics 1\nset yrange [0:*]\n"
                 "set key top left\nplot $d0 using 1:2 with linespoints lw 2 pt 7 title 'confirmed', "
                 "$d0 using 1:3 with linespoints lw 2 pt 5 title 'candidates'",
                 640, 260},
                "The selected hypothesis's points after each push");
  }
  page.endSection();

  if (!r.model.views.empty()) {
    page.beginSection("Learned descriptor (§3.5)");
    std::vector<std::vector<std::string>> rows;
    for (const ObjectView& v : r.model.views)
      rows.push_back({"push " + std::to_string(v.push), std::to_string(v.points_W.size())});
    page.paragraph("The confirmed points after each push are the views of the object model in "
                   "model/ (nudge recognize --model OUT/model --frame DIR finds the object again).");
    page.table({"view", "points"}, rows);
    page.endSection();
  }

  if (r.completion.status == CompletionStatus::kCompleted && r.stage(robot::PipelineStage::kComplete) &&
      !ep.pushes.empty()) {
    page.beginSection("Symmetry-based shape completion (ch. 4) and mesh (§4.3)");
    const RgbdFrame& last = ep.pushes.back().after;
    page.paragraph(r.stage(robot::PipelineStage::kComplete)->message);
    page.image(drawCompletionSteps(last, r.completion),
               "Steps: seen points, + mirrored (green), + sides (dark blue), + bottom (light blue)",
               1280);
    page.image(drawCompletionViews(r.completion, last.X_WC, -r.completion_input.gravity_R),
               "The completed shape from three directions, coloured by category", 960);
    if (!r.mesh.mesh.faces.empty())
      page.image(robot::drawMeshViews(r.mesh.mesh, last.X_WC, -r.completion_input.gravity_R),
                 "The mesh: " + r.mesh.message, 960);
    page.endSection();
  }

  if (r.plan.status == grasp::GraspPlanStatus::kPlanned && r.stage(robot::PipelineStage::kPlan)) {
    page.beginSection("Grasp plan");
    page.paragraph(r.stage(robot::PipelineStage::kPlan)->message);
    page.image(robot::drawGraspPlan(r.grasp_frame, r.gripper,
                                    r.plan.best(), r.grasp_input.object_W.points_W),
               "The planned grasp on the completed object (green)", 800);
    page.endSection();
  }

  if (r.stage(robot::PipelineStage::kGrasp) != nullptr) {
    page.beginSection("Reactive grasp (ch. 5) and lift");
    page.paragraph(r.stage(robot::PipelineStage::kGrasp)->message);
    for (std::size_t i = 0; i < r.grasp.collisions.size(); ++i)
      page.image(robot::drawCollisionEvent(r.grasp.collisions[i]),
                 "Collision " + std::to_string(i + 1) +
                     ": flow relative to the ego-motion (magenta), X-means clusters (circles; red = "
                     "the colliding motion), window in front of the hand (yellow), hand and arm "
                     "(cyan), fingertips",
                 800);
    if (!r.grasp.collisions.empty()) {
      std::string data;
      for (std::size_t i = 0; i < r.grasp.collisions.size(); ++i)
        data += std::to_string(i + 1) + " " +
                fmt(1000.0 * r.grasp.collisions[i].offset.translation().norm(), 2) + " " +
                fmt(r.grasp.collisions[i].wrist_force_n, 2) + "\n";
      page.plot({{data},
                 "set xlabel 'collision'\nset xtics 1\nset ylabel 'corrective offset [mm]'\n"
                 "set y2label 'wrist force [N]'\nset y2tics\nset ytics nomirror\nset yrange [0:*]\n"
                 "set y2range [0:*]\nset style fill solid 0.6\nset boxwidth 0.4\n"
                 "plot $d0 using 1:2 with boxes lc rgb '#4a7ab5' title 'offset', "
                 "$d0 using 1:3 axes x1y2 with linespoints lw 2 pt 7 lc rgb '#c0392b' title 'force'",
                 640, 260},
                "Each collision's corrective offset and wrist force");
    } else {
      page.paragraph("No collision: the first approach reached the grasp pose.");
    }
    page.image(r.lift_frame.color, "After the lift: " + std::string(robot::toString(r.grasp.outcome)), 640);
    page.endSection();
  }

  page.beginSection("Quality against the ground truth", true);
  {
    std::vector<std::vector<std::string>> rows;
    std::string data;
    for (const eval::PushTruth& p : s.pushes) {
      rows.push_back({"push " + std::to_string(p.push), p.object_id, std::to_string(p.confirmed_points),
                      fmt(p.precision, 3), fmt(p.recall, 3), fmt(p.f1, 3)});
      data += std::to_string(p.push) + " " + fmt(p.precision, 4) + " " + fmt(p.recall, 4) + " " +
              fmt(p.f1, 4) + "\n";
    }
    page.paragraph("Segmentation (§6.1.1, threshold 0.5) against the object the confirmed points "
                   "lie on:");
    page.table({"after", "object", "confirmed", "precision", "recall", "F1"}, rows);
    if (!data.empty())
      page.plot({{data},
                 "set xlabel 'pushes'\nset xtics 1\nset yrange [0:1.05]\nset key bottom right\n"
                 "plot $d0 using 1:2 with linespoints lw 2 pt 7 title 'precision', "
                 "$d0 using 1:3 with linespoints lw 2 pt 5 title 'recall', "
                 "$d0 using 1:4 with linespoints lw 3 pt 9 title 'F1'",
                 640, 260},
                "Segmentation quality after each push");
    std::vector<std::vector<std::string>> summary = {
        {"segmented (F1 >= 0.8)", s.segmented ? "yes" : "no", fmt(s.f1, 3)},
        {"completed (aligned mean error <= 15 mm)", s.completed ? "yes" : "no",
         s.shape ? fmt(s.completion_mm, 1) + " mm" : "-"},
        {"lifted (rose >= 5 cm, held)", s.lifted ? "yes" : "no", fmt(100.0 * s.object_rise_m, 1) + " cm"}};
    if (!s.others_lifted.empty()) {
      std::string ids;
      for (const std::string& id : s.others_lifted) ids += (ids.empty() ? "" : ", ") + id;
      summary.push_back({"other objects that rose in the grasp", "", ids});
    }
    if (s.shape)
      summary.push_back({"completion in W, unaligned", "",
                         fmt(s.shape->unaligned.completed_to_model_mm, 1) + " / " +
                             fmt(s.shape->unaligned.model_to_completed_mm, 1) + " mm"});
    page.table({"figure", "result", "value"}, summary);
  }
  page.endSection();
  page.write(out / "report.html");
}

/// The options `demo` and `eval pipeline` share: the heap and the pipeline's budget.
struct HeapOptions {
  std::string objects;
  int count = 8;
  int pushes = 5;
  int max_objects = robot::PipelineConfig::kDefaultMaxObjects;
  std::string depth = "rgbd";
};

void addHeapOptions(CLI::App* sub, HeapOptions& h) {
  sub->add_option("--objects", h.objects,
                  "Object set folder (format of ../shared/assets/ycb/README.md); default: the "
                  "built-in procedural set");
  sub->add_option("--count", h.count, "Number of objects in the heap")
      ->check(CLI::Range(1, 12))
      ->capture_default_str();
  sub->add_option("--pushes", h.pushes, "Pushes of the segmentation (1..20)")
      ->check(CLI::Range(1, 20))
      ->capture_default_str();
  sub->add_option("--depth", h.depth, "rgbd (structured-light-like noise) or stereo (SGBM)")
      ->check(CLI::IsMember({"rgbd", "stereo"}))
      ->capture_default_str();
  sub->add_option("--max-objects", h.max_objects,
                  "Objects tried at most: without a lift, another object is segmented (1..10)")
      ->check(CLI::Range(1, 10))
      ->capture_default_str();
}

}  // namespace

Run registerDemo(CLI::App& app) {
  struct Options {
    std::uint64_t seed = 1;
    HeapOptions heap;
    std::string out = "out/demo";
  };
  auto o = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand(
      "demo",
      "The whole pipeline on one simulated heap: hypotheses, pushes, segmentation, learned model, "
      "shape completion, mesh, grasp plan, reactive grasp and lift; writes every stage's outputs, "
      "summary.json and report.html");
  sub->add_option("--seed", o->seed, "Scene seed")->capture_default_str();
  addHeapOptions(sub, o->heap);
  sub->add_option("--out", o->out, "Output directory")->capture_default_str();
  return [o]() {
    const auto t0 = std::chrono::steady_clock::now();
    sim::SceneConfig scene;
    scene.seed = o->seed;
    scene.objects_dir = o->heap.objects;
    scene.count = o->heap.count;
    scene.depth = sim::parseDepthMode(o->heap.depth);
    if (std::string e = scene.validate(); !e.empty()) NUDGE_FAIL(e);
    const fs::path out = o->out;
    ensureWritableDir(out);
    // A previous run's summary must not pass for this one's while it runs.
    std::filesystem::remove(out / "summary.json");
    robot::PipelineConfig config;
    config.episode.num_pushes = o->heap.pushes;
    config.max_objects = o->heap.max_objects;

    progress("demo", "building scene " + std::to_string(o->seed) + " (" + std::to_string(o->heap.count) +
                         " objects, " + (o->heap.objects.empty() ? "built-in set" : o->heap.objects) + ")");
    eval::SimPipelineRun run = [&] {
      const QuietStdout quiet;  // PCL's Poisson prints "Vertex pair not in list" to stdout
      return eval::runSimPipeline(
          scene, config, {},
          [&](const robot::PushRecord& r) {
            char line[800];
            std::snprintf(line, sizeof line, "push %d of %d%s (%s, %s, %.1f s): %s%s%s", r.index + 1,
                          o->heap.pushes, r.index >= o->heap.pushes ? " + given back" : "",
                          r.target.c_str(), toString(r.execution.outcome), r.seconds,
                          r.update.message.c_str(), r.abandoned_id >= 0 ? "; abandoned " : "",
                          r.abandoned_reason.c_str());
            progress("segment", line);
          },
          [&](const robot::StageReport& s, const robot::ObjectAttempt&, int attempt) {
            progress(std::string(robot::toString(s.stage)) +
                         (attempt > 0 ? " (object " + std::to_string(attempt + 1) + ")" : ""),
                     std::string(s.ok ? "" : "FAILED: ") + s.message + " (" + fmt(s.seconds, 1) + " s)");
          });
    }();
    const robot::PipelineResult& all = run.result;
    const robot::ObjectAttempt& r = all.final();

    progress("demo", "writing " + out.string());
    robot::writeEpisode(out / "segmentation", r.episode);
    if (!r.model.views.empty()) writeObjectModel(out / "model", r.model);
    if (r.completion.status == CompletionStatus::kCompleted) {
      writePointCloudPly(out / "completed.ply", r.completion.categoryCloud());
      writePointCloudPly(out / "completed-rgb.ply", r.completion.colorCloud());
    }
    if (!r.mesh.mesh.faces.empty()) {
      writePly(out / "mesh.ply", r.mesh.mesh);
      writeObj(out / "mesh.obj", r.mesh.mesh);
    }
    writeJsonFile(out / "grasp.json", graspJson(r));
    const double wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    writeReport(out, run, o->seed, o->heap.objects, wall_s);
    Json summary = {{"seed", o->seed},
                    {"objects", o->heap.objects.empty() ? "built-in" : o->heap.objects},
                    {"lifted", all.lifted},
                    {"message", all.message},
                    {"objects_tried", all.attempts.size()},
                    {"stages", Json::array()},
                    {"wall_seconds", wall_s},
                    {"evaluation", eval::pipelineSceneJson(run.score)}};
    for (std::size_t k = 0; k < all.attempts.size(); ++k)
      for (const robot::StageReport& s : all.attempts[k].stages)
        summary["stages"].push_back({{"object", k + 1},
                                     {"stage", robot::toString(s.stage)},
                                     {"ok", s.ok},
                                     {"seconds", s.seconds},
                                     {"message", s.message}});
    writeJsonFile(out / "summary.json", summary);  // last: its presence means the run is complete
    std::printf("demo seed %llu: %s; segmentation F1 %.2f (truth), %zu object(s) tried in %.0f s; wrote %s\n",
                static_cast<unsigned long long>(o->seed),
                all.message.empty() ? "nothing done" : all.message.c_str(), run.score.f1,
                all.attempts.size(), wall_s, (out / "report.html").c_str());
    return 0;
  };
}

/// Adds `nudge eval pipeline` to `eval` and returns its callback (eval_command.cpp's list).
Run registerEvalPipeline(CLI::App& eval) {
  struct Options {
    int scenes = 20;
    std::uint64_t seed = 1;
    HeapOptions heap;
    std::string json;
  };
  auto o = std::make_shared<Options>();
  CLI::App* sub = eval.add_subcommand(
      "pipeline",
      "End to end (the demo's pipeline) over several heaps: the share of scenes in which an object "
      "was segmented (F1 >= 0.8), completed (aligned mean error <= 15 mm) and lifted; wall time "
      "per stage");
  sub->add_option("--scenes", o->scenes, "Scenes (seeds seed .. seed + scenes - 1)")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  sub->add_option("--seed", o->seed, "First scene seed")->capture_default_str();
  addHeapOptions(sub, o->heap);
  sub->add_option("--json", o->json, "Result file")->required();
  return [o]() {
    eval::PipelineEvalConfig config;
    config.scenes = o->scenes;
    config.seed = o->seed;
    config.objects_dir = o->heap.objects;
    config.count = o->heap.count;
    config.depth = sim::parseDepthMode(o->heap.depth);
    config.pipeline.episode.num_pushes = o->heap.pushes;
    config.pipeline.max_objects = o->heap.max_objects;
    ensureWritableDir(fs::absolute(o->json).parent_path());
    const eval::PipelineEvalResult r = [&] {
      const QuietStdout quiet;  // PCL's Poisson prints to stdout
      return eval::evaluatePipeline(config, [](int k, int n, const eval::PipelineSceneResult& s) {
        std::string others;
        for (const std::string& id : s.others_lifted) others += (others.empty() ? "" : ", ") + id;
        if (!others.empty()) others = " (" + others + " rose instead)";
        char line[900];
        std::snprintf(line, sizeof line,
                      "scene %d of %d (seed %llu, %s): F1 %.2f, completion %.1f mm, %s%s%s; reached %s; %s",
                      k + 1, n, static_cast<unsigned long long>(s.seed),
                      s.object_id.empty() ? "-" : s.object_id.c_str(), s.f1, s.completion_mm,
                      s.lifted ? "lifted" : "not lifted", s.held && !s.lifted ? " (held, truth disagrees)" : "",
                      others.c_str(), s.reached.c_str(), s.message.c_str());
        progress("eval pipeline", line);
      });
    }();
    eval::writePipelineEvalJson(r, config, o->json);
    std::printf("eval pipeline: %d scenes: segmented %.2f, completed %.2f, lifted %.2f; %.0f s per "
                "scene%s; wrote %s\n",
                r.scenes, r.segmented_rate, r.completed_rate, r.lifted_rate, r.seconds_mean,
                r.errors > 0 ? ("; " + std::to_string(r.errors) + " scene(s) failed with an error").c_str() : "",
                o->json.c_str());
    return 0;
  };
}

}  // namespace nudge::cli
