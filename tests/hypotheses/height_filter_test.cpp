// Tests of the pushability filter (thesis §3.1.4): on a ray-cast scene with known geometry (a box
// on a table, the floor below it and a wall behind, seen from 45 deg above) the support plane and
// the heights match the truth, the box passes and the table, floor and wall never do, with and
// without a camera pose. On real frames of ../shared/real, objects annotated by hand are kept and
// table and floor are rejected, and bad input is refused.

#include "nudge/hypotheses/height_filter.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>
#include <vector>

#include "nudge/core/check.hpp"
#include "nudge/core/frame_io.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/hypotheses/color_regions.hpp"
#include "nudge/hypotheses/saliency.hpp"
#include "support/real_annotations.hpp"

namespace nudge {
namespace {

constexpr double kPi = 3.14159265358979323846;

/// What a pixel's ray hits in the synthetic scene.
enum class Surface : unsigned char { kNone, kTable, kBox, kFloor, kWall };

/// World z up. A table top at z = 0.75 over x in [0.3, 1.1], y in [-0.5, 0.5]; an axis-aligned
/// box of 12 x 10 x 10 cm standing on it at (0.62, 0.05); the floor z = 0; a wall x = 1.35 facing
/// the camera. The camera is at (0, 0, 1.35), 0.6 m above the table, pitched down 45 deg.
struct SyntheticScene {
  double table_z = 0.75;
  Eigen::AlignedBox3d box{Eigen::Vector3d(0.56, 0.0, 0.75), Eigen::Vector3d(0.68, 0.10, 0.85)};
  bool with_box = true;
  double wall_x = 1.35;
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();

  SyntheticScene() {
    const double a = 45.0 * kPi / 180.0;
    const Eigen::Vector3d z_C(std::cos(a), 0.0, -std::sin(a));  // optical axis, 45 deg down
    const Eigen::Vector3d x_C(0.0, -1.0, 0.0);                  // image right = world -y
    const Eigen::Vector3d y_C = z_C.cross(x_C);                 // image down
    X_WC.linear().col(0) = x_C;
    X_WC.linear().col(1) = y_C;
    X_WC.linear().col(2) = z_C;
    X_WC.translation() = Eigen::Vector3d(0.0, 0.0, 1.35);
  }

  /// Ray parameter t of the first hit of o + t r (r in W), and the surface.
  std::pair<double, Surface> cast(const Eigen::Vector3d& o, const Eigen::Vector3d& r) const {
    double best = std::numeric_limits<double>::infinity();
    Surface hit = Surface::kNone;
    const auto consider = [&](double t, Surface s) {
      if (t > 1e-9 && t < best) {
        best = t;
        hit = s;
      }
    };
    if (std::abs(r.z()) > 1e-12) {
      const double t = (table_z - o.z()) / r.z();
      const Eigen::Vector3d p = o + t * r;
      if (p.x() >= 0.3 && p.x() <= 1.1 && std::abs(p.y()) <= 0.5) consider(t, Surface::kTable);
      consider(-o.z() / r.z(), Surface::kFloor);
    }
    if (std::abs(r.x()) > 1e-12) consider((wall_x - o.x()) / r.x(), Surface::kWall);
    if (with_box) {  // slab test
      double t0 = -std::numeric_limits<double>::infinity(),
             t1 = std::numeric_limits<double>::infinity();
      for (int k = 0; k < 3; ++k) {
        if (std::abs(r[k]) < 1e-12) {
          if (o[k] < box.min()[k] || o[k] > box.max()[k]) t0 = t1 + 1.0;
          continue;
        }
        double ta = (box.min()[k] - o[k]) / r[k], tb = (box.max()[k] - o[k]) / r[k];
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
      }
      if (t0 <= t1) consider(t0, Surface::kBox);
    }
    return {best, hit};
  }

