// Fuzzes the triangle-mesh readers of core/triangle_mesh (readObj, readBinaryStl; nudge has no
// mesh PLY reader) with the whole input as the file, given to both readers.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "fuzz_support.hpp"
#include "nudge/core/triangle_mesh.hpp"

namespace nudge::fuzz {
namespace fs = std::filesystem;

namespace {
fs::path g_obj, g_stl;

TriangleMesh tetrahedron() {
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {0.1, 0, 0}, {0, 0.1, 0}, {0, 0, 0.1}};
  m.faces = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  return m;
}

// A mesh that came out of a reader must be usable: every face index in range.
void checkMesh(const char* what, const TriangleMesh& mesh) {
  for (const auto& f : mesh.faces) {
    for (int k = 0; k < 3; ++k) {
      if (f[k] < 0 || static_cast<std::size_t>(f[k]) >= mesh.vertices.size()) {
        finding(what, "returned a face index out of range");
      }
    }
  }
  for (const auto& p : mesh.vertices) {
    if (!p.allFinite()) finding(what, "returned a non-finite vertex");
  }
}
}  // namespace

void setUp() {
  const fs::path dir = freshDir("mesh");
  g_obj = dir / "mesh.obj";
  g_stl = dir / "mesh.stl";
}

std::vector<Seed> seeds() {
  const fs::path dir = freshDir("seed");
  writeObj(dir / "t.obj", tetrahedron());
  writeBinaryStl(dir / "t.stl", tetrahedron());
  return {{"tetrahedron.obj", readFile(dir / "t.obj")},
          {"tetrahedron.stl", readFile(dir / "t.stl")},
          {"forms.obj",
           "# all face forms\nmtllib a.mtl\no box\nv 0 0 0\nv 1 0 0 1\nv 1 1 0 0.5 0.5 0.5\n"
           "v 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\ng top\ns off\nusemtl m\n"
           "f 1/1/1 2/2/1 3/3/1 4/1/1\nf -4//-1 -3//-1 -2//-1\nf 1/1 3/3 4/2\r\nf 1 2 3 # c\n"}};
}

}  // namespace nudge::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace nudge::fuzz;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  writeFile(g_obj, bytes);
  writeFile(g_stl, bytes);
  expectLoadOrError("readObj", [&] { checkMesh("readObj", nudge::readObj(g_obj)); });
  expectLoadOrError("readBinaryStl", [&] { checkMesh("readBinaryStl", nudge::readBinaryStl(g_stl)); });
  return 0;
}
