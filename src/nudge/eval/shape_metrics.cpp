// Shape quality measures of thesis §6.2.1 (see the header for the choices made).

#include "nudge/eval/shape_metrics.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/geometry/kdtree.hpp"
#include "nudge/geometry/rigid_fit.hpp"

namespace nudge::eval {

namespace {

/// "ShapeMetricsConfig.field = value: constraint" for validate().
template <typename T>
std::string bad(const char* field, const T& value, const char* constraint) {
  std::ostringstream os;
  os << "ShapeMetricsConfig." << field << " = " << value << ": " << constraint;
  return os.str();
}

bool positiveFinite(double v) { return std::isfinite(v) && v > 0.0; }

/// Throws unless every face index is in range and every vertex finite, and the mesh has faces.
void checkMesh(const TriangleMesh& mesh, const char* who) {
  NUDGE_CHECK(!mesh.faces.empty(), who, ": the model mesh has no faces");
  const int n = static_cast<int>(mesh.vertices.size());
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i)
    NUDGE_CHECK(mesh.vertices[i].allFinite(), who, ": model vertex ", i, " is not finite");
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3i& t = mesh.faces[f];
    NUDGE_CHECK(t.minCoeff() >= 0 && t.maxCoeff() < n, who, ": model face ", f,
                " has a vertex index outside [0, ", n, ")");
  }
}

void checkPoints(std::span<const Eigen::Vector3f> points, const char* who, const char* what) {
  NUDGE_CHECK(!points.empty(), who, ": the ", what, " is empty");
  for (std::size_t i = 0; i < points.size(); ++i)
    NUDGE_CHECK(points[i].allFinite(), who, ": point ", i, " of the ", what, " is not finite");
}

double triangleArea(const TriangleMesh& mesh, const Eigen::Vector3i& t) {
  const Eigen::Vector3d& a = mesh.vertices[static_cast<std::size_t>(t[0])];
  const Eigen::Vector3d& b = mesh.vertices[static_cast<std::size_t>(t[1])];
  const Eigen::Vector3d& c = mesh.vertices[static_cast<std::size_t>(t[2])];
  return 0.5 * (b - a).cross(c - a).norm();
}

Eigen::Vector3d centroid(std::span<const Eigen::Vector3f> points) {
  Eigen::Vector3d s = Eigen::Vector3d::Zero();
  for (const auto& p : points) s += p.cast<double>();
  return s / static_cast<double>(points.size());
}

std::vector<Eigen::Vector3f> transformedPoints(std::span<const Eigen::Vector3f> points,
                                               const Eigen::Isometry3d& X) {
  const Eigen::Matrix3f R = X.rotation().cast<float>();
  const Eigen::Vector3f t = X.translation().cast<float>();
  std::vector<Eigen::Vector3f> out(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) out[i] = R * points[i] + t;
  return out;
}

/// Mean Euclidean distance from each of `queries` to its nearest point of `tree` [m].
double meanNearestDistance(std::span<const Eigen::Vector3f> queries, const KdTree3f& tree) {
  double sum = 0.0;
  for (const auto& q : queries) sum += std::sqrt(static_cast<double>(tree.nearest(q).sq_dist));
  return sum / static_cast<double>(queries.size());
}

/// Median distance of a point to its 4th nearest other point: the spacing s of a grid-like cloud
/// (4 neighbours at s) and ~1.13 s for a random cloud of the same density (sqrt(4 / pi) s), so it
/// measures density alike for both. With fewer than 5 points the farthest neighbour is used; 0
/// for a single point.
double cloudSpacing(std::span<const Eigen::Vector3f> points) {
  if (points.size() < 2) return 0.0;
  const KdTree3f tree(std::vector<Eigen::Vector3f>(points.begin(), points.end()));
  const int k = static_cast<int>(std::min<std::size_t>(5, points.size()));
  std::vector<double> d(points.size());
  std::vector<KdNeighbor> nn;
  for (std::size_t i = 0; i < points.size(); ++i) {
    tree.knn(points[i], k, nn);
    d[i] = std::sqrt(static_cast<double>(nn.back().sq_dist));
  }
  auto mid = d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2);
  std::nth_element(d.begin(), mid, d.end());
  return *mid;
}

