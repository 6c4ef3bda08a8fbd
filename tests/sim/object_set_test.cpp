// Object set loader: the shared YCB set loads; each kind of broken folder gives one error that
// names the file and field.

#include "nudge/sim/object_set.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <functional>

#include "nudge/core/check.hpp"
#include "nudge/core/json_io.hpp"
#include "support/shared_paths.hpp"

namespace nudge::sim {
namespace {
namespace fs = std::filesystem;

TEST(ObjectSet, LoadsTheSharedYcbSet) {
  const auto set = loadObjectSet(test::ycbDir());
  ASSERT_EQ(set.size(), 20u);
  EXPECT_EQ(set.front().id, "002_master_chef_can");
  for (const ObjectAsset& a : set) {
    EXPECT_GT(a.mass_kg, 0);
    EXPECT_FALSE(a.collision.empty());
    // The scans rest on z = 0 within a few millimetres (README: lowest point near z = 0).
    EXPECT_GE(a.bbox_min.z(), -0.004) << a.id;
    EXPECT_LE(a.bbox_min.z(), 0.001) << a.id;
  }
}

class BrokenObject : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("nudge-broken-object-" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    fs::copy(test::ycbDir() / "009_gelatin_box", dir_ / "009_gelatin_box", fs::copy_options::recursive);
    obj_ = dir_ / "009_gelatin_box";
  }
  void TearDown() override { fs::remove_all(dir_); }
  void expectError(const std::string& needle) {
    try {
      loadObjectSet(dir_);
      FAIL() << "expected an error mentioning " << needle;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  }
  void editJson(const std::function<void(Json&)>& edit) {
    Json j = readJsonFile(obj_ / "object.json");
    edit(j);
    std::ofstream(obj_ / "object.json") << j.dump();
  }
  fs::path dir_, obj_;
};

TEST_F(BrokenObject, MissingFolderOrEmptySet) {
  EXPECT_THROW(loadObjectSet(dir_ / "nothing"), Error);
  fs::remove_all(obj_);
  expectError("no object folders");
}

TEST_F(BrokenObject, MissingField) {
  editJson([](Json& j) { j.erase("mass_kg"); });
  expectError("'mass_kg'");
}

TEST_F(BrokenObject, WrongFieldType) {
  editJson([](Json& j) { j["bbox_min"] = "low"; });
  expectError("'bbox_min'");
}

TEST_F(BrokenObject, AbsurdMass) {
  editJson([](Json& j) { j["mass_kg"] = -1; });
  expectError("'mass_kg'");
}

TEST_F(BrokenObject, MalformedJson) {
  std::ofstream(obj_ / "object.json") << "{\"id\": ";
  expectError("object.json");
}

TEST_F(BrokenObject, MissingMesh) {
  fs::remove(obj_ / "visual.obj");
  expectError("visual.obj");
}

TEST_F(BrokenObject, UnreadableMesh) {
  std::ofstream(obj_ / "visual.obj") << "garbage\n";
  expectError("visual.obj");
}

TEST_F(BrokenObject, JpegTexture) {
  std::ofstream(obj_ / "texture.png", std::ios::binary) << "\xFF\xD8\xFF\xE0" << std::string(100, 'x');
  expectError("not a PNG");
}

TEST_F(BrokenObject, TruncatedStl) {
  fs::resize_file(obj_ / "collision_00.stl", 200);
  expectError("collision_00.stl");
}

TEST_F(BrokenObject, PathEscapingTheFolder) {
  editJson([](Json& j) { j["visual"] = "../../etc/passwd"; });
  expectError("'visual'");
}

}  // namespace
}  // namespace nudge::sim
