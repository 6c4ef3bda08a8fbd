// Tests of the initial object hypotheses (thesis §3.1): on simulated heaps of YCB objects nearly
// every visible object gets a hypothesis lying on it and none lies mostly on the table; on real
// frames each hand-annotated object gets one and none lies on the annotated table or floor
// patches; the representation (§3.1.5) is consistent; results are reproducible; bad input is
// refused or gives an empty result that says why.

#include "nudge/hypotheses/hypothesis_generator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "nudge/core/check.hpp"
#include "nudge/core/frame_io.hpp"
#include "nudge/core/rng.hpp"
#include "nudge/eval/hypotheses_eval.hpp"
#include "nudge/sim/world.hpp"
#include "support/real_annotations.hpp"
#include "support/shared_paths.hpp"

namespace nudge {
namespace {

using Cue = ObjectHypothesis::Cue;

/// The §3.1.5 representation holds together: ids in order, points with pixels inside the image,
/// summary numbers matching the points, object-like extents.
void expectConsistent(const HypothesisResult& result, const RgbdFrame& frame) {
  const HypothesisConfig config;
  for (std::size_t k = 0; k < result.hypotheses.size(); ++k) {
    const ObjectHypothesis& h = result.hypotheses[k];
    EXPECT_EQ(h.id, static_cast<int>(k));
    ASSERT_EQ(h.points.validate(), "");
    ASSERT_GE(static_cast<int>(h.points.size()), config.min_points);
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    double max_r = 0.0;
    for (std::size_t i = 0; i < h.points.size(); ++i) {
      const Eigen::Vector2i& px = h.points.pixels[i];
      ASSERT_TRUE(px.x() >= 0 && px.y() >= 0 && px.x() < frame.color.cols &&
                  px.y() < frame.color.rows);
      mean += h.points.points_W[i].cast<double>();
    }
    mean /= static_cast<double>(h.points.size());
    for (const Eigen::Vector3f& p : h.points.points_W)
      max_r = std::max(max_r, (p.cast<double>() - mean).norm());
    EXPECT_LT((mean - h.centroid_W).norm(), 1e-6);
    EXPECT_NEAR(h.max_radius_m, max_r, 1e-6);
    // The AABB may exceed the robust 2-98 % extent by outliers, but not by much for a connected
    // object-sized hypothesis.
    EXPECT_LT(h.extent_m.maxCoeff(), 0.6)
        << "hypothesis " << h.id << " (" << toString(h.cue) << ")";
  }
}

// ---- Simulated heaps
// ------------------------------------------------------------------------------

TEST(HypothesisGenerator, FindsNearlyEveryObjectOfSimulatedHeaps) {
  for (const std::uint64_t seed : {2u, 5u}) {
    sim::SceneConfig scene;
    scene.seed = seed;
    scene.objects_dir = test::ycbDir();
    const auto world = sim::World::create(scene);
    const RgbdFrame frame = world->captureFrame();
    const HypothesisResult result = generateHypotheses(frame);
    ASSERT_FALSE(result.hypotheses.empty()) << result.message;
    EXPECT_LE(result.hypotheses.size(), 60u);
    expectConsistent(result, frame);
    const eval::FrameRecall recall =
        eval::objectRecall(result.hypotheses, world->renderInstances());
    EXPECT_GE(recall.recall, 0.8) << "seed " << seed << ": " << recall.objects_found << " of "
                                  << recall.objects_visible;
    EXPECT_GE(recall.objects_visible, 4) << "seed " << seed;
    // The table and the room (instance 0) never become hypotheses.
    for (std::size_t k = 0; k < result.hypotheses.size(); ++k) {
      EXPECT_LT(recall.background_fraction[k], 0.5)
          << "seed " << seed << ": hypothesis " << k << " (" << toString(result.hypotheses[k].cue)
          << ") lies mostly on the table";
    }
    EXPECT_EQ(world->warningCount(), 0);
  }
}

// ---- Real frames --------------------------------------------------------------------------------

using Box = test::Annotation;

double fractionIn(const ObjectHypothesis& h, const cv::Rect& box) {
  std::size_t n = 0;
  for (const Eigen::Vector2i& px : h.points.pixels) n += box.contains({px.x(), px.y()}) ? 1 : 0;
  return static_cast<double>(n) / static_cast<double>(h.points.size());
}

/// Every annotated object has a hypothesis lying >= 80 % inside its box; no hypothesis lies more
/// than half inside a table/floor patch.
void checkRealFrame(const char* sample, const char* name, const std::vector<Box>& objects,
                    const std::vector<Box>& background) {
  const RgbdFrame frame = loadFrame(test::realDir() / sample, name);
  const HypothesisResult result = generateHypotheses(frame);
  ASSERT_FALSE(result.hypotheses.empty()) << result.message;
  EXPECT_LE(result.hypotheses.size(), 60u);
  expectConsistent(result, frame);
  for (const Box& o : objects) {
    int on = 0;
    for (const ObjectHypothesis& h : result.hypotheses) on += fractionIn(h, o.box) >= 0.8 ? 1 : 0;
    EXPECT_GE(on, 1) << sample << "/" << name << ": no hypothesis on the " << o.name;
  }
  for (const Box& b : background) {
    for (const ObjectHypothesis& h : result.hypotheses) {
      EXPECT_LT(fractionIn(h, b.box), 0.5) << sample << "/" << name << ": hypothesis " << h.id
                                           << " (" << toString(h.cue) << ") on the " << b.name;
    }
  }
}

// Every annotated object gets a hypothesis, even the concave white bowl (on its rim), and no
// hypothesis lies mostly on the table, floor or carpet.
TEST(HypothesisGenerator, FindsTheAnnotatedObjectsOfUcnDemo0) {
  const test::AnnotatedFrame f = test::ucnDemo0();
  checkRealFrame(f.sample, f.name, f.objects, f.background);
}

TEST(HypothesisGenerator, FindsTheAnnotatedObjectsOfPclMilkCartoon) {
  const test::AnnotatedFrame f = test::pclMilkCartoon();
  checkRealFrame(f.sample, f.name, f.objects, f.background);
}

TEST(HypothesisGenerator, IsReproducibleWhateverTheThreadCount) {
  const RgbdFrame frame = loadFrame(test::realDir() / "ucn_demo", "000003");
  HypothesisConfig serial;
  serial.num_threads = 1;
  HypothesisConfig parallel;
  parallel.num_threads = 2;
  const HypothesisResult a = generateHypotheses(frame, serial);
  const HypothesisResult b = generateHypotheses(frame, parallel);
  ASSERT_EQ(a.hypotheses.size(), b.hypotheses.size());
  for (std::size_t k = 0; k < a.hypotheses.size(); ++k) {
    EXPECT_EQ(a.hypotheses[k].cue, b.hypotheses[k].cue);
    EXPECT_EQ(a.hypotheses[k].points.pixels, b.hypotheses[k].points.pixels);
  }
}

// ---- Bad input ----------------------------------------------------------------------------------

/// A 640x480 frame of a bare textured plane seen from 45 deg above (1 mm depth noise): nothing on
/// it is pushable.
RgbdFrame barePlane() {
  RgbdFrame f;
  f.camera = CameraModel{};
  f.color = cv::Mat(480, 640, CV_8UC3);
  f.depth_m = cv::Mat(480, 640, CV_32FC1);
  Rng rng(3);
  for (int v = 0; v < 480; ++v) {
    for (int u = 0; u < 640; ++u) {
      // Plane through (0, 0, 0.8) in C with normal (0, -1, -1)/sqrt(2): z = 0.8 / (1 + r_y).
      const double r_y = (v - f.camera.cy) / f.camera.fy;
      f.depth_m.at<float>(v, u) = static_cast<float>(0.8 / (1.0 + r_y) + rng.normal(0.0, 0.001));
      const auto g = static_cast<unsigned char>(((u / 40 + v / 40) % 2) ? 90 : 170);  // checkers
      f.color.at<cv::Vec3b>(v, u) = {g, static_cast<unsigned char>(g / 2 + 40), 60};
    }
  }
  f.pose_known = false;
  return f;
}

TEST(HypothesisGenerator, MalformedFramesThrowWithAClearMessage) {
  RgbdFrame f = barePlane();
  f.depth_m = cv::Mat(240, 320, CV_32FC1, cv::Scalar(1.0f));  // sizes differ
  try {
    generateHypotheses(f);
    FAIL() << "no error for mismatched sizes";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("differ in size"), std::string::npos) << e.what();
  }
  RgbdFrame tiny;
  tiny.camera.width = tiny.camera.height = 1;
  tiny.camera.cx = tiny.camera.cy = 0.0;
  tiny.color = cv::Mat(1, 1, CV_8UC3, cv::Scalar(1, 2, 3));
  tiny.depth_m = cv::Mat(1, 1, CV_32FC1, cv::Scalar(0.8f));
  try {
    generateHypotheses(tiny);
    FAIL() << "no error for a 1x1 frame";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("1x1"), std::string::npos) << e.what();
  }
  RgbdFrame empty;
  EXPECT_THROW(generateHypotheses(empty), Error);
  HypothesisConfig bad;
  bad.max_hypotheses = 0;
  try {
    generateHypotheses(barePlane(), bad);
    FAIL() << "no error for max_hypotheses = 0";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("max_hypotheses"), std::string::npos) << e.what();
  }
}

