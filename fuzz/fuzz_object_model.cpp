// Fuzzes the learned-object reader (recognition/object_model: readObjectModel) over a model
// directory: model.json and the view PLYs it names (geometry/point_cloud_io).
//
// Input: one selector byte, then the payload. Selector bits:
//   0-1  which file the payload replaces: 0 model.json, 1 view_00.ply, 2 view_01.ply
//        (3 = model.json as well)
//   2    also delete view_01.ply (or, when it is the fuzzed file, view_00.ply)
// The other files are those of a valid two-view model.

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "fuzz_support.hpp"
#include "nudge/recognition/object_model.hpp"

namespace nudge::fuzz {
namespace fs = std::filesystem;

namespace {

enum Part { kJson, kView0, kView1, kNumParts };
constexpr std::array<const char*, kNumParts> kNames = {"model.json", "view_00.ply", "view_01.ply"};
std::array<std::string, kNumParts> g_default;

}  // namespace

void setUp() {
  ObjectModel model;
  model.name = "fuzz seed";
  for (int k = 0; k < 2; ++k) {
    ObjectView v;
    for (int i = 0; i < 3 + k; ++i) {
      v.points_W.push_back(Eigen::Vector3f(0.01f * static_cast<float>(i), 0.02f, 0.5f),
                           Rgb8(static_cast<unsigned char>(50 * i), 10, 200));
    }
    v.camera.width = 8;
    v.camera.height = 6;
    v.camera.fx = v.camera.fy = 10.0;
    v.camera.cx = 3.5;
    v.camera.cy = 2.5;
    v.X_MV.translation() << 0.01 * k, 0.0, 0.0;
    v.push = k + 1;
    v.hypothesis_id = 3;
    model.views.push_back(std::move(v));
  }
  const fs::path dir = freshDir("default");
  writeObjectModel(dir, model);
  for (int p = 0; p < kNumParts; ++p) g_default[p] = readFile(dir / kNames[p]);
}

std::vector<Seed> seeds() {
  setUp();
  std::vector<Seed> out;
  for (int p = 0; p < kNumParts; ++p) {
    out.emplace_back(std::string("part-") + kNames[p],
                     std::string(1, static_cast<char>(p)) + g_default[p]);
  }
  return out;
}

}  // namespace nudge::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace nudge::fuzz;
  namespace fs = std::filesystem;
  if (size < 1) return 0;
  const int which = (data[0] & 3) == 3 ? kJson : data[0] & 3;
  const int deleted = (data[0] & 4u) == 0 ? -1 : which == kView1 ? kView0 : kView1;
  const std::string_view payload(reinterpret_cast<const char*>(data) + 1, size - 1);
  const fs::path dir = freshDir("model");
  for (int p = 0; p < kNumParts; ++p) {
    if (p == deleted) continue;
    writeFile(dir / kNames[p], p == which ? payload : g_default[p]);
  }
  expectLoadOrError("readObjectModel", [&] {
    const nudge::ObjectModel m = nudge::readObjectModel(dir);
    if (const std::string e = m.validate(); !e.empty()) {
      finding("readObjectModel", "returned a model that fails ObjectModel::validate(): " + e);
    }
  });
  return 0;
}