/// One point-to-point ICP run (Besl and McKay 1992) of `source` against `target`'s points from
/// X_start; the rigid step is fitRigidTransform ([Horn, 1987]). Stops when a step rotates by
/// less than the rotation tolerance and moves the source's centroid by less than the translation
/// tolerance (a step's own translation would mix in the rotation times the distance to W's
/// origin), when the fit is degenerate (the pose is kept), or after max_iterations.
struct IcpRun {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  double mean_error_m = std::numeric_limits<double>::infinity();
};

IcpRun runIcp(std::span<const Eigen::Vector3f> source, const KdTree3f& target,
              const Eigen::Isometry3d& X_start, const ShapeMetricsConfig& config) {
  const Eigen::Vector3d c_source = centroid(source);
  const std::vector<Eigen::Vector3f>& target_points = target.points();
  std::vector<Eigen::Vector3f> matched(source.size());
  IcpRun run;
  run.X = X_start;
  for (int it = 0; it < config.icp_max_iterations; ++it) {
    const Eigen::Matrix3f R = run.X.rotation().cast<float>();
    const Eigen::Vector3f t = run.X.translation().cast<float>();
    for (std::size_t i = 0; i < source.size(); ++i)
      matched[i] = target_points[static_cast<std::size_t>(target.nearest(R * source[i] + t).index)];
    const RigidFitResult fit = fitRigidTransform(std::span<const Eigen::Vector3f>(matched), source);
    if (!fit.valid) break;
    const Eigen::Isometry3d step = fit.X_AB * run.X.inverse();
    const double angle = Eigen::AngleAxisd(step.rotation()).angle();
    const double moved = (fit.X_AB * c_source - run.X * c_source).norm();
    run.X = fit.X_AB;
    if (angle < config.icp_rotation_eps_rad && moved < config.icp_translation_eps_m) break;
  }
  run.mean_error_m = meanNearestDistance(transformedPoints(source, run.X), target);
  return run;
}

/// The measures for one placement of the completion (already moved) against the model.
ShapeScores scoreShapes(std::span<const Eigen::Vector3f> completed, const KdTree3f& model_tree,
                        std::span<const Eigen::Vector3f> silhouette_model, double pixel_m,
                        int closing_radius_px) {
  ShapeScores s;
  s.completed_to_model_mm = 1000.0 * meanNearestDistance(completed, model_tree);
  const KdTree3f completed_tree(std::vector<Eigen::Vector3f>(completed.begin(), completed.end()));
  s.model_to_completed_mm = 1000.0 * meanNearestDistance(model_tree.points(), completed_tree);
  const SilhouetteScores sil =
      compareSilhouettes(completed, silhouette_model, pixel_m, closing_radius_px);
  s.iou_axis = sil.iou;
  s.zncc_axis = sil.zncc;
  s.iou = (sil.iou[0] + sil.iou[1] + sil.iou[2]) / 3.0;
  s.zncc = (sil.zncc[0] + sil.zncc[1] + sil.zncc[2]) / 3.0;
  return s;
}

