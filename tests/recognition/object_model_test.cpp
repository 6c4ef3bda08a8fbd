// Tests of the learned object store (recognition/object_model.hpp, thesis §3.5): the transforms
// between views from the tracked hypothesis's motion, a bit-exact round trip through the model
// directory, and a strict error naming the file for each kind of broken directory.

#include "nudge/recognition/object_model.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <regex>

#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"
#include "nudge/core/pose.hpp"

namespace nudge {
namespace {

namespace fs = std::filesystem;

/// A cloud of `n` random points on a 10 cm patch, random colours, pixels.
PointCloud randomCloud(int n, std::uint32_t seed) {
  std::mt19937 gen(seed);
  std::uniform_real_distribution<float> u(-0.05f, 0.05f);
  PointCloud c;
  for (int i = 0; i < n; ++i)
    c.push_back(Eigen::Vector3f(0.5f + u(gen), u(gen), 0.8f + u(gen)),
                Rgb8(static_cast<std::uint8_t>(gen() % 256), static_cast<std::uint8_t>(gen() % 256),
                     static_cast<std::uint8_t>(gen() % 256)),
                Eigen::Vector2i(static_cast<int>(gen() % 640), static_cast<int>(gen() % 480)));
  return c;
}

/// Two views of one rigid object: view 1 is view 0 moved by a push (X_10).
struct TwoViews {
  Eigen::Isometry3d X_10 = makePose({0.06, -0.03, 0.0}, 0, 0, 0.7);
  std::vector<SegmentationView> inputs;
  TwoViews() {
    SegmentationView a;
    a.confirmed_W = randomCloud(200, 1);
    a.hypothesis_id = 4;
    a.X_now_first = makePose({0.02, 0.0, 0.0}, 0, 0, 0.2);  // moved once before view 0
    a.X_WC = makePose({0.0, 0.0, 1.25}, -2.3, 0, -1.57);
    a.push = 1;
    SegmentationView b = a;
    b.confirmed_W = a.confirmed_W.transformed(X_10);
    b.X_now_first = X_10 * a.X_now_first;
    b.push = 2;
    inputs = {a, b};
  }
};

class ObjectModelFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ =
        fs::temp_directory_path() /
        ("nudge_object_model_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
         "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    writeObjectModel(dir_, buildObjectModel("two views", TwoViews().inputs));
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// model.json with `from` replaced by `to` (regex), written back.
  void editJson(const std::string& from, const std::string& to) {
    std::string s = readTextFile(dir_ / "model.json");
    const std::string t =
        std::regex_replace(s, std::regex(from), to, std::regex_constants::format_first_only);
    ASSERT_NE(s, t) << "pattern " << from << " not found";
    std::ofstream(dir_ / "model.json") << t;
  }
  /// The message of readObjectModel's error; fails the test if it does not throw.
  std::string readError() {
    try {
      readObjectModel(dir_);
    } catch (const Error& e) {
      return e.what();
    }
    ADD_FAILURE() << "readObjectModel did not throw";
    return "";
  }
  fs::path dir_;
};

TEST(ObjectModel, ViewTransformsMapEachViewOntoViewZero) {
  const TwoViews t;
  const ObjectModel m = buildObjectModel("m", t.inputs);
  ASSERT_EQ(m.views.size(), 2u);
  EXPECT_TRUE(m.views[0].X_MV.isApprox(Eigen::Isometry3d::Identity(), 1e-12));
  EXPECT_TRUE(m.views[1].X_MV.isApprox(t.X_10.inverse(), 1e-12));
  const PointCloud back = m.views[1].points_W.transformed(m.views[1].X_MV);
  for (std::size_t i = 0; i < back.size(); ++i)
    EXPECT_LT((back.points_W[i] - m.views[0].points_W.points_W[i]).norm(), 1e-6f);
  EXPECT_TRUE(m.views[1].transform_known);
}

TEST(ObjectModel, SmallViewsAreLeftOutAndAnotherHypothesisHasNoTransform) {
  TwoViews t;
  SegmentationView tiny = t.inputs[0];
  tiny.confirmed_W = randomCloud(10, 3);  // below min_points = 30
  SegmentationView other = t.inputs[1];
  other.hypothesis_id = 9;
  const ObjectModel m = buildObjectModel("m", {tiny, t.inputs[0], other});
  ASSERT_EQ(m.views.size(), 2u);
  EXPECT_EQ(m.views[0].points_W.size(), 200u);
  EXPECT_FALSE(m.views[1].transform_known);
  EXPECT_TRUE(m.views[1].X_MV.isApprox(Eigen::Isometry3d::Identity()));
  EXPECT_THROW(buildObjectModel("m", t.inputs, 2), Error);
}

TEST_F(ObjectModelFiles, RoundTripIsBitExact) {
  const ObjectModel a = buildObjectModel("two views", TwoViews().inputs);
  const ObjectModel b = readObjectModel(dir_);
  EXPECT_EQ(b.name, "two views");
  ASSERT_EQ(b.views.size(), a.views.size());
  for (std::size_t k = 0; k < a.views.size(); ++k) {
    EXPECT_EQ(b.views[k].points_W.points_W, a.views[k].points_W.points_W);
    EXPECT_EQ(b.views[k].points_W.colors, a.views[k].points_W.colors);
    EXPECT_EQ(b.views[k].points_W.pixels, a.views[k].points_W.pixels);
    EXPECT_TRUE(b.views[k].X_MV.isApprox(a.views[k].X_MV, 1e-15));
    EXPECT_TRUE(b.views[k].X_WC.isApprox(a.views[k].X_WC, 1e-15));
    EXPECT_EQ(b.views[k].push, a.views[k].push);
    EXPECT_EQ(b.views[k].hypothesis_id, 4);
    EXPECT_EQ(b.views[k].camera.fx, a.views[k].camera.fx);
  }
  EXPECT_TRUE(fs::is_regular_file(dir_ / "view_00.ply"));
  EXPECT_TRUE(fs::is_regular_file(dir_ / "view_01.ply"));
}

TEST_F(ObjectModelFiles, RewritingASmallerModelRemovesStaleViews) {
  ObjectModel one = buildObjectModel("one", TwoViews().inputs);
  one.views.resize(1);
  writeObjectModel(dir_, one);
  EXPECT_FALSE(fs::exists(dir_ / "view_01.ply"));
  EXPECT_EQ(readObjectModel(dir_).views.size(), 1u);
}

TEST_F(ObjectModelFiles, MissingDirectory) {
  fs::remove_all(dir_);
  EXPECT_NE(readError().find("model directory not found"), std::string::npos);
}

TEST_F(ObjectModelFiles, MissingModelJson) {
  fs::remove(dir_ / "model.json");
  EXPECT_NE(readError().find("model.json: file not found"), std::string::npos);
}

TEST_F(ObjectModelFiles, TruncatedModelJson) {
  const std::string s = readTextFile(dir_ / "model.json");
  std::ofstream(dir_ / "model.json") << s.substr(0, s.size() / 2);
  EXPECT_NE(readError().find("model.json: invalid JSON"), std::string::npos);
}

TEST_F(ObjectModelFiles, GarbageJson) {
  std::ofstream(dir_ / "model.json") << "ply\nthis is not json {";
  EXPECT_NE(readError().find("invalid JSON"), std::string::npos);
}

TEST_F(ObjectModelFiles, WrongFormat) {
  editJson("\"nudge object model\"", "\"something else\"");
  EXPECT_NE(readError().find("field 'format'"), std::string::npos);
}

TEST_F(ObjectModelFiles, ViewCountDisagrees) {
  editJson("\"num_views\": 2", "\"num_views\": 3");
  EXPECT_NE(readError().find("num_views = 3 but 'views' holds 2"), std::string::npos);
}

TEST_F(ObjectModelFiles, ZeroViews) {
  editJson("\"num_views\": 2", "\"num_views\": 0");
  EXPECT_NE(readError().find("num_views = 0 must be in [1, "), std::string::npos);
}

TEST_F(ObjectModelFiles, PointCountDisagrees) {
  editJson("\"num_points\": 200", "\"num_points\": 201");
  EXPECT_NE(readError().find("num_points = 201 but"), std::string::npos);
}

TEST_F(ObjectModelFiles, NanInTransform) {
  // nlohmann writes NaN as null; a reader must not take it for a number.
  editJson("\"X_MV\": \\[\\s*1\\.0", "\"X_MV\": [null");
  EXPECT_NE(readError().find("X_MV[0] must be a number"), std::string::npos);
}

TEST_F(ObjectModelFiles, NonRigidTransform) {
  editJson("\"X_MV\": \\[\\s*1\\.0", "\"X_MV\": [2.0");
  EXPECT_NE(readError().find("X_MV: rotation block is not a proper rotation"), std::string::npos);
}

TEST_F(ObjectModelFiles, ShortTransform) {
  editJson("\"X_WC\": \\[\\s*[-0-9.e]+,", "\"X_WC\": [");
  EXPECT_NE(readError().find("field 'X_WC' must be an array of 16 numbers"), std::string::npos);
}

TEST_F(ObjectModelFiles, MissingPly) {
  fs::remove(dir_ / "view_01.ply");
  const std::string e = readError();
  EXPECT_NE(e.find("views[1]: view file"), std::string::npos) << e;
  EXPECT_NE(e.find("not found"), std::string::npos) << e;
}

TEST_F(ObjectModelFiles, TruncatedPly) {
  const fs::path ply = dir_ / "view_00.ply";
  fs::resize_file(ply, fs::file_size(ply) - 100);
  EXPECT_NE(readError().find("view_00.ply"), std::string::npos);
}

TEST_F(ObjectModelFiles, NanInPly) {
  // An ASCII PLY with a NaN coordinate.
  std::ofstream(dir_ / "view_00.ply") << "ply\nformat ascii 1.0\nelement vertex 1\n"
                                         "property float x\nproperty float y\nproperty float z\n"
                                         "end_header\nnan 0 0\n";
  EXPECT_NE(readError().find("view_00.ply"), std::string::npos);
}

TEST_F(ObjectModelFiles, ViewFileOutsideTheModel) {
  editJson("\"view_00.ply\"", "\"../view_00.ply\"");
  EXPECT_NE(readError().find("must be a plain file name"), std::string::npos);
}

TEST_F(ObjectModelFiles, BadCamera) {
  editJson("\"fx\": [0-9.]+", "\"fx\": -1.0");
  EXPECT_NE(readError().find("views[0].camera: focal lengths"), std::string::npos);
}

TEST_F(ObjectModelFiles, MissingField) {
  editJson(",\\s*\"transform_known\": true", "");
  EXPECT_NE(readError().find("field 'transform_known' must be true or false"), std::string::npos);
}

TEST(ObjectModel, WritingAnInvalidModelThrows) {
  ObjectModel m = buildObjectModel("m", TwoViews().inputs);
  m.views[0].points_W.points_W[3].x() = std::numeric_limits<float>::quiet_NaN();
  EXPECT_NE(m.validate().find("view 0: point 3 is not finite"), std::string::npos);
  EXPECT_THROW(writeObjectModel(fs::temp_directory_path() / "nudge_object_model_invalid", m),
               Error);
  m = buildObjectModel("m", TwoViews().inputs);
  m.views[1].X_MV.matrix()(0, 0) = 3.0;
  EXPECT_NE(m.validate().find("view 1: X_MV is not a rigid"), std::string::npos);
}

}  // namespace
}  // namespace nudge