TEST(HypothesisGenerator, FramesWithoutUsableDepthGiveAnEmptyResultThatSaysWhy) {
  RgbdFrame f = barePlane();
  f.depth_m.setTo(0.0f);
  HypothesisResult r = generateHypotheses(f);
  EXPECT_TRUE(r.hypotheses.empty());
  EXPECT_NE(r.message.find("no valid depth"), std::string::npos) << r.message;
  f.depth_m.setTo(std::numeric_limits<float>::quiet_NaN());
  r = generateHypotheses(f);
  EXPECT_TRUE(r.hypotheses.empty());
  EXPECT_NE(r.message.find("no valid depth"), std::string::npos) << r.message;
}

TEST(HypothesisGenerator, ABarePlaneHasNothingPushable) {
  RgbdFrame f = barePlane();
  // A few NaN and infinite depths must count as invalid, not break anything.
  f.depth_m.at<float>(10, 10) = std::numeric_limits<float>::quiet_NaN();
  f.depth_m.at<float>(20, 20) = std::numeric_limits<float>::infinity();
  const HypothesisResult r = generateHypotheses(f);
  EXPECT_TRUE(r.hypotheses.empty()) << r.hypotheses.size() << " hypotheses";
  EXPECT_NE(r.message.find("nothing pushable"), std::string::npos) << r.message;
}

TEST(HypothesisGenerator, CueNames) {
  EXPECT_STREQ(toString(Cue::kColorRegion), "color_region");
  EXPECT_STREQ(toString(Cue::kPlane), "plane");
  EXPECT_STREQ(toString(Cue::kSphere), "sphere");
  EXPECT_STREQ(toString(Cue::kCylinder), "cylinder");
  EXPECT_STREQ(toString(Cue::kSalient), "salient");
}

}  // namespace
}  // namespace nudge