/// The shared core of the compareShapes overloads; inputs already validated.
ShapeMetricsResult compareSampled(std::span<const Eigen::Vector3f> completed,
                                  std::vector<Eigen::Vector3f> model_points,
                                  std::span<const Eigen::Vector3f> silhouette_model,
                                  double silhouette_spacing_m, const ShapeMetricsConfig& config,
                                  std::chrono::steady_clock::time_point t0) {
  ShapeMetricsResult r;
  r.completed_points = static_cast<int>(completed.size());
  r.model_points = static_cast<int>(model_points.size());
  r.silhouette_model_points = static_cast<int>(silhouette_model.size());
  r.silhouette_spacing_m = silhouette_spacing_m;
  r.closing_radius_px = static_cast<int>(std::ceil(
      config.closing_radius_factor * silhouette_spacing_m / config.silhouette_pixel_m - 1e-9));
  const KdTree3f model_tree(std::move(model_points));

  // Unaligned: the completion where it is in W.
  r.unaligned = scoreShapes(completed, model_tree, silhouette_model, config.silhouette_pixel_m,
                            r.closing_radius_px);

  // Multi-start ICP on a fixed-stride subsample (§6.2.1): centroids on each other, each start
  // rotation about the completion's centroid, plus the given placement as one more start so that
  // the alignment never ends worse than where the completion already is.
  std::vector<Eigen::Vector3f> subsample;
  const std::size_t n = completed.size();
  const std::size_t max_points = static_cast<std::size_t>(config.icp_max_points);
  if (n > max_points) {
    subsample.reserve(max_points);
    for (std::size_t k = 0; k < max_points; ++k) subsample.push_back(completed[k * n / max_points]);
  } else {
    subsample.assign(completed.begin(), completed.end());
  }
  const Eigen::Vector3d c_completed = centroid(completed);
  const Eigen::Vector3d c_model = centroid(model_tree.points());
  const std::vector<Eigen::Matrix3d> rotations = alignmentRotations(config.starts);
  r.num_starts = static_cast<int>(rotations.size()) + 1;
  IcpRun best;
  for (int s = 0; s < r.num_starts; ++s) {
    Eigen::Isometry3d X0 = Eigen::Isometry3d::Identity();
    if (s < static_cast<int>(rotations.size())) {
      X0.linear() = rotations[static_cast<std::size_t>(s)];
      X0.translation() = c_model - rotations[static_cast<std::size_t>(s)] * c_completed;
    }
    const IcpRun run = runIcp(subsample, model_tree, X0, config);
    if (run.mean_error_m < best.mean_error_m) {  // ties keep the earlier start
      best = run;
      r.best_start = s;
    }
  }
  // Refinement of the winner with all points.
  if (n > max_points) best = runIcp(completed, model_tree, best.X, config);
  r.X_model_completed = best.X;
  r.alignment_rotation_deg = Eigen::AngleAxisd(best.X.rotation()).angle() * 180.0 / M_PI;
  r.alignment_translation_mm = 1000.0 * best.X.translation().norm();

  const std::vector<Eigen::Vector3f> aligned = transformedPoints(completed, best.X);
  r.aligned = scoreShapes(aligned, model_tree, silhouette_model, config.silhouette_pixel_m,
                          r.closing_radius_px);
  r.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace

double meshArea(const TriangleMesh& mesh) {
  checkMesh(mesh, "meshArea");
  double area = 0.0;
  for (const auto& t : mesh.faces) area += triangleArea(mesh, t);
  return area;
}

std::vector<Eigen::Vector3f> samplePointsOnMesh(const TriangleMesh& mesh, std::size_t count,
                                                std::uint64_t seed) {
  checkMesh(mesh, "samplePointsOnMesh");
  NUDGE_CHECK(count > 0, "samplePointsOnMesh: count = 0: must be > 0");
  // Cumulative triangle areas: a uniform draw over [0, total) picks a triangle by area.
  std::vector<double> cumulative(mesh.faces.size());
  double total = 0.0;
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    total += triangleArea(mesh, mesh.faces[f]);
    cumulative[f] = total;
  }
  NUDGE_CHECK(total > 0.0, "samplePointsOnMesh: the model mesh has zero area");
  Rng rng(seed);
  std::vector<Eigen::Vector3f> points(count);
  for (auto& p : points) {
    const double u = rng.uniform() * total;
    const std::size_t f = std::min<std::size_t>(
        static_cast<std::size_t>(std::upper_bound(cumulative.begin(), cumulative.end(), u) -
                                 cumulative.begin()),
        cumulative.size() - 1);
    const Eigen::Vector3i& t = mesh.faces[f];
    // Uniform on the triangle: (1 - sqrt r1) a + sqrt r1 (1 - r2) b + sqrt r1 r2 c
    // (Osada et al. 2002, eq. 1).
    const double s1 = std::sqrt(rng.uniform());
    const double r2 = rng.uniform();
    const Eigen::Vector3d q = (1.0 - s1) * mesh.vertices[static_cast<std::size_t>(t[0])] +
                              s1 * (1.0 - r2) * mesh.vertices[static_cast<std::size_t>(t[1])] +
                              s1 * r2 * mesh.vertices[static_cast<std::size_t>(t[2])];
    p = q.cast<float>();
  }
  return points;
}

