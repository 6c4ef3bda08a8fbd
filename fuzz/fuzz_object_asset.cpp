// Fuzzes the object-set loader (sim/object_set: loadObjectAsset) over one object folder in the
// format of ../shared/assets/ycb/README.md: object.json, visual.obj, texture.png,
// collision_00.stl; then reads visual.obj as the evaluation does (core/triangle_mesh readObj).
// Only the object_set sources are linked, not the MuJoCo simulator (see fuzz/CMakeLists.txt).
//
// Input: one selector byte, then the payload. Selector bits:
//   0-1  which file the payload replaces: 0 object.json, 1 visual.obj, 2 texture.png,
//        3 collision_00.stl
//   2    also delete the next file (which + 1 mod 4), to exercise missing files
// The other files are those of a valid object.

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "fuzz_support.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/core/triangle_mesh.hpp"
#include "nudge/sim/object_set.hpp"

namespace nudge::fuzz {
namespace fs = std::filesystem;

namespace {

enum Part { kJson, kVisual, kTexture, kCollision, kNumParts };
constexpr std::array<const char*, kNumParts> kNames = {"object.json", "visual.obj", "texture.png",
                                                       "collision_00.stl"};
std::array<std::string, kNumParts> g_default;

}  // namespace

void setUp() {
  const fs::path dir = freshDir("default");
  TriangleMesh tet;
  tet.vertices = {{-0.05, -0.05, 0}, {0.05, -0.05, 0}, {0, 0.05, 0}, {0, 0, 0.1}};
  tet.faces = {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {2, 0, 3}};
  writeObj(dir / kNames[kVisual], tet);
  writeBinaryStl(dir / kNames[kCollision], tet);
  std::vector<uchar> png;
  cv::imencode(".png", cv::Mat(2, 2, CV_8UC3, cv::Scalar(20, 90, 200)), png);
  g_default[kVisual] = readFile(dir / kNames[kVisual]);
  g_default[kCollision] = readFile(dir / kNames[kCollision]);
  g_default[kTexture] = std::string(png.begin(), png.end());
  const Json j = {{"id", "fuzz_tetra"},
                  {"name", "fuzz tetrahedron"},
                  {"mass_kg", 0.2},
                  {"bbox_min", {-0.05, -0.05, 0.0}},
                  {"bbox_max", {0.05, 0.05, 0.1}},
                  {"visual", "visual.obj"},
                  {"texture", "texture.png"},
                  {"collision", {"collision_00.stl"}},
                  {"source", "nudge fuzz seed"},
                  {"license", "CC0-1.0"}};
  g_default[kJson] = j.dump(2);
}

std::vector<Seed> seeds() {
  setUp();
  std::vector<Seed> out;
  for (int p = 0; p < kNumParts; ++p) {
    out.emplace_back(std::string("part-") + kNames[p],
                     std::string(1, static_cast<char>(p)) + g_default[p]);
  }
  out.emplace_back("object.json-visual-missing", std::string(1, '\x04') + g_default[kJson]);
  return out;
}

}  // namespace nudge::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace nudge::fuzz;
  namespace fs = std::filesystem;
  if (size < 1) return 0;
  const int which = data[0] & 3;
  const bool delete_next = (data[0] & 4u) != 0;
  const std::string_view payload(reinterpret_cast<const char*>(data) + 1, size - 1);
  const fs::path dir = freshDir("object");
  for (int p = 0; p < kNumParts; ++p) {
    if (delete_next && p == (which + 1) % kNumParts) continue;
    writeFile(dir / kNames[p], p == which ? payload : g_default[p]);
  }
  expectLoadOrError("loadObjectAsset", [&] {
    const nudge::sim::ObjectAsset a = nudge::sim::loadObjectAsset(dir);
    expectLoadOrError("readObj(visual)", [&] { (void)nudge::readObj(a.visual); });
    for (const fs::path& c : a.collision) {
      expectLoadOrError("readBinaryStl(collision)", [&] { (void)nudge::readBinaryStl(c); });
    }
  });
  return 0;
}
