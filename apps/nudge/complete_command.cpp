// nudge complete: symmetry-based shape completion (thesis ch. 4) of a segmentation written by
// `nudge segment` (robot/episode_io.hpp layout), and a mesh for grasp planning (§4.3). With
// several pushes the views after each push are fused by the estimated motions (§6.2.3).

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "command.hpp"
#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"
#include "nudge/core/frame_io.hpp"
#include "nudge/core/image_io.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/core/triangle_mesh.hpp"
#include "nudge/geometry/point_cloud_io.hpp"
#include "nudge/robot/episode_io.hpp"
#include "nudge/shape/completion_images.hpp"
#include "nudge/shape/surface_mesh.hpp"
#include "nudge/shape/symmetry_completion.hpp"

namespace nudge::cli {
namespace {

namespace fs = std::filesystem;

Json planeJson(const Plane& p) {
  return {{"normal", {p.normal.x(), p.normal.y(), p.normal.z()}}, {"d", p.d}};
}

}  // namespace

Run registerComplete(CLI::App& app) {
  struct Options {
    std::string segmentation;
    std::string out;
    int positions = 20;
    int orientations = 10;
    bool single_view = false;
    std::string mesh_method = "poisson";
  };
  auto o = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand(
      "complete",
      "Complete the shape of a segmented object by symmetry (ch. 4) and mesh it (§4.3): "
      "completed.ply (coloured by category: original red, mirrored green, sides dark blue, "
      "bottom light blue), completed-rgb.ply, mesh.ply, mesh.obj, completion.json, steps.png, "
      "views.png");
  sub->add_option("--segmentation", o->segmentation,
                  "Episode folder written by nudge segment (segmentation.json, push-K/)")
      ->required();
  sub->add_option("--out", o->out, "Output directory")->required();
  sub->add_option("--positions", o->positions, "Symmetry plane positions per support plane")
      ->check(CLI::Range(1, 200))
      ->capture_default_str();
  sub->add_option("--orientations", o->orientations, "Orientations per position")
      ->check(CLI::Range(1, 200))
      ->capture_default_str();
  sub->add_flag("--single-view", o->single_view,
                "Use the last push's view only (default: fuse the views of every push)");
  sub->add_option("--mesh", o->mesh_method, "Mesh method: poisson or greedy (PCL)")
      ->check(CLI::IsMember({"poisson", "greedy"}))
      ->capture_default_str();
  return [o]() {
    const fs::path dir = o->segmentation;
    const fs::path seg_file = dir / "segmentation.json";
    const robot::EpisodeSummary seg = robot::readEpisodeSummary(seg_file);
    NUDGE_CHECK(seg.segmented, seg_file.string(),
                ": the episode segmented no object, there is nothing to complete");
    const int id = seg.segmentation_id;
    const Eigen::Isometry3d X_final_first = seg.X_now_first;
    const int num_pushes = seg.num_pushes;
    ensureWritableDir(o->out);
    const fs::path out = o->out;

    // The principal view: the final segmentation in the last push's frame after.
    CompletionInput input;
    const fs::path last_dir = dir / ("push-" + std::to_string(num_pushes));
    const RgbdFrame last = loadFrame(last_dir / "after");
    {
      CompletionView view;
      view.object_W = readPointCloudPly(dir / "segmentation.ply");
      view.camera = last.camera;
      view.X_WC = last.X_WC;
      view.depth_m = last.depth_m;
      input.views.push_back(std::move(view));
    }
    CloudConfig cloud;
    cloud.pixel_stride = 2;
    input.scene_R = makeOrganizedCloud(last, cloud).cloud.points_W;
    // Earlier views: each push whose push.json lists the object, mapped by the motion since.
    if (!o->single_view) {
      for (int k = num_pushes - 1; k >= 1; --k) {
        const fs::path push_dir = dir / ("push-" + std::to_string(k));
        const fs::path push_file = push_dir / "push.json";
        const robot::PushSummary push = robot::readPushSummary(push_file);
        if (push.selected_id != id) continue;  // confirmed.ply holds another hypothesis there
        const Eigen::Isometry3d* X_k = push.motionOf(id);
        if (X_k == nullptr) continue;
        CompletionView view;
        view.object_W = readPointCloudPly(push_dir / "confirmed.ply");
        if (view.object_W.size() < 30) continue;
        const RgbdFrame frame = loadFrame(push_dir / "after");
        view.camera = frame.camera;
        view.X_WC = frame.X_WC;
        view.depth_m = frame.depth_m;
        view.X_RW = X_final_first * X_k->inverse();
        input.views.push_back(std::move(view));
      }
    }
    progress("complete", std::to_string(input.views.size()) + " view(s), " +
                             std::to_string(input.views[0].object_W.size()) +
                             " points in the last");

    SymmetryCompletionConfig config;
    config.num_positions = o->positions;
    config.num_orientations = o->orientations;
    const CompletionResult r = completeShape(input, config);
    NUDGE_CHECK(r.status == CompletionStatus::kCompleted, "the completion failed (",
                toString(r.status), "): ", r.message);
    writePointCloudPly(out / "completed.ply", r.categoryCloud());
    writePointCloudPly(out / "completed-rgb.ply", r.colorCloud());
    const CompletionView& principal = input.views[0];
    writePng(out / "steps.png", drawCompletionSteps(last, r));
    writePng(out / "views.png", drawCompletionViews(r, principal.X_WC, -input.gravity_R));
    progress("complete", std::to_string(r.points_R.size()) + " points (" +
                             std::to_string(r.num_mirrored) + " mirrored, " +
                             std::to_string(r.num_side) + " sides, " +
                             std::to_string(r.num_bottom) + " bottom) in " +
                             std::to_string(static_cast<int>(r.ms.total)) + " ms");

    shape::MeshConfig mesh_config;
    mesh_config.method = o->mesh_method == "greedy" ? shape::MeshMethod::kGreedyProjection
                                                    : shape::MeshMethod::kPoisson;
    const shape::MeshResult mesh = [&] {
      const QuietStdout quiet;  // PCL's Poisson prints "Vertex pair not in list" to stdout
      return shape::meshFromPoints(r.points_R, {}, mesh_config);
    }();
    writePly(out / "mesh.ply", mesh.mesh);
    writeObj(out / "mesh.obj", mesh.mesh);
    progress("complete", "mesh: " + mesh.message);

    const SupportPlane& support = r.support.planes[static_cast<std::size_t>(r.symmetry.support_index)];
    Json supports = Json::array();
    for (const SupportPlane& s : r.support.planes)
      supports.push_back({{"plane", planeJson(s.plane)},
                          {"inliers", s.num_inliers},
                          {"tilt_deg", s.tilt_deg},
                          {"below_fraction", s.below_fraction},
                          {"gap_m", s.gap_m},
                          {"rating", s.rating}});
    writeJsonFile(
        out / "completion.json",
        Json{{"views", input.views.size()},
             {"support_plane", planeJson(support.plane)},
             {"support_planes", supports},
             {"symmetry_plane",
              {{"point", {r.symmetry.point_R.x(), r.symmetry.point_R.y(), r.symmetry.point_R.z()}},
               {"normal",
                {r.symmetry.normal_R.x(), r.symmetry.normal_R.y(), r.symmetry.normal_R.z()}},
               {"offset_m", r.symmetry.offset_m},
               {"rotation_deg", r.symmetry.rotation_deg}}},
             {"rating", r.symmetry.rating},
             {"candidates", r.num_candidates},
             {"mean_spacing_m", r.mean_spacing_m},
             {"points",
              {{"original", r.num_original},
               {"mirrored", r.num_mirrored},
               {"side", r.num_side},
               {"bottom", r.num_bottom},
               {"outliers_removed", r.num_outliers}}},
             {"ms",
              {{"support", r.ms.support},
               {"symmetry", r.ms.symmetry},
               {"sides_bottom", r.ms.sides_bottom},
               {"total", r.ms.total},
               {"mesh", mesh.ms}}},
             {"mesh",
              {{"method", o->mesh_method},
               {"vertices", mesh.mesh.vertices.size()},
               {"faces", mesh.mesh.faces.size()},
               {"closed", mesh.closed}}},
             {"frame", "W of the last push's frame after"}});
    std::printf("complete: %zu points from %zu view(s), mesh %zu faces (%s); wrote %s\n",
                r.points_R.size(), input.views.size(), mesh.mesh.faces.size(),
                mesh.closed ? "closed" : "open", o->out.c_str());
    return 0;
  };
}

}  // namespace nudge::cli