std::vector<Eigen::Vector3f> samplePointsOnMeshAtSpacing(const TriangleMesh& mesh, double spacing_m,
                                                         std::uint64_t seed) {
  NUDGE_CHECK(positiveFinite(spacing_m), "samplePointsOnMeshAtSpacing: spacing_m = ", spacing_m,
              ": must be finite and > 0");
  const double count = std::ceil(meshArea(mesh) / (spacing_m * spacing_m));
  // 50 million points are 600 MB of floats: far beyond any object model, so a larger count is a
  // unit error (millimetres passed as metres), not a request.
  NUDGE_CHECK(count <= 5e7, "samplePointsOnMeshAtSpacing: spacing_m = ", spacing_m, " gives ",
              count, " points (more than 50 million): is the mesh in metres?");
  return samplePointsOnMesh(mesh, static_cast<std::size_t>(std::max(count, 1.0)), seed);
}

std::vector<Eigen::Matrix3d> alignmentRotations(AlignmentStarts starts) {
  // The half-turns: identity and 180° about x, y, z (the Klein four-group).
  const std::vector<Eigen::Matrix3d> half_turns = {
      Eigen::Matrix3d::Identity(),
      Eigen::Vector3d(1, -1, -1).asDiagonal(),
      Eigen::Vector3d(-1, 1, -1).asDiagonal(),
      Eigen::Vector3d(-1, -1, 1).asDiagonal(),
  };
  // One rotation per permutation of the axes: the permutation matrix itself when it is a rotation
  // (identity and the two cyclic ones), its negative otherwise (a transposition has det -1; its
  // negative is the half-turn about a face diagonal). These represent the 6 cosets of the
  // half-turns in the cube group.
  std::vector<Eigen::Matrix3d> permutations;
  std::array<int, 3> sigma = {0, 1, 2};
  do {
    Eigen::Matrix3d P = Eigen::Matrix3d::Zero();
    for (int i = 0; i < 3; ++i) P(sigma[static_cast<std::size_t>(i)], i) = 1.0;
    if (P.determinant() < 0.0) P = -P;
    permutations.push_back(P);
  } while (std::next_permutation(sigma.begin(), sigma.end()));

  switch (starts) {
    case AlignmentStarts::kHalfTurns:
      return half_turns;
    case AlignmentStarts::kAxisPermutations:
      return permutations;
    case AlignmentStarts::kCubeRotations: {
      std::vector<Eigen::Matrix3d> all;
      for (const auto& P : permutations)
        for (const auto& H : half_turns) all.push_back(H * P);
      return all;
    }
  }
  NUDGE_FAIL("alignmentRotations: unknown AlignmentStarts value ", static_cast<int>(starts));
}

