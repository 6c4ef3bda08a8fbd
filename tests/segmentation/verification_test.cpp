// Closed-form checks of the motion verification (thesis §3.3.4) and of the extension candidates
// (§3.4.1) on a synthetic, noise-free scene: a grey plane at 0.70 m with a red square box top at
// 0.65 m, seen by a 640x480 camera at the world origin (W = C).

#include "nudge/segmentation/verification.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "nudge/core/check.hpp"

namespace nudge {
namespace {

constexpr int kU0 = 300, kU1 = 380, kV0 = 200, kV1 = 280;  // red patch [px]
constexpr float kPlaneZ = 0.70f, kPatchZ = 0.65f;

/// The scene frame; the red patch at (kU0..kU1, kV0..kV1) shifted by shift_px in u.
RgbdFrame sceneFrame(int shift_px) {
  RgbdFrame f;
  f.color = cv::Mat(480, 640, CV_8UC3, cv::Scalar(128, 128, 128));
  f.depth_m = cv::Mat(480, 640, CV_32FC1, cv::Scalar(kPlaneZ));
  const cv::Rect patch(kU0 + shift_px, kV0, kU1 - kU0, kV1 - kV0);
  f.color(patch).setTo(cv::Scalar(30, 30, 200));  // BGR: red
  f.depth_m(patch).setTo(cv::Scalar(kPatchZ));
  return f;
}

OrganizedCloud cloudOf(const RgbdFrame& f) {
  CloudConfig c;
  c.pixel_stride = 2;
  return makeOrganizedCloud(f, c);
}

/// Points of the red patch of `oc` (colour red).
PointCloud patchPoints(const OrganizedCloud& oc) {
  std::vector<int> idx;
  for (int i = 0; i < static_cast<int>(oc.cloud.size()); ++i)
    if (oc.cloud.colors[i][0] > 150) idx.push_back(i);
  return oc.cloud.subset(idx);
}

/// A mask with the patch's old (shift 0) and new (shift_px) places flagged.
cv::Mat changedMask(int shift_px, bool old_place = true, bool new_place = true) {
  cv::Mat m(480, 640, CV_8UC1, cv::Scalar(0));
  if (old_place) m(cv::Rect(kU0, kV0, kU1 - kU0, kV1 - kV0)).setTo(255);
  if (new_place) m(cv::Rect(kU0 + shift_px, kV0, kU1 - kU0, kV1 - kV0)).setTo(255);
  return m;
}

/// The translation in W that moves the patch by shift_px at the patch's depth.
Eigen::Isometry3d shiftOf(int shift_px, double fx) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation().x() = shift_px * kPatchZ / fx;
  return X;
}

constexpr int kShift = 50;  // 50 px at 0.65 m = 5.6 cm

TEST(Verification, MovedPatchIsVerifiedWithAllPointsConfirmed) {
  const OrganizedCloud before = cloudOf(sceneFrame(0)), after = cloudOf(sceneFrame(kShift));
  const PointCloud hyp = patchPoints(before);
  const Eigen::Isometry3d X = shiftOf(kShift, after.camera.fx);
  const VerificationResult r = verifyMotion(hyp, X, after, changedMask(kShift));
  EXPECT_TRUE(r.verified) << r.reason;
  EXPECT_NEAR(r.translation_m, kShift * kPatchZ / after.camera.fx, 1e-9);
  EXPECT_NEAR(r.motion_m, r.translation_m, 1e-6);  // pure translation
  EXPECT_NEAR(r.rotation_deg, 0.0, 1e-9);
  EXPECT_LT(r.mean_cartesian_error_m, 0.0015);  // within the 1.1 mm grid half-spacing
  EXPECT_LT(r.mean_color_error, 1e-6);          // identical colours
  // Every point but possibly the last column (the shift is not a whole grid step) confirmed.
  EXPECT_GE(r.confirmed.size(), hyp.size() * 95 / 100);
}

TEST(Verification, NewPlaceInUnchangedRegionIsRejected) {
  const OrganizedCloud before = cloudOf(sceneFrame(0)), after = cloudOf(sceneFrame(kShift));
  const PointCloud hyp = patchPoints(before);
  const VerificationResult r =
      verifyMotion(hyp, shiftOf(kShift, after.camera.fx), after, changedMask(kShift, true, false));
  EXPECT_FALSE(r.verified);
  EXPECT_NE(r.reason.find("changed region"), std::string::npos) << r.reason;
  // Matched everywhere, but confirmed only where the new place overlaps the old (changed) one.
  const PointCloud moved = hyp.transformed(shiftOf(kShift, after.camera.fx));
  for (int i : r.confirmed) {
    const auto uv = after.camera.project(moved.points_W[i].cast<double>());
    ASSERT_TRUE(uv.has_value());
    EXPECT_LT(uv->x(), kU1 + 0.5);
  }
  EXPECT_LT(r.confirmed.size(), hyp.size() / 2);
}

TEST(Verification, SmallMotionIsRejected) {
  // 10 px at 0.65 m = 1.1 cm < min_motion_m = 2 cm.
  const OrganizedCloud before = cloudOf(sceneFrame(0)), after = cloudOf(sceneFrame(10));
  const VerificationResult r =
      verifyMotion(patchPoints(before), shiftOf(10, after.camera.fx), after, changedMask(10));
  EXPECT_FALSE(r.verified);
  EXPECT_NE(r.reason.find("motion too small"), std::string::npos) << r.reason;
  EXPECT_NEAR(r.motion_m, 10 * kPatchZ / after.camera.fx, 1e-6);
}

TEST(Verification, WrongPoseIsAPoorMatch) {
  const OrganizedCloud before = cloudOf(sceneFrame(0)), after = cloudOf(sceneFrame(kShift));
  // Moved three times as far: the points land 5 cm above the grey plane.
  const VerificationResult r =
      verifyMotion(patchPoints(before), shiftOf(3 * kShift, 579.4), after, changedMask(kShift));
  EXPECT_FALSE(r.verified);
  EXPECT_NE(r.reason.find("no good match"), std::string::npos) << r.reason;
  EXPECT_LT(r.matched_fraction, 0.05);
}

TEST(Verification, RotationAboutTheCentroidCountsAsMotion) {
  // A pure rotation by 90 deg about the optical axis through the patch centre: centroid stays,
  // points move by the mean radius times sqrt(2).
  const OrganizedCloud before = cloudOf(sceneFrame(0));
  const PointCloud hyp = patchPoints(before);
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : hyp.points_W) c += p.cast<double>();
  c /= static_cast<double>(hyp.size());
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  X.translation() = c - X.linear() * c;
  double mean_r = 0.0;
  for (const auto& p : hyp.points_W) mean_r += (p.cast<double>() - c).head<2>().norm();
  mean_r /= static_cast<double>(hyp.size());
  // The square patch maps onto itself: a perfect match, in a changed region, and moved.
  const VerificationResult r = verifyMotion(hyp, X, before, changedMask(0));
  EXPECT_NEAR(r.rotation_deg, 90.0, 1e-9);
  EXPECT_NEAR(r.translation_m, 0.0, 1e-9);
  EXPECT_NEAR(r.motion_m, std::sqrt(2.0) * mean_r, 1e-6);
  EXPECT_TRUE(r.verified) << r.reason;
}

