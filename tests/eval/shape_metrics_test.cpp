// Closed-form checks of the shape quality measures of thesis §6.2.1: area-uniform mesh sampling,
// the start rotations, silhouette IoU/ZNCC of rectangles counted by hand, and compareShapes on
// boxes whose point-to-surface distances are known in closed form: a box against itself, shifted
// by 1 cm, with half of it missing, and an asymmetric model rotated far from its pose. Bad inputs
// and configs are errors that name their cause.

#include "nudge/eval/shape_metrics.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <set>

#include "nudge/core/check.hpp"
#include "support/shared_paths.hpp"
#include "support/box_mesh.hpp"

namespace nudge::eval {
namespace {

using nudge::test::boxMesh;

/// Two meshes as one (the second's indices shifted).
TriangleMesh merged(TriangleMesh a, const TriangleMesh& b) {
  const int offset = static_cast<int>(a.vertices.size());
  a.vertices.insert(a.vertices.end(), b.vertices.begin(), b.vertices.end());
  for (const auto& f : b.faces) a.faces.push_back(f + Eigen::Vector3i::Constant(offset));
  return a;
}

/// Exact distance of p to the surface of the box [lo, hi]: outside, the distance to the box;
/// inside, the distance to the nearest face.
double distanceToBoxSurface(const Eigen::Vector3d& p, const Eigen::Vector3d& lo,
                            const Eigen::Vector3d& hi) {
  const Eigen::Vector3d out = (lo - p).cwiseMax(p - hi).cwiseMax(0.0);
  if (out.squaredNorm() > 0.0) return out.norm();
  return std::min((p - lo).minCoeff(), (hi - p).minCoeff());
}

std::vector<Eigen::Vector3f> shifted(std::vector<Eigen::Vector3f> p, const Eigen::Vector3f& t) {
  for (auto& q : p) q += t;
  return p;
}

/// Expects `fn` to throw a one-line nudge::Error containing every part of `parts`.
template <typename Fn>
void expectError(Fn&& fn, std::initializer_list<std::string> parts) {
  try {
    fn();
    ADD_FAILURE() << "no nudge::Error thrown";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    for (const auto& p : parts)
      EXPECT_NE(what.find(p), std::string::npos) << what << " lacks '" << p << "'";
  } catch (const std::exception& e) {
    ADD_FAILURE() << "wrong exception type: " << e.what();
  }
}

// A 10 x 6 x 4 cm box (a small food box): no two dimensions alike, so its silhouettes differ.
const Eigen::Vector3d kLo(0.20, -0.10, 0.0), kHi(0.30, -0.04, 0.04);

// ---- sampling ---------------------------------------------------------------------------------

TEST(ShapeMetricsSampling, PointsLieOnTheSurfaceWithAreaProportionalCounts) {
  const TriangleMesh box = boxMesh(kLo, kHi);
  EXPECT_NEAR(meshArea(box), 2 * (0.1 * 0.06 + 0.1 * 0.04 + 0.06 * 0.04), 1e-12);
  const std::vector<Eigen::Vector3f> p = samplePointsOnMesh(box, 20000, 7);
  ASSERT_EQ(p.size(), 20000u);
  int on_bottom = 0;  // z = 0 face: area 0.006 of 0.0248
  for (const auto& q : p) {
    EXPECT_LT(distanceToBoxSurface(q.cast<double>(), kLo, kHi), 1e-7);
    if (std::abs(q.z() - kLo.z()) < 1e-7) ++on_bottom;
  }
  // Binomial(20000, 0.2419): mean 4839, sd 61; 4 sd.
  EXPECT_NEAR(on_bottom, 20000 * 0.006 / 0.0248, 4 * 61);
  // Reproducible from the seed, different for another.
  EXPECT_EQ(samplePointsOnMesh(box, 100, 7)[99], samplePointsOnMesh(box, 100, 7)[99]);
  EXPECT_NE(samplePointsOnMesh(box, 100, 7)[99], samplePointsOnMesh(box, 100, 8)[99]);
  // At a spacing: ceil(area / s^2) points.
  EXPECT_EQ(samplePointsOnMeshAtSpacing(box, 0.002, 1).size(), 6200u);
}

TEST(ShapeMetricsStarts, FourSixAndTwentyFourDistinctProperRotationsIdentityFirst) {
  const std::vector<Eigen::Matrix3d> cube = alignmentRotations(AlignmentStarts::kCubeRotations);
  for (const AlignmentStarts s : {AlignmentStarts::kHalfTurns, AlignmentStarts::kAxisPermutations,
                                  AlignmentStarts::kCubeRotations}) {
    const std::vector<Eigen::Matrix3d> r = alignmentRotations(s);
    EXPECT_EQ(r.size(), s == AlignmentStarts::kHalfTurns          ? 4u
                        : s == AlignmentStarts::kAxisPermutations ? 6u
                                                                  : 24u);
    EXPECT_TRUE(r[0].isIdentity());
    std::set<std::vector<int>> distinct;
    for (const auto& R : r) {
      EXPECT_TRUE((R * R.transpose()).isIdentity(1e-12));
      EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
      distinct.insert(std::vector<int>(R.data(), R.data() + 9));  // entries are 0 and +-1
      // Every start of the smaller sets is one of the 24.
      EXPECT_TRUE(std::any_of(cube.begin(), cube.end(),
                              [&](const Eigen::Matrix3d& C) { return C.isApprox(R); }));
    }
    EXPECT_EQ(distinct.size(), r.size());
  }
}

// ---- silhouettes ------------------------------------------------------------------------------

/// Points at the centres of the pixels [0, nx) x [0, ny) of a 1 mm grid in the plane z = 0, plus
/// the origin, which pins the grid's corner to (0, 0) (and lies in pixel (0, 0) already).
std::vector<Eigen::Vector3f> pixelRectangle(int nx, int ny) {
  std::vector<Eigen::Vector3f> p = {Eigen::Vector3f::Zero()};
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j) p.emplace_back((i + 0.5f) * 1e-3f, (j + 0.5f) * 1e-3f, 0.0f);
  return p;
}

TEST(ShapeMetricsSilhouettes, RectanglesGiveTheHandCountedIouAndZncc) {
  // A: 20 x 10 px, B: its left half, 10 x 10 px, no closing (margin 1 px).
  const SilhouetteScores s =
      compareSilhouettes(pixelRectangle(20, 10), pixelRectangle(10, 10), 1e-3, 0);
  // Along z (image over x, y): |A| = 200, |B| = 100, |A n B| = 100, grid (20+2) x (10+2).
  EXPECT_EQ(s.pixels_a[2], 200);
  EXPECT_EQ(s.pixels_b[2], 100);
  EXPECT_EQ(s.grid_pixels[2], 22 * 12);
  EXPECT_DOUBLE_EQ(s.iou[2], 0.5);
  const double N = 264, ma = 200 / N, mb = 100 / N;
  EXPECT_NEAR(s.zncc[2], (100 / N - ma * mb) / std::sqrt(ma * (1 - ma) * mb * (1 - mb)), 1e-12);
  // Along x (image over y, z): both are the same 10 px row: identical.
  EXPECT_DOUBLE_EQ(s.iou[0], 1.0);
  EXPECT_NEAR(s.zncc[0], 1.0, 1e-12);
  // Along y (image over z, x): a 20 px column against its first 10 px.
  EXPECT_DOUBLE_EQ(s.iou[1], 0.5);
}

TEST(ShapeMetricsSilhouettes, ClosingFillsTheGapsOfASparseSampleButNotTheOutline) {
  // The same 20 x 10 mm rectangle as a full 1 mm grid and as every 3rd point in x and y: without
  // closing the sparse one covers 7 x 4 = 28 px; closed with radius 2 every pixel inside the
  // 19 x 10 px spanned by its outermost points (0.5 .. 18.5 mm) is set, and none outside; on the
  // border rows and columns only the points' own pixels are sure to stay (a disc's single-pixel
  // tip reaches the next row out only at a point).
  std::vector<Eigen::Vector3f> sparse = {Eigen::Vector3f::Zero()};
  for (int i = 0; i < 20; i += 3)
    for (int j = 0; j < 10; j += 3) sparse.emplace_back((i + 0.5f) * 1e-3f, (j + 0.5f) * 1e-3f, 0);
  const SilhouetteScores open = compareSilhouettes(pixelRectangle(20, 10), sparse, 1e-3, 0);
  EXPECT_EQ(open.pixels_b[2], 28);
  const SilhouetteScores closed = compareSilhouettes(pixelRectangle(20, 10), sparse, 1e-3, 2);
  EXPECT_EQ(closed.pixels_a[2], 200);
  EXPECT_GE(closed.pixels_b[2], 17 * 8 + 2 * 7 + 2 * 4 - 4);  // interior + border points
  EXPECT_LE(closed.pixels_b[2], 19 * 10);
  std::cout << "closed sparse rectangle: " << closed.pixels_b[2] << " of 190 px\n";
}

// ---- compareShapes ----------------------------------------------------------------------------

TEST(ShapeMetrics, ABoxSampleAgainstItsOwnMeshScoresPerfectly) {
  const TriangleMesh box = boxMesh(kLo, kHi);
  // A sensor-like 3 mm sample (random: harsher than a grid for the silhouettes).
  const std::vector<Eigen::Vector3f> completed = samplePointsOnMeshAtSpacing(box, 0.003, 11);
  const ShapeMetricsResult r = compareShapes(completed, box);
  for (const ShapeScores& s : {r.aligned, r.unaligned}) {
    // Completed -> model: the floor of the 1 mm model sample (~0.5 mm).
    EXPECT_LT(s.completed_to_model_mm, 0.8);
    // Model -> completed: the floor of the 3 mm sample (~1.5 mm), below the spacing.
    EXPECT_LT(s.model_to_completed_mm, 2.0);
    EXPECT_GT(s.iou, 0.97);
    EXPECT_GT(s.zncc, 0.97);
    for (int k = 0; k < 3; ++k) EXPECT_GT(s.iou_axis[k], 0.95) << "axis " << k;
  }
  EXPECT_EQ(r.num_starts, 25);
  EXPECT_EQ(r.completed_points, 2756);  // ceil(0.0248 / 9e-6)
  EXPECT_EQ(r.model_points, 24800);
  std::cout << "box vs itself: c->m " << r.aligned.completed_to_model_mm << " mm, m->c "
            << r.aligned.model_to_completed_mm << " mm, IoU " << r.aligned.iou << ", ZNCC "
            << r.aligned.zncc << ", spacing " << 1000 * r.silhouette_spacing_m << " mm, closing "
            << r.closing_radius_px << " px, " << r.ms << " ms\n";
}

TEST(ShapeMetrics, AShiftedBoxIsRealignedAndItsUnalignedFiguresAreTheClosedFormOnes) {
  const TriangleMesh box = boxMesh(kLo, kHi);
  const Eigen::Vector3d t(0.01, 0, 0);
  const std::vector<Eigen::Vector3f> completed =
      shifted(samplePointsOnMeshAtSpacing(box, 0.002, 12), t.cast<float>());
  const ShapeMetricsResult r = compareShapes(completed, box);

  // Unaligned, completed -> model: the mean exact distance of the completed points to the box,
  // plus at most the model sample's floor. Model -> completed: by symmetry the same mean over the
  // model's surface against the shifted box, plus the 2 mm sample's floor.
  double expected_cm = 0, expected_mc = 0;
  for (const auto& p : completed) expected_cm += distanceToBoxSurface(p.cast<double>(), kLo, kHi);
  expected_cm *= 1000.0 / static_cast<double>(completed.size());
  const std::vector<Eigen::Vector3f> model = samplePointsOnMeshAtSpacing(box, 0.001, 99);
  for (const auto& p : model)
    expected_mc += distanceToBoxSurface(p.cast<double>(), kLo + t, kHi + t);
  expected_mc *= 1000.0 / static_cast<double>(model.size());
  EXPECT_GT(expected_cm, 1.5);  // the shift matters: the faces across it are ~1 cm off
  EXPECT_GE(r.unaligned.completed_to_model_mm, expected_cm - 0.05);
  EXPECT_LT(r.unaligned.completed_to_model_mm, expected_cm + 0.6);
  EXPECT_GE(r.unaligned.model_to_completed_mm, expected_mc - 0.05);
  EXPECT_LT(r.unaligned.model_to_completed_mm, expected_mc + 1.2);
  // Silhouettes: along x the same 6 x 4 cm rectangle; along y and z a 10 cm extent shifted by
  // 1 cm: IoU = (10 - 1) / (10 + 1).
  EXPECT_GT(r.unaligned.iou_axis[0], 0.97);
  EXPECT_NEAR(r.unaligned.iou_axis[1], 9.0 / 11.0, 0.03);
  EXPECT_NEAR(r.unaligned.iou_axis[2], 9.0 / 11.0, 0.03);

  // Aligned: the shift is undone (up to the box's symmetries, which leave the figures alike).
  EXPECT_LT(r.aligned.completed_to_model_mm, 0.8);
  EXPECT_LT(r.aligned.model_to_completed_mm, 1.5);
  EXPECT_GT(r.aligned.iou, 0.97);
  EXPECT_GT(r.aligned.zncc, 0.97);
  for (int k = 0; k < 3; ++k) EXPECT_GT(r.aligned.iou_axis[k], 0.95) << "axis " << k;
  const Eigen::Vector3d c = (kLo + kHi) / 2 + t;  // the completion's centre goes to the box's
  EXPECT_LT((r.X_model_completed * c - (kLo + kHi) / 2).norm(), 1e-3);
  std::cout << "box shifted 1 cm: unaligned c->m " << r.unaligned.completed_to_model_mm
            << " (closed form " << expected_cm << "), m->c " << r.unaligned.model_to_completed_mm
            << " (" << expected_mc << ") mm, IoU " << r.unaligned.iou << "; aligned c->m "
            << r.aligned.completed_to_model_mm << " mm, IoU " << r.aligned.iou << "\n";
}

TEST(ShapeMetrics, HalfABoxLacksTheModelsOtherHalf) {
  // The completion holds only the part of the box's surface with x <= the middle: an open box.
  const TriangleMesh box = boxMesh(kLo, kHi);
  const double mid = (kLo.x() + kHi.x()) / 2;
  std::vector<Eigen::Vector3f> completed;
  for (const auto& p : samplePointsOnMeshAtSpacing(box, 0.002, 13))
    if (p.x() <= mid) completed.push_back(p);
  const ShapeMetricsResult r = compareShapes(completed, box);

  // Model -> completed in closed form: 0 on the kept half; on the four side faces of the other
  // half the distance to the cut edge, x - mid; on the far face (x = hi) the distance to the
  // nearest cut edge, sqrt((hi - mid)^2 + e^2), e = distance to the face's border.
  auto toHalf = [&](const Eigen::Vector3d& p) {
    if (p.x() <= mid) return 0.0;
    if (std::abs(p.x() - kHi.x()) < 1e-9) {
      const double e =
          std::min({p.y() - kLo.y(), kHi.y() - p.y(), p.z() - kLo.z(), kHi.z() - p.z()});
      return std::hypot(kHi.x() - mid, e);
    }
    return p.x() - mid;
  };
  double expected_mc = 0;
  const std::vector<Eigen::Vector3f> model = samplePointsOnMeshAtSpacing(box, 0.001, 98);
  for (const auto& p : model) expected_mc += toHalf(p.cast<double>());
  expected_mc *= 1000.0 / static_cast<double>(model.size());
  EXPECT_GT(expected_mc, 15.0);

  for (const ShapeScores& s : {r.unaligned, r.aligned}) {
    EXPECT_LT(s.completed_to_model_mm, 0.8);  // every completed point is on the model
    EXPECT_GE(s.model_to_completed_mm, expected_mc - 0.3);
    EXPECT_LT(s.model_to_completed_mm, expected_mc + 1.2);
    // Silhouettes: along x the full 6 x 4 cm face is there; along y and z half of the 10 cm.
    EXPECT_GT(s.iou_axis[0], 0.97);
    EXPECT_NEAR(s.iou_axis[1], 0.5, 0.04);
    EXPECT_NEAR(s.iou_axis[2], 0.5, 0.04);
    EXPECT_NEAR(s.iou, 2.0 / 3.0, 0.03);
  }
  std::cout << "half box: m->c " << r.unaligned.model_to_completed_mm << " mm (closed form "
            << expected_mc << "), c->m " << r.unaligned.completed_to_model_mm << " mm, IoU "
            << r.unaligned.iou << " (2/3), ZNCC " << r.unaligned.zncc << "\n";
}

TEST(ShapeMetrics, ARotatedCopyOfAnAsymmetricModelIsFoundByTheMultiStartIcp) {
  // Two boxes of different sizes, one standing on a corner of the other: no rotational symmetry,
  // so the alignment is unique.
  const TriangleMesh model =
      merged(boxMesh({0, 0, 0}, {0.12, 0.07, 0.03}), boxMesh({0.0, 0.0, 0.03}, {0.03, 0.03, 0.11}));
  Eigen::Isometry3d X_true = Eigen::Isometry3d::Identity();  // completion = X_true * model
  X_true.linear() = (Eigen::AngleAxisd(100 * M_PI / 180, Eigen::Vector3d::UnitZ()) *
                     Eigen::AngleAxisd(35 * M_PI / 180, Eigen::Vector3d::UnitX()))
                        .toRotationMatrix();
  X_true.translation() = Eigen::Vector3d(0.3, -0.2, 0.1);
  std::vector<Eigen::Vector3f> completed;
  for (const auto& p : samplePointsOnMeshAtSpacing(model, 0.003, 14))
    completed.push_back((X_true * p.cast<double>()).cast<float>());

  for (const AlignmentStarts starts :
       {AlignmentStarts::kCubeRotations, AlignmentStarts::kAxisPermutations}) {
    ShapeMetricsConfig config;
    config.starts = starts;
    const ShapeMetricsResult r = compareShapes(completed, model, config);
    EXPECT_EQ(r.num_starts, starts == AlignmentStarts::kCubeRotations ? 25 : 7);
    // Found: the alignment is the inverse of the applied motion.
    const Eigen::Isometry3d E = r.X_model_completed * X_true;
    EXPECT_LT(Eigen::AngleAxisd(E.rotation()).angle() * 180 / M_PI, 1.0);
    EXPECT_LT(E.translation().norm(), 2e-3);
    EXPECT_LT(r.aligned.completed_to_model_mm, 0.8);
    EXPECT_LT(r.aligned.model_to_completed_mm, 2.0);
    EXPECT_GT(r.aligned.iou, 0.95);
    // Unaligned it is far off.
    EXPECT_GT(r.unaligned.completed_to_model_mm, 50.0);
    EXPECT_LT(r.unaligned.iou, 0.2);
    std::cout << "rotated asymmetric model, " << r.num_starts << " starts: start " << r.best_start
              << " won, aligned c->m " << r.aligned.completed_to_model_mm << " mm, IoU "
              << r.aligned.iou << ", " << r.ms << " ms\n";
  }
}

TEST(ShapeMetrics, AModelGivenAsPointsScoresLikeItsMesh) {
  const TriangleMesh box = boxMesh(kLo, kHi);
  const std::vector<Eigen::Vector3f> completed = samplePointsOnMeshAtSpacing(box, 0.003, 15);
  const std::vector<Eigen::Vector3f> model = samplePointsOnMeshAtSpacing(box, 0.001, 16);
  const ShapeMetricsResult from_points =
      compareShapes(completed, std::span<const Eigen::Vector3f>(model));
  const ShapeMetricsResult from_mesh = compareShapes(completed, box);
  EXPECT_NEAR(from_points.unaligned.completed_to_model_mm,
              from_mesh.unaligned.completed_to_model_mm, 0.05);
  EXPECT_NEAR(from_points.unaligned.model_to_completed_mm,
              from_mesh.unaligned.model_to_completed_mm, 0.1);
  EXPECT_GT(from_points.unaligned.iou, 0.97);
  // The PointCloud overload is the same as the span one.
  const ShapeMetricsResult from_cloud = compareShapes(PointCloud::fromPoints(completed), box);
  EXPECT_DOUBLE_EQ(from_cloud.aligned.iou, from_mesh.aligned.iou);
}

TEST(ShapeMetrics, AYcbScanSampledLikeASegmentScoresNearlyPerfectly) {
  // A real scan (16 384 faces) against a 4 mm sample of itself moved by 5 mm: the figures a
  // perfect completion would get, and the time the evaluation costs per object.
  const TriangleMesh mustard = readObj(test::ycbDir() / "006_mustard_bottle" / "visual.obj");
  const std::vector<Eigen::Vector3f> completed =
      shifted(samplePointsOnMeshAtSpacing(mustard, 0.004, 17), {0.005f, 0.0f, 0.0f});
  const ShapeMetricsResult r = compareShapes(completed, mustard);
  EXPECT_LT(r.aligned.completed_to_model_mm, 0.8);
  EXPECT_LT(r.aligned.model_to_completed_mm, 2.5);
  EXPECT_GT(r.aligned.iou, 0.95);
  EXPECT_GT(r.aligned.zncc, 0.95);
  EXPECT_GT(r.unaligned.completed_to_model_mm, 1.5);  // 5 mm off on the sides facing +-x
  EXPECT_LT(r.unaligned.iou, r.aligned.iou);
  // The alignment undoes the shift (the bottle has no rotational symmetry that would fit as well).
  const Eigen::Isometry3d E = r.X_model_completed * Eigen::Translation3d(0.005, 0, 0);
  EXPECT_LT(Eigen::AngleAxisd(E.rotation()).angle() * 180 / M_PI, 1.0);
  EXPECT_LT(E.translation().norm(), 1e-3);
  std::cout << "006_mustard_bottle 4 mm sample moved 5 mm: aligned c->m "
            << r.aligned.completed_to_model_mm << ", m->c " << r.aligned.model_to_completed_mm
            << " mm, IoU " << r.aligned.iou << ", ZNCC " << r.aligned.zncc << "; unaligned c->m "
            << r.unaligned.completed_to_model_mm << " mm, IoU " << r.unaligned.iou << "; "
            << r.model_points << " model points, " << r.ms << " ms\n";
}

// ---- errors -----------------------------------------------------------------------------------

TEST(ShapeMetrics, BadInputsAreOneLineErrorsNamingTheirCause) {
  const TriangleMesh box = boxMesh(kLo, kHi);
  const std::vector<Eigen::Vector3f> good = samplePointsOnMeshAtSpacing(box, 0.005, 1);
  expectError([&] { compareShapes(std::vector<Eigen::Vector3f>{}, box); },
              {"compareShapes", "completed cloud is empty"});
  std::vector<Eigen::Vector3f> nan = good;
  nan[17].y() = std::numeric_limits<float>::quiet_NaN();
  expectError([&] { compareShapes(nan, box); }, {"point 17", "not finite"});
  expectError([&] { compareShapes(good, TriangleMesh{}); }, {"model mesh has no faces"});
  TriangleMesh bad_vertex = box;
  bad_vertex.vertices[3].x() = std::numeric_limits<double>::infinity();
  expectError([&] { compareShapes(good, bad_vertex); }, {"model vertex 3", "not finite"});
  TriangleMesh bad_face = box;
  bad_face.faces[5][1] = 8;
  expectError([&] { compareShapes(good, bad_face); }, {"model face 5", "[0, 8)"});
  TriangleMesh flat = box;
  for (auto& v : flat.vertices) v.z() = 0;  // all faces collapse onto a plane ...
  for (auto& v : flat.vertices) v.y() = 0;  // ... and then onto a line: zero area
  expectError([&] { compareShapes(good, flat); }, {"zero area"});
  expectError([&] { compareShapes(good, std::span<const Eigen::Vector3f>()); },
              {"model point set is empty"});
  expectError([&] { samplePointsOnMeshAtSpacing(box, 1e-6, 1); },
              {"spacing_m = 1e-06", "more than 50 million"});
  expectError([&] { samplePointsOnMesh(box, 0, 1); }, {"count = 0"});
  expectError([&] { compareSilhouettes(good, good, 0.0, 1); }, {"pixel_m = 0"});
  expectError([&] { compareSilhouettes(good, good, 0.002, -1); }, {"closing_radius_px = -1"});
  expectError([&] { compareSilhouettes(good, good, 1e-7, 0); }, {"exceeds 10^8 pixels"});
}

TEST(ShapeMetricsConfig, ValidateNamesFieldValueAndConstraint) {
  EXPECT_EQ(ShapeMetricsConfig{}.validate(), "");
  auto check = [](auto mutate, const std::string& field) {
    ShapeMetricsConfig c;
    mutate(c);
    const std::string msg = c.validate();
    EXPECT_NE(msg.find("ShapeMetricsConfig." + field), std::string::npos) << msg;
    expectError(
        [&] {
          compareShapes(std::vector<Eigen::Vector3f>{{0, 0, 0}}, boxMesh(kLo, kHi), c);
        },
        {field});
  };
  check([](ShapeMetricsConfig& c) { c.icp_max_points = 2; }, "icp_max_points = 2");
  check([](ShapeMetricsConfig& c) { c.icp_max_iterations = -1; }, "icp_max_iterations = -1");
  check([](ShapeMetricsConfig& c) { c.icp_rotation_eps_rad = -1; }, "icp_rotation_eps_rad");
  check([](ShapeMetricsConfig& c) { c.icp_translation_eps_m = NAN; }, "icp_translation_eps_m");
  check([](ShapeMetricsConfig& c) { c.model_spacing_m = 0; }, "model_spacing_m = 0");
  check([](ShapeMetricsConfig& c) { c.silhouette_pixel_m = -0.002; }, "silhouette_pixel_m");
  check([](ShapeMetricsConfig& c) { c.silhouette_spacing_m = -1; }, "silhouette_spacing_m");
  check([](ShapeMetricsConfig& c) { c.closing_radius_factor = INFINITY; }, "closing_radius_factor");
  check([](ShapeMetricsConfig& c) { c.starts = static_cast<AlignmentStarts>(7); }, "starts = 7");
}

TEST(ShapeMetrics, DegenerateButValidCompletionsDoNotCrash) {
  // One point, and three collinear points: the rigid fit is degenerate, the ICP keeps its start.
  const TriangleMesh box = boxMesh(kLo, kHi);
  const ShapeMetricsResult one =
      compareShapes(std::vector<Eigen::Vector3f>{{0.25f, -0.07f, 0.0f}}, box);
  EXPECT_LT(one.unaligned.completed_to_model_mm, 0.8);
  EXPECT_GT(one.unaligned.model_to_completed_mm, 30.0);
  const ShapeMetricsResult line = compareShapes(
      std::vector<Eigen::Vector3f>{
          {0.2f, -0.1f, 0.0f}, {0.205f, -0.1f, 0.0f}, {0.21f, -0.1f, 0.0f}},
      box);
  EXPECT_TRUE(std::isfinite(line.aligned.completed_to_model_mm));
  EXPECT_TRUE(std::isfinite(line.aligned.iou));
}

}  // namespace
}  // namespace nudge::eval