std::string ShapeMetricsConfig::validate() const {
  if (starts != AlignmentStarts::kHalfTurns && starts != AlignmentStarts::kAxisPermutations &&
      starts != AlignmentStarts::kCubeRotations)
    return bad("starts", static_cast<int>(starts), "must be a value of AlignmentStarts");
  if (icp_max_points < 3) return bad("icp_max_points", icp_max_points, "must be >= 3");
  if (icp_max_iterations < 0) return bad("icp_max_iterations", icp_max_iterations, "must be >= 0");
  if (!(icp_rotation_eps_rad >= 0.0) || !std::isfinite(icp_rotation_eps_rad))
    return bad("icp_rotation_eps_rad", icp_rotation_eps_rad, "must be finite and >= 0");
  if (!(icp_translation_eps_m >= 0.0) || !std::isfinite(icp_translation_eps_m))
    return bad("icp_translation_eps_m", icp_translation_eps_m, "must be finite and >= 0");
  if (!positiveFinite(model_spacing_m))
    return bad("model_spacing_m", model_spacing_m, "must be finite and > 0");
  if (!positiveFinite(silhouette_pixel_m))
    return bad("silhouette_pixel_m", silhouette_pixel_m, "must be finite and > 0");
  if (!(silhouette_spacing_m >= 0.0) || !std::isfinite(silhouette_spacing_m))
    return bad("silhouette_spacing_m", silhouette_spacing_m,
               "must be finite and >= 0 (0 = the completion's spacing)");
  if (!(closing_radius_factor >= 0.0) || !std::isfinite(closing_radius_factor))
    return bad("closing_radius_factor", closing_radius_factor, "must be finite and >= 0");
  return {};
}

ShapeMetricsResult compareShapes(std::span<const Eigen::Vector3f> completed_W,
                                 const TriangleMesh& model_W, const ShapeMetricsConfig& config) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string error = config.validate();
  NUDGE_CHECK(error.empty(), "compareShapes: ", error);
  checkPoints(completed_W, "compareShapes", "completed cloud");
  checkMesh(model_W, "compareShapes");
  std::vector<Eigen::Vector3f> model_points =
      samplePointsOnMeshAtSpacing(model_W, config.model_spacing_m, config.seed);
  // The silhouette sample at the completion's spacing (header comment), at least a pixel: a
  // denser sample would only mark the same pixels again.
  const double spacing = config.silhouette_spacing_m > 0.0
                             ? config.silhouette_spacing_m
                             : std::max(cloudSpacing(completed_W), config.silhouette_pixel_m);
  const std::vector<Eigen::Vector3f> silhouette_model =
      samplePointsOnMeshAtSpacing(model_W, spacing, config.seed + 1);
  return compareSampled(completed_W, std::move(model_points), silhouette_model, spacing, config,
                        t0);
}

ShapeMetricsResult compareShapes(const PointCloud& completed, const TriangleMesh& model_W,
                                 const ShapeMetricsConfig& config) {
  return compareShapes(std::span<const Eigen::Vector3f>(completed.points_W), model_W, config);
}

ShapeMetricsResult compareShapes(std::span<const Eigen::Vector3f> completed_W,
                                 std::span<const Eigen::Vector3f> model_points_W,
                                 const ShapeMetricsConfig& config) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string error = config.validate();
  NUDGE_CHECK(error.empty(), "compareShapes: ", error);
  checkPoints(completed_W, "compareShapes", "completed cloud");
  checkPoints(model_points_W, "compareShapes", "model point set");
  // The closing radius follows the sparser of the two clouds, so that both fill.
  const double spacing = std::max(
      {cloudSpacing(completed_W), cloudSpacing(model_points_W), config.silhouette_pixel_m});
  return compareSampled(completed_W,
                        std::vector<Eigen::Vector3f>(model_points_W.begin(), model_points_W.end()),
                        model_points_W, spacing, config, t0);
}