TEST(Verification, AMotionIntoTheSupportIsMeasured) {
  // The grey plane is the support: its normal faces the camera at the origin (height = 0.70 - z),
  // the box top lies 5 cm above it. Each point's material is taken 1.5 cm behind it along the
  // ray (almost +z near the image centre, where the patch is).
  const OrganizedCloud scene = cloudOf(sceneFrame(0));
  const PointCloud hyp = patchPoints(scene);
  const Eigen::Vector4d support(0.0, 0.0, -1.0, kPlaneZ);
  const Eigen::Vector3d camera = Eigen::Vector3d::Zero();
  const auto down = [](double dz) {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation().z() = dz;  // +z is away from the camera: down towards the plane
    return X;
  };
  // Slid sideways, or lowered 3 cm (material 0.5 cm above the plane): nothing in the support.
  EXPECT_EQ(fractionMovedIntoSupport(hyp, shiftOf(kShift, scene.camera.fx), support, camera, 0.015, 0.005), 0.0);
  EXPECT_EQ(fractionMovedIntoSupport(hyp, down(0.03), support, camera, 0.015, 0.005), 0.0);
  // The top laid onto the plane: its material 1.5 cm deep in it, every point counted.
  EXPECT_EQ(fractionMovedIntoSupport(hyp, down(0.05), support, camera, 0.015, 0.005), 1.0);
  // Stood up on its left edge (turned 90 deg about the y axis through it), the 10 cm wide top
  // reaches down into the plane: a point dx from the edge lands 5 cm - dx above it, its material
  // (turned sideways) too, so the points farther than 5.5 cm from the edge count: ~44 %.
  Eigen::Isometry3d tilt = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d pivot = hyp.points_W.front().cast<double>();  // top left corner
  tilt.linear() = Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  tilt.translation() = pivot - tilt.linear() * pivot;
  const double width = (kU1 - kU0) * kPatchZ / scene.camera.fx;
  EXPECT_NEAR(fractionMovedIntoSupport(hyp, tilt, support, camera, 0.015, 0.005),
              (width - 0.055) / width, 0.03);
  EXPECT_EQ(fractionMovedIntoSupport(PointCloud{}, down(0.05), support, camera, 0.015, 0.005), 0.0);
}