  /// The frame (depth with 1 mm Gaussian noise, plain grey colour) and the surface per pixel.
  RgbdFrame render(cv::Mat* surfaces, bool pose_known) const {
    RgbdFrame frame;
    frame.camera = CameraModel{};  // 640x480, f = 525
    frame.color = cv::Mat(480, 640, CV_8UC3, cv::Scalar(128, 128, 128));
    frame.depth_m = cv::Mat(480, 640, CV_32FC1, cv::Scalar(0.0f));
    *surfaces = cv::Mat(480, 640, CV_8UC1, cv::Scalar(0));
    Rng rng(11);
    for (int v = 0; v < 480; ++v) {
      for (int u = 0; u < 640; ++u) {
        // Ray with z_C = 1, so the ray parameter is the depth along the optical axis.
        const Eigen::Vector3d r_C((u - frame.camera.cx) / frame.camera.fx,
                                  (v - frame.camera.cy) / frame.camera.fy, 1.0);
        const auto [t, s] = cast(X_WC.translation(), X_WC.linear() * r_C);
        surfaces->at<unsigned char>(v, u) = static_cast<unsigned char>(s);
        if (s != Surface::kNone && t < 10.0)
          frame.depth_m.at<float>(v, u) = static_cast<float>(t + rng.normal(0.0, 0.001));
      }
    }
    frame.pose_known = pose_known;
    frame.X_WC = pose_known ? X_WC : Eigen::Isometry3d::Identity();
    return frame;
  }
};

std::vector<cv::Point> pixelsOf(const cv::Mat& surfaces, Surface s,
                                const cv::Rect& within = {0, 0, 640, 480}) {
  std::vector<cv::Point> pixels;
  for (int v = within.y; v < within.y + within.height; ++v) {
    for (int u = within.x; u < within.x + within.width; ++u) {
      if (surfaces.at<unsigned char>(v, u) == static_cast<unsigned char>(s))
        pixels.emplace_back(u, v);
    }
  }
  return pixels;
}

std::vector<cv::Point> boxPixels(const cv::Rect& rect) {
  std::vector<cv::Point> pixels;
  for (int y = rect.y; y < rect.y + rect.height; ++y) {
    for (int x = rect.x; x < rect.x + rect.width; ++x) pixels.emplace_back(x, y);
  }
  return pixels;
}

/// The filter's verdicts on the synthetic scene, shared by the posed and unposed variants.
void expectSyntheticVerdicts(const HeightMap& map, const cv::Mat& surfaces) {
  const std::vector<cv::Point> box = pixelsOf(surfaces, Surface::kBox);
  const std::vector<cv::Point> table = pixelsOf(surfaces, Surface::kTable);
  const std::vector<cv::Point> floor = pixelsOf(surfaces, Surface::kFloor);
  const std::vector<cv::Point> wall = pixelsOf(surfaces, Surface::kWall);
  ASSERT_GT(box.size(), 2000u);
  ASSERT_GT(table.size(), 50000u);
  ASSERT_GT(floor.size(), 1000u);
  ASSERT_GT(wall.size(), 1000u);

  double score = 0.0;
  EXPECT_TRUE(liesHigherThanSurroundings(map, box, {}, &score));
  EXPECT_GT(score, 0.02);
  EXPECT_FALSE(liesHigherThanSurroundings(map, table, {}, &score)) << "score " << score;
  EXPECT_FALSE(liesHigherThanSurroundings(map, floor)) << "the floor below the table";
  EXPECT_FALSE(liesHigherThanSurroundings(map, wall)) << "the wall behind the table";
  // The top 40 rows of wall are within 0..10 cm of the table's height (the rays hit the wall at
  // z_W 0.745..0.85), so only the support-area test (pixel or foot over the table) rejects them.
  const std::vector<cv::Point> low_wall = pixelsOf(surfaces, Surface::kWall, {0, 0, 640, 40});
  ASSERT_GT(low_wall.size(), 1000u);
  EXPECT_FALSE(liesHigherThanSurroundings(map, low_wall));
  // The table right next to the box is lower than its surroundings, not higher.
  EXPECT_FALSE(
      liesHigherThanSurroundings(map, pixelsOf(surfaces, Surface::kTable, {250, 150, 150, 150})));
  // The box's bounding rectangle, which holds some table around the box, still passes.
  const cv::Rect box_rect = cv::boundingRect(box);
  EXPECT_TRUE(liesHigherThanSurroundings(map, boxPixels(box_rect)));
}

TEST(HeightFilter, SyntheticBoxOnTableWithKnownPose) {
  const SyntheticScene scene;
  cv::Mat surfaces;
  const RgbdFrame frame = scene.render(&surfaces, true);
  ASSERT_EQ(frame.validate(), "");
  const HeightMap map = computeHeightMap(frame);
  ASSERT_TRUE(map.valid) << map.failure;
  // The support is the table top z_W = 0.75: n = z_W, d = -0.75.
  EXPECT_GT(map.support_plane_W.head<3>().dot(Eigen::Vector3d::UnitZ()),
            std::cos(0.5 * kPi / 180.0));
  EXPECT_NEAR(map.support_plane_W[3], -0.75, 0.002);
  // Heights match the geometry: box top 0.10 m, table 0, floor -0.75 m.
  const auto meanHeight = [&](Surface s, const cv::Rect& within) {
    double sum = 0.0;
    int n = 0;
    for (const cv::Point& p : pixelsOf(surfaces, s, within)) {
      sum += map.height_m.at<float>(p);
      ++n;
    }
    return n > 0 ? sum / n : std::numeric_limits<double>::quiet_NaN();
  };
  const cv::Rect box_rect = cv::boundingRect(pixelsOf(surfaces, Surface::kBox));
  // The top face is the upper part of the box's image (seen from above, the far side is higher).
  EXPECT_NEAR(meanHeight(Surface::kBox, {box_rect.x + 5, box_rect.y + 2, box_rect.width - 10, 6}),
              0.10, 0.004);
  EXPECT_NEAR(meanHeight(Surface::kTable, {0, 0, 640, 480}), 0.0, 0.002);
  EXPECT_NEAR(meanHeight(Surface::kFloor, {0, 0, 640, 480}), -0.75, 0.005);
  expectSyntheticVerdicts(map, surfaces);
}

TEST(HeightFilter, SyntheticBoxOnTableWithoutPose) {
  const SyntheticScene scene;
  cv::Mat surfaces;
  const RgbdFrame frame = scene.render(&surfaces, false);
  const HeightMap map = computeHeightMap(frame);
  ASSERT_TRUE(map.valid) << map.failure;
  // In the camera frame the support normal is world up, R_CW z_W = (0, -sin 45, -cos 45), and the
  // camera is 0.6 m above it.
  const Eigen::Vector3d up_C = scene.X_WC.linear().transpose() * Eigen::Vector3d::UnitZ();
  EXPECT_GT(map.support_plane_W.head<3>().dot(up_C), std::cos(0.5 * kPi / 180.0));
  EXPECT_NEAR(map.support_plane_W[3], 0.6, 0.002);
  expectSyntheticVerdicts(map, surfaces);
}

TEST(HeightFilter, TableAloneHasNothingHigher) {
  SyntheticScene scene;
  scene.with_box = false;
  cv::Mat surfaces;
  const HeightMap map = computeHeightMap(scene.render(&surfaces, false));
  ASSERT_TRUE(map.valid);
  // Every 40x40 tile of the image is rejected.
  for (int y = 0; y + 40 <= 480; y += 40) {
    for (int x = 0; x + 40 <= 640; x += 40) {
      EXPECT_FALSE(liesHigherThanSurroundings(map, boxPixels({x, y, 40, 40})))
          << "tile " << x << ", " << y;
    }
  }
}

TEST(HeightFilter, IsDeterministic) {
  const SyntheticScene scene;
  cv::Mat surfaces;
  const RgbdFrame frame = scene.render(&surfaces, false);
  const HeightMap a = computeHeightMap(frame);
  const HeightMap b = computeHeightMap(frame);
  EXPECT_EQ(a.support_plane_W, b.support_plane_W);
  EXPECT_EQ(cv::norm(a.height_m, b.height_m, cv::NORM_INF, a.height_m == a.height_m), 0.0);
}

// The plane alone (frameSupportPlane, used by the localizer) is the height map's plane, bit for
// bit, with and without a pose; a frame without depth gives the same failure, a broken one throws.
TEST(HeightFilter, SupportPlaneAloneIsTheHeightMapsPlane) {
  const SyntheticScene scene;
  cv::Mat surfaces;
  for (const bool pose_known : {true, false}) {
    const RgbdFrame frame = scene.render(&surfaces, pose_known);
    const HeightMap map = computeHeightMap(frame);
    const SupportPlaneFit plane = frameSupportPlane(frame);
    ASSERT_TRUE(plane.valid) << plane.failure;
    EXPECT_EQ(plane.plane_W, map.support_plane_W);
    EXPECT_EQ(plane.fraction, map.support_fraction);
  }
  RgbdFrame empty = scene.render(&surfaces, true);
  empty.depth_m.setTo(0.0f);
  const SupportPlaneFit none = frameSupportPlane(empty);
  EXPECT_FALSE(none.valid);
  EXPECT_TRUE(none.plane_W.isZero());
  EXPECT_EQ(none.failure, computeHeightMap(empty).failure);
  EXPECT_THROW(frameSupportPlane(RgbdFrame{}), Error);
}

TEST(HeightFilter, BadInputIsRefusedOrInvalid) {
  const SyntheticScene scene;
  cv::Mat surfaces;
  const RgbdFrame good = scene.render(&surfaces, true);

  EXPECT_THROW(computeHeightMap(RgbdFrame{}), Error);  // empty images
  RgbdFrame mismatched = good;
  mismatched.depth_m = cv::Mat(240, 320, CV_32FC1, cv::Scalar(1.0f));
  EXPECT_THROW(computeHeightMap(mismatched), Error);
  RgbdFrame wrong_type = good;
  wrong_type.depth_m.convertTo(wrong_type.depth_m, CV_64FC1);
  EXPECT_THROW(computeHeightMap(wrong_type), Error);

  for (const float fill : {0.0f, std::numeric_limits<float>::quiet_NaN(), -1.0f}) {
    RgbdFrame bad = good;
    bad.depth_m = cv::Mat(480, 640, CV_32FC1, cv::Scalar(fill));
    const HeightMap map = computeHeightMap(bad);
    EXPECT_FALSE(map.valid);
    EXPECT_NE(map.failure.find("sampled pixels have a depth"), std::string::npos) << map.failure;
    EXPECT_FALSE(liesHigherThanSurroundings(map, boxPixels({100, 100, 50, 50})));
  }

  RgbdFrame one;
  one.camera.width = one.camera.height = 1;
  one.camera.cx = one.camera.cy = 0.0;
  one.color = cv::Mat(1, 1, CV_8UC3, cv::Scalar(0, 0, 0));
  one.depth_m = cv::Mat(1, 1, CV_32FC1, cv::Scalar(1.0f));
  one.pose_known = false;
  const HeightMap tiny = computeHeightMap(one);
  EXPECT_FALSE(tiny.valid);
  EXPECT_FALSE(tiny.failure.empty());

  const HeightMap map = computeHeightMap(good);
  ASSERT_TRUE(map.valid);
  EXPECT_FALSE(liesHigherThanSurroundings(map, {}));
  EXPECT_THROW(liesHigherThanSurroundings(map, {cv::Point(640, 10)}), Error);
  EXPECT_THROW(liesHigherThanSurroundings(map, {cv::Point(-1, 10)}), Error);

  const auto message = [&](HeightFilterConfig config) -> std::string {
    try {
      computeHeightMap(good, config);
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  HeightFilterConfig c;
  c.bin_sizes_px = {};
  EXPECT_NE(message(c).find("bin_sizes_px"), std::string::npos);
  c = {};
  c.bin_sizes_px = {8, 0};
  EXPECT_NE(message(c).find("bin_sizes_px"), std::string::npos);
  c = {};
  c.plane_inlier_distance_m = 0.0;
  EXPECT_NE(message(c).find("plane_inlier_distance_m"), std::string::npos);
  c = {};
  c.max_depth_m = 0.05;
  EXPECT_NE(message(c).find("max_depth_m"), std::string::npos);
  c = {};
  c.min_height_m = 0.01;
  EXPECT_NE(message(c).find("min_height_m"), std::string::npos);
  c = {};
  c.min_plane_fraction = 0.0;
  EXPECT_NE(message(c).find("min_plane_fraction"), std::string::npos);
}

// ---- Real frames --------------------------------------------------------------------------------

std::filesystem::path realDir() { return std::filesystem::path(NUDGE_SHARED_DIR) / "real"; }

TEST(HeightFilter, RunsOnEveryRealFrame) {
  int frames = 0;
  for (const char* sample : {"ucn_demo", "pcl_milk_cartoon", "pcl_kinect_static"}) {
    for (const std::string& name : listFrames(realDir() / sample)) {
      const RgbdFrame frame = loadFrame(realDir() / sample, name);
      ASSERT_FALSE(frame.pose_known);
      const HeightMap map = computeHeightMap(frame);
      ASSERT_TRUE(map.valid) << sample << "/" << name << ": " << map.failure;
      // Each of these scenes has a table or floor filling a fifth of the image or more, seen
      // from above: the support's normal points up in the image (-y_C) and towards the camera.
      EXPECT_GT(map.support_fraction, 0.2) << sample << "/" << name;
      EXPECT_LT(map.support_plane_W[1], -0.3) << sample << "/" << name;
      EXPECT_LT(map.support_plane_W[2], 0.0) << sample << "/" << name;
      EXPECT_GT(map.support_plane_W[3], 0.25) << sample << "/" << name;  // camera > 25 cm above it
      // The cues' regions can all be judged.
      for (const ImageRegion& r : findColorRegions(frame.color))
        liesHigherThanSurroundings(map, r.pixels);
      ++frames;
    }
  }
  EXPECT_EQ(frames, 13);
}

using test::Annotation;

/// The central 60 % (in width and height) of an object's box: its pixels are on the object.
std::vector<cv::Point> objectCore(const cv::Rect& r) {
  const int dx = r.width / 5, dy = r.height / 5;
  return boxPixels({r.x + dx, r.y + dy, r.width - 2 * dx, r.height - 2 * dy});
}

/// Checks one frame: every object's core passes (is rejected if !core_higher), and at least one
/// region of the colour or saliency cue lying >= 70 % inside its box passes; every background patch
/// is rejected, as is every cue region lying >= 90 % inside a background patch.
void checkAnnotatedFrame(const char* sample, const char* name,
                         const std::vector<Annotation>& objects,
                         const std::vector<Annotation>& background) {
  const RgbdFrame frame = loadFrame(realDir() / sample, name);
  const HeightMap map = computeHeightMap(frame);
  ASSERT_TRUE(map.valid) << map.failure;
  std::vector<ImageRegion> regions = findColorRegions(frame.color);
  for (ImageRegion& r : findSalientRegions(frame.color)) regions.push_back(std::move(r));
  const auto fractionIn = [](const ImageRegion& r, const cv::Rect& box) {
    std::size_t n = 0;
    for (const cv::Point& p : r.pixels) n += box.contains(p) ? 1 : 0;
    return static_cast<double>(n) / static_cast<double>(r.area());
  };
  for (const Annotation& o : objects) {
    double score = 0.0;
    EXPECT_EQ(liesHigherThanSurroundings(map, objectCore(o.box), {}, &score), o.core_higher)
        << sample << "/" << name << " " << o.name << ": local height " << score;
    int kept = 0;
    for (const ImageRegion& r : regions) {
      if (fractionIn(r, o.box) >= 0.7 && liesHigherThanSurroundings(map, r.pixels)) ++kept;
    }
    EXPECT_GE(kept, 1) << sample << "/" << name << " " << o.name << ": no cue region on it is kept";
  }
  for (const Annotation& b : background) {
    double score = 0.0;
    EXPECT_FALSE(liesHigherThanSurroundings(map, boxPixels(b.box), {}, &score))
        << sample << "/" << name << " " << b.name << ": local height " << score;
    for (const ImageRegion& r : regions) {
      if (fractionIn(r, b.box) >= 0.9) {
        EXPECT_FALSE(liesHigherThanSurroundings(map, r.pixels))
            << sample << "/" << name << " " << b.name << ": a cue region at " << r.box.x << ", "
            << r.box.y;
      }
    }
  }
}

void checkAnnotatedFrame(const test::AnnotatedFrame& f) {
  checkAnnotatedFrame(f.sample, f.name, f.objects, f.background);
}

// The white bowl is concave: for its core §3.1.4's "higher than its surroundings" does not hold
// (local height -0.005 m) and only a region on its rim passes. The deeper teal bowl passes whole.
TEST(HeightFilter, KeepsObjectsAndRejectsTableOnUcnDemo0) { checkAnnotatedFrame(test::ucnDemo0()); }

TEST(HeightFilter, KeepsObjectsAndRejectsTableAndFloorOnUcnDemo5) {
  checkAnnotatedFrame(test::ucnDemo5());
}

TEST(HeightFilter, KeepsObjectsAndRejectsCarpetOnPclMilkCartoon) {
  checkAnnotatedFrame(test::pclMilkCartoon());
}

}  // namespace
}  // namespace nudge