SilhouetteScores compareSilhouettes(std::span<const Eigen::Vector3f> a_W,
                                    std::span<const Eigen::Vector3f> b_W, double pixel_m,
                                    int closing_radius_px) {
  checkPoints(a_W, "compareSilhouettes", "first point set");
  checkPoints(b_W, "compareSilhouettes", "second point set");
  NUDGE_CHECK(positiveFinite(pixel_m), "compareSilhouettes: pixel_m = ", pixel_m,
              ": must be finite and > 0");
  NUDGE_CHECK(closing_radius_px >= 0, "compareSilhouettes: closing_radius_px = ", closing_radius_px,
              ": must be >= 0");
  SilhouetteScores s;
  const int margin = closing_radius_px + 1;
  const cv::Mat disc =
      closing_radius_px > 0
          ? cv::getStructuringElement(
                cv::MORPH_ELLIPSE, cv::Size(2 * closing_radius_px + 1, 2 * closing_radius_px + 1))
          : cv::Mat();
  for (int axis = 0; axis < 3; ++axis) {
    // Image columns along the next axis, rows along the one after (x: y, z; y: z, x; z: x, y).
    const int cu = (axis + 1) % 3, cv_axis = (axis + 2) % 3;
    Eigen::Vector2d lo(std::numeric_limits<double>::infinity(),
                       std::numeric_limits<double>::infinity());
    Eigen::Vector2d hi = -lo;
    for (const auto set : {a_W, b_W}) {
      for (const auto& p : set) {
        const Eigen::Vector2d q(p[cu], p[cv_axis]);
        lo = lo.cwiseMin(q);
        hi = hi.cwiseMax(q);
      }
    }
    const double cols_d = std::floor((hi.x() - lo.x()) / pixel_m) + 1 + 2 * margin;
    const double rows_d = std::floor((hi.y() - lo.y()) / pixel_m) + 1 + 2 * margin;
    NUDGE_CHECK(cols_d * rows_d <= 1e8, "compareSilhouettes: a ", cols_d, " x ", rows_d,
                " pixel grid (pixel_m = ", pixel_m, ") exceeds 10^8 pixels");
    const int cols = static_cast<int>(cols_d), rows = static_cast<int>(rows_d);
    auto render = [&](std::span<const Eigen::Vector3f> set) {
      cv::Mat img(rows, cols, CV_8UC1, cv::Scalar(0));
      for (const auto& p : set) {
        const int c =
            std::min(cols - 1 - margin, static_cast<int>(std::floor((p[cu] - lo.x()) / pixel_m))) +
            margin;
        const int r = std::min(rows - 1 - margin,
                               static_cast<int>(std::floor((p[cv_axis] - lo.y()) / pixel_m))) +
                      margin;
        img.at<unsigned char>(r, c) = 1;
      }
      // The margin keeps the dilation inside the image, so the closing sees no border.
      if (closing_radius_px > 0) cv::morphologyEx(img, img, cv::MORPH_CLOSE, disc);
      return img;
    };
    const cv::Mat A = render(a_W), B = render(b_W);
    const double na = cv::countNonZero(A), nb = cv::countNonZero(B);
    cv::Mat both, either;
    cv::bitwise_and(A, B, both);
    cv::bitwise_or(A, B, either);
    const double nab = cv::countNonZero(both), nu = cv::countNonZero(either);
    const double N = static_cast<double>(rows) * cols;
    const auto k = static_cast<std::size_t>(axis);
    s.grid_pixels[k] = static_cast<long long>(N);
    s.pixels_a[k] = static_cast<long long>(na);
    s.pixels_b[k] = static_cast<long long>(nb);
    s.iou[k] = nu > 0 ? nab / nu : 0.0;
    // ZNCC of 0/1 images: (mean(ab) - mean(a) mean(b)) / (sd(a) sd(b)), mean(a^2) = mean(a).
    const double ma = na / N, mb = nb / N;
    const double var = ma * (1.0 - ma) * mb * (1.0 - mb);
    s.zncc[k] = var > 0.0 ? (nab / N - ma * mb) / std::sqrt(var) : 0.0;
  }
  return s;
}

}  // namespace nudge::eval