TEST(Verification, CandidatesRingTheConfirmedPointsInChangedRegions) {
  const OrganizedCloud before = cloudOf(sceneFrame(0)), after = cloudOf(sceneFrame(kShift));
  const Eigen::Isometry3d X = shiftOf(kShift, after.camera.fx);
  // Confirmed: the central 40x40 px of the patch at its new place.
  PointCloud confirmed;
  const PointCloud patch_new = patchPoints(after);
  for (std::size_t i = 0; i < patch_new.size(); ++i) {
    const Eigen::Vector2i px = patch_new.pixels[i];
    if (px.x() >= kU0 + kShift + 20 && px.x() < kU1 + kShift - 20 && px.y() >= kV0 + 20 &&
        px.y() < kV1 - 20)
      confirmed.push_back(patch_new.points_W[i], patch_new.colors[i], px);
  }
  ASSERT_GT(confirmed.size(), 300u);
  const VerificationConfig config;
  const std::vector<int> cand =
      candidatePoints(confirmed, X, after, changedMask(kShift), after.camera, after.X_WC, config);
  ASSERT_FALSE(cand.empty());
  const KdTree3f tree(confirmed.points_W);
  int outside = 0;
  for (int i : cand) {
    const double d = std::sqrt(tree.nearest(after.cloud.points_W[i]).sq_dist);
    EXPECT_GE(d, config.candidate_min_distance_m - 1e-6);
    EXPECT_LE(d, config.candidate_max_distance_m + 1e-6);
    const Eigen::Vector2i px = after.cloud.pixels[i];
    if (px.x() < kU0 + kShift || px.x() >= kU1 + kShift) ++outside;
  }
  EXPECT_EQ(outside, 0);  // everything beyond the patch is unchanged plane
  // The patch's ring (20 px wide, minus the 3 mm exclusion) is found: ~10 cells of ~2.2 mm.
  EXPECT_GT(cand.size(), 500u);

  // Old positions outside the old changed region: no candidates.
  const cv::Mat new_only = changedMask(kShift, false, true);
  const std::vector<int> none =
      candidatePoints(confirmed, X, after, new_only, after.camera, after.X_WC, config);
  // Points whose old position falls on the overlap of old and new place would still qualify;
  // with a 50 px shift of an 80 px patch, the overlap is 30 px wide and holds the left ring part.
  for (int i : none) EXPECT_GE(after.cloud.pixels[i].x() - kShift, kU0 + kShift - 1);
  EXPECT_LT(none.size(), cand.size());
}

TEST(Verification, InvalidConfigNamesTheField) {
  VerificationConfig c;
  c.min_changed_fraction = 1.5;
  EXPECT_NE(c.validate().find("min_changed_fraction"), std::string::npos);
  c = VerificationConfig{};
  c.candidate_max_distance_m = 0.001;
  EXPECT_NE(c.validate().find("candidate_max_distance_m"), std::string::npos);
  const OrganizedCloud oc = cloudOf(sceneFrame(0));
  EXPECT_THROW(verifyMotion(patchPoints(oc), Eigen::Isometry3d::Identity(), oc,
                            cv::Mat(10, 10, CV_8UC1), VerificationConfig{}),
               Error);
}

}  // namespace
}  // namespace nudge
