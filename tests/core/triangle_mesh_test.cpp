// TriangleMesh I/O and geometry: closed-form volumes, exact round trips through OBJ, STL and PLY,
// and every reader failing with a nudge::Error (naming the file) on broken input.

#include "nudge/core/triangle_mesh.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>

#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"
#include "support/shared_paths.hpp"

namespace nudge {
namespace {

namespace fs = std::filesystem;

/// A fresh temporary folder per test, removed afterwards.
class TriangleMeshTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("nudge_mesh_test_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path file(const std::string& name) const { return dir_ / name; }
  fs::path writeText(const std::string& name, const std::string& text) const {
    std::ofstream(file(name), std::ios::binary) << text;
    return file(name);
  }
  fs::path dir_;
};

/// The axis-aligned box [0, sx] × [0, sy] × [0, sz], 8 vertices, 12 outward triangles.
TriangleMesh box(double sx = 1, double sy = 1, double sz = 1) {
  TriangleMesh m;
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back(sx * (i & 1), sy * ((i >> 1) & 1), sz * ((i >> 2) & 1));
  // Quads (CCW from outside) split into two triangles each.
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.faces.emplace_back(q[0], q[1], q[2]);
    m.faces.emplace_back(q[0], q[2], q[3]);
  }
  return m;
}

/// Expects `fn` to throw a nudge::Error whose message contains every part of `parts`.
template <typename Fn>
void expectError(Fn&& fn, std::initializer_list<std::string> parts) {
  try {
    fn();
    ADD_FAILURE() << "no nudge::Error thrown";
  } catch (const Error& e) {
    for (const auto& p : parts)
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos)
          << e.what() << " lacks '" << p << "'";
  } catch (const std::exception& e) {
    ADD_FAILURE() << "wrong exception type: " << e.what();
  }
}

std::string readAll(const fs::path& f) {
  std::ifstream in(f, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

std::uint32_t u32At(const std::string& s, std::size_t pos) {
  std::uint32_t v;
  std::memcpy(&v, s.data() + pos, 4);  // the test host is little-endian (x86-64, arm64)
  return v;
}
float f32At(const std::string& s, std::size_t pos) {
  float v;
  std::memcpy(&v, s.data() + pos, 4);
  return v;
}

// ---------------------------------------------------------------------------------------------
// Geometry

TEST(TriangleMesh, UnitCubeHasVolumeOneAndIsClosed) {
  const TriangleMesh cube = box();
  EXPECT_NEAR(signedVolume(cube), 1.0, 1e-15);
  EXPECT_TRUE(isClosed(cube));
  EXPECT_NEAR(signedVolume(box(0.2, 0.3, 0.5)), 0.03, 1e-15);
}

TEST(TriangleMesh, FlippedWindingNegatesVolume) {
  TriangleMesh cube = box();
  for (auto& f : cube.faces) std::swap(f[1], f[2]);
  EXPECT_NEAR(signedVolume(cube), -1.0, 1e-15);
  EXPECT_TRUE(isClosed(cube));  // closedness ignores orientation
}

TEST(TriangleMesh, VolumeIsInvariantUnderRigidMotionFarFromOrigin) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  X.translation() = Eigen::Vector3d(1e4, -2e4, 3e4);
  const TriangleMesh moved = transformed(box(0.1, 0.2, 0.3), X);
  EXPECT_NEAR(signedVolume(moved), 0.006, 1e-12);
  EXPECT_TRUE(moved.vertices[7].isApprox(X * Eigen::Vector3d(0.1, 0.2, 0.3), 1e-15));
}

TEST(TriangleMesh, TransformedRotatesNormalsAndKeepsAttributes) {
  TriangleMesh m = box();
  m.normals.assign(8, Eigen::Vector3d::UnitX());
  m.uvs.assign(8, Eigen::Vector2d(0.25, 0.75));
  m.colors.assign(8, Eigen::Matrix<unsigned char, 3, 1>(1, 2, 3));
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  X.translation() = Eigen::Vector3d(5, 0, 0);
  const TriangleMesh t = transformed(m, X);
  EXPECT_TRUE(t.normals[3].isApprox(Eigen::Vector3d::UnitY(), 1e-15));  // translation not applied
  EXPECT_TRUE(t.vertices[1].isApprox(Eigen::Vector3d(5, 1, 0), 1e-15));
  EXPECT_EQ(t.uvs, m.uvs);
  EXPECT_EQ(t.colors, m.colors);
  EXPECT_EQ(t.faces, m.faces);
}

TEST(TriangleMesh, OpenOrNonManifoldMeshesAreNotClosed) {
  TriangleMesh open = box();
  open.faces.pop_back();
  EXPECT_FALSE(isClosed(open));
  TriangleMesh fin = box();  // a third face on the edge 0-1
  fin.vertices.emplace_back(0.5, -1, 0);
  fin.faces.emplace_back(0, 1, 8);
  EXPECT_FALSE(isClosed(fin));
  EXPECT_FALSE(isClosed(TriangleMesh{}));
  TriangleMesh two = box();  // two disjoint closed shells are closed
  const TriangleMesh other = transformed(box(), Eigen::Isometry3d(Eigen::Translation3d(3, 0, 0)));
  for (const auto& f : other.faces) two.faces.push_back(f + Eigen::Vector3i::Constant(8));
  two.vertices.insert(two.vertices.end(), other.vertices.begin(), other.vertices.end());
  EXPECT_TRUE(isClosed(two));
  EXPECT_NEAR(signedVolume(two), 2.0, 1e-14);
}

TEST(TriangleMesh, QueriesRejectOutOfRangeIndices) {
  TriangleMesh bad = box();
  bad.faces[3][1] = 8;
  expectError([&] { signedVolume(bad); }, {"face 3", "vertex 8"});
  expectError([&] { isClosed(bad); }, {"face 3"});
}

// ---------------------------------------------------------------------------------------------
// OBJ

TEST_F(TriangleMeshTest, ObjRoundTripIsExact) {
  TriangleMesh m = transformed(box(0.1, 0.2, 0.3),
                               Eigen::Isometry3d(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())));
  m.vertices[0] = Eigen::Vector3d(-0.0, 1e-300, 123456.789012345678);  // sign of zero, extremes
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    m.uvs.emplace_back(i / 8.0, 1.0 / 3.0);
    m.normals.push_back(m.vertices[i].normalized());
  }
  writeObj(file("m.obj"), m);
  const TriangleMesh r = readObj(file("m.obj"));
  ASSERT_EQ(r.vertices.size(), m.vertices.size());
  for (std::size_t i = 0; i < m.vertices.size(); ++i) EXPECT_EQ(r.vertices[i], m.vertices[i]) << i;
  EXPECT_EQ(r.faces, m.faces);
  EXPECT_TRUE(r.uvs.empty());  // readObj reads positions and faces only
  const std::string text = readAll(file("m.obj"));
  EXPECT_EQ(text.rfind('#', 0), 0u);
  EXPECT_NE(text.find("\nvt 0.125 0.3333333333333333\n"), std::string::npos);
  EXPECT_NE(text.find("\nvn "), std::string::npos);
  EXPECT_NE(text.find("\nf 1/1/1 3/3/3 4/4/4\n"), std::string::npos);
  EXPECT_EQ(text.find("-0 "), std::string::npos);
  EXPECT_FALSE(fs::exists(file("m.tmp.obj")));
}

TEST_F(TriangleMeshTest, ObjFaceFormsMatchTheAttributesPresent) {
  TriangleMesh m = box();
  writeObj(file("plain.obj"), m);
  EXPECT_NE(readAll(file("plain.obj")).find("\nf 1 3 4\n"), std::string::npos);
  m.normals.assign(8, Eigen::Vector3d::UnitZ());
  writeObj(file("n.obj"), m);
  EXPECT_NE(readAll(file("n.obj")).find("\nf 1//1 3//3 4//4\n"), std::string::npos);
  m.normals.clear();
  m.uvs.assign(8, Eigen::Vector2d(0, 1));
  writeObj(file("t.obj"), m);
  EXPECT_NE(readAll(file("t.obj")).find("\nf 1/1 3/3 4/4\n"), std::string::npos);
  EXPECT_NEAR(signedVolume(readObj(file("t.obj"))), 1.0, 1e-15);
}

TEST_F(TriangleMeshTest, ObjReaderAcceptsAllFaceFormsAndTriangulatesPolygons) {
  const fs::path f = writeText("forms.obj",
                               "# comment\r\n"
                               "mtllib x.mtl\no thing\ng group\ns 1\nusemtl m\n"
                               "v 0 0 0\nv 1 0 0 # trailing comment\nv 1 1 0\nv +0 1 0 1.0\n"
                               "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                               "vn 0 0 1\n"
                               "f 1 2 3\r\n"
                               "f 1/1 2/2 3/3\n"
                               "f 1/1/1 2/2/1 3/3/1\n"
                               "f 1//1 2//1 3//1\n"
                               "f -4 -3 -2 -1\n"  // relative indices, a quad
                               "f 1 2 3 4 1 2\n"  // a hexagon becomes four triangles
                               "\n   \n");
  const TriangleMesh m = readObj(f);
  ASSERT_EQ(m.vertices.size(), 4u);
  ASSERT_EQ(m.faces.size(), 4u + 2u + 4u);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(m.faces[k], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(m.faces[4], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(m.faces[5], Eigen::Vector3i(0, 2, 3));
  EXPECT_EQ(m.faces[9], Eigen::Vector3i(0, 0, 1));
}

TEST_F(TriangleMeshTest, ObjReaderRejectsBrokenFiles) {
  expectError([&] { readObj(file("missing.obj")); }, {"missing.obj", "not found"});
  const std::string head = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n";
  struct Case {
    const char* name;
    std::string text;
    std::string expect;
  };
  const std::vector<Case> cases = {
      {"empty.obj", "", "no faces"},
      {"points.obj", head, "no faces"},
      {"nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", ":1: vertex is not finite"},
      {"inf.obj", head + "v 1e999 0 0\nf 1 2 4\n", ":6: malformed number"},
      {"short_v.obj", "v 1 2\n", ":1: vertex needs 3 coordinates"},
      {"bad_number.obj", "v 1.0.0 0 0\n", ":1: malformed number '1.0.0'"},
      {"two_refs.obj", head + "f 1 2\n", ":6: face needs at least 3 vertices"},
      {"index_zero.obj", head + "f 0 1 2\n", ":6: vertex index 0 is out of range"},
      {"index_high.obj", head + "f 1 2 4\n", ":6: vertex index 4 is out of range (3 defined"},
      {"index_neg.obj", head + "f -1 -2 -4\n", ":6: vertex index -4 is out of range"},
      {"index_huge.obj", head + "f 1 2 99999999999999999999999\n", ":6: malformed vertex index"},
      {"forward.obj", "f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n", ":1: vertex index 1 is out of range"},
      {"vt_range.obj", head + "f 1/2 2/1 3/1\n", ":6: texture coordinate index 2 is out of range"},
      {"vn_range.obj", head + "f 1//2 2//1 3//1\n", ":6: normal index 2 is out of range"},
      {"truncated_ref.obj", head + "f 1/1/1 2/1/1 3/\n", ":6: malformed vertex reference '3/'"},
      {"bad_ref.obj", head + "f 1/x 2 3\n", ":6: malformed texture coordinate index"},
      {"garbage.obj", head + "f 1 2 3\n\xff\xfe garbage\n", ":7: unexpected text"},
      {"binary.obj", std::string("v 0 0 0\n\0\0\0\x01", 12), "binary content"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    expectError([&] { readObj(writeText(c.name, c.text)); }, {c.name, c.expect});
  }
}

TEST_F(TriangleMeshTest, ObjReaderSurvivesEveryTruncationOfAValidFile) {
  TriangleMesh m = box();
  m.uvs.assign(8, Eigen::Vector2d(0.5, 0.5));
  writeObj(file("full.obj"), m);
  const std::string text = readAll(file("full.obj"));
  int ok = 0, errors = 0;
  for (std::size_t n = 0; n < text.size(); n += 7) {
    try {
      const TriangleMesh r = readObj(writeText("cut.obj", text.substr(0, n)));
      EXPECT_LE(r.faces.size(), m.faces.size());
      ++ok;
    } catch (const Error&) {
      ++errors;
    }
  }
  EXPECT_GT(errors, 0);
  EXPECT_GT(ok, 0);
}

TEST_F(TriangleMeshTest, WritersRejectInvalidMeshesAndLeaveNoFile) {
  TriangleMesh bad = box();
  bad.faces[0][2] = 99;
  expectError([&] { writeObj(file("a.obj"), bad); }, {"a.obj", "face 0", "vertex 99"});
  expectError([&] { writeBinaryStl(file("a.stl"), bad); }, {"a.stl", "face 0"});
  expectError([&] { writePly(file("a.ply"), bad); }, {"a.ply", "face 0"});
  TriangleMesh uv = box();
  uv.uvs.resize(3);
  expectError([&] { writeObj(file("b.obj"), uv); }, {"b.obj", "3 uvs for 8 vertices"});
  TriangleMesh nan = box();
  nan.vertices[2].y() = std::nan("");
  expectError([&] { writeBinaryStl(file("c.stl"), nan); }, {"c.stl", "vertex 2 is not finite"});
  expectError([&] { writeObj(dir_ / "no" / "such" / "dir.obj", box()); }, {"dir.obj"});
  for (const char* f : {"a.obj", "a.stl", "a.ply", "b.obj", "c.stl"})
    EXPECT_FALSE(fs::exists(file(f))) << f;
  EXPECT_TRUE(fs::is_empty(dir_));  // no temporary files left behind either
}

// ---------------------------------------------------------------------------------------------
// STL

TEST_F(TriangleMeshTest, StlRoundTripMergesVerticesAndStoresFacetNormals) {
  const TriangleMesh cube = box(0.5, 0.25, 2.0);
  writeBinaryStl(file("c.stl"), cube);
  const std::string bytes = readAll(file("c.stl"));
  ASSERT_EQ(bytes.size(), 84u + 50u * 12u);
  EXPECT_NE(bytes.rfind("solid", 0), 0u);  // a binary STL header must not start with "solid"
  EXPECT_EQ(u32At(bytes, 80), 12u);
  // Facet normal of each record = normalised cross product of its corners.
  for (int t = 0; t < 12; ++t) {
    const std::size_t r = 84 + 50 * t;
    const Eigen::Vector3d n(f32At(bytes, r), f32At(bytes, r + 4), f32At(bytes, r + 8));
    const auto& f = cube.faces[t];
    const Eigen::Vector3d expected = (cube.vertices[f[1]] - cube.vertices[f[0]])
                                         .cross(cube.vertices[f[2]] - cube.vertices[f[0]])
                                         .normalized();
    EXPECT_TRUE(n.isApprox(expected, 1e-7)) << t;
  }
  const TriangleMesh r = readBinaryStl(file("c.stl"));
  EXPECT_EQ(r.vertices.size(), 8u);
  EXPECT_EQ(r.faces.size(), 12u);
  EXPECT_TRUE(isClosed(r));
  EXPECT_NEAR(signedVolume(r), 0.25, 1e-7);
  for (std::size_t t = 0; t < 12; ++t) {
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(r.vertices[r.faces[t][k]], cube.vertices[cube.faces[t][k]]);
  }
}

TEST_F(TriangleMeshTest, StlMergesPositiveAndNegativeZero) {
  TriangleMesh m = box();
  TriangleMesh split = m;  // vertex 0 duplicated as (-0, -0, -0) in half of its faces
  split.vertices.emplace_back(-0.0, -0.0, -0.0);
  for (std::size_t t = 0; t < split.faces.size(); t += 2) {
    for (int k = 0; k < 3; ++k) {
      if (split.faces[t][k] == 0) split.faces[t][k] = 8;
    }
  }
  EXPECT_FALSE(isClosed(split));
  writeBinaryStl(file("z.stl"), split);
  const TriangleMesh r = readBinaryStl(file("z.stl"));
  EXPECT_EQ(r.vertices.size(), 8u);
  EXPECT_TRUE(isClosed(r));
}

TEST_F(TriangleMeshTest, StlReaderRejectsBrokenFiles) {
  writeBinaryStl(file("good.stl"), box());
  const std::string good = readAll(file("good.stl"));
  expectError([&] { readBinaryStl(file("missing.stl")); }, {"missing.stl", "not found"});
  expectError([&] { readBinaryStl(writeText("short.stl", good.substr(0, 50))); },
              {"short.stl", "too short"});
  expectError([&] { readBinaryStl(writeText("cut.stl", good.substr(0, good.size() - 1))); },
              {"cut.stl", "does not match 12 triangles"});
  expectError([&] { readBinaryStl(writeText("long.stl", good + "x")); },
              {"long.stl", "does not match"});
  expectError(
      [&] { readBinaryStl(writeText("ascii.stl", "solid x\nfacet normal 0 0 1\nendsolid x\n")); },
      {"ascii.stl", "ASCII STL"});
  std::string garbage(84 + 50, '\xff');  // count 0xffffffff: must not allocate or read past end
  expectError([&] { readBinaryStl(writeText("garbage.stl", garbage)); },
              {"garbage.stl", "does not match"});
  std::string empty = good.substr(0, 84);
  empty[80] = empty[81] = empty[82] = empty[83] = '\0';
  expectError([&] { readBinaryStl(writeText("empty.stl", empty)); },
              {"empty.stl", "without triangles"});
  std::string nan = good;
  const float q = std::nanf("");
  std::memcpy(nan.data() + 84 + 50 * 5 + 12 + 4, &q, 4);
  expectError([&] { readBinaryStl(writeText("nan.stl", nan)); },
              {"nan.stl", "triangle 5", "non-finite"});
}

// ---------------------------------------------------------------------------------------------
// PLY

/// A minimal reader for exactly the layout writePly documents (checks the header verbatim).
struct PlyContents {
  std::string header;
  std::vector<float> vertex_floats;
  std::vector<unsigned char> vertex_bytes;
  std::vector<std::array<int, 3>> faces;
};

PlyContents parsePly(const std::string& bytes, std::size_t nv, std::size_t nf, int floats,
                     int uchars) {
  PlyContents p;
  const std::size_t end = bytes.find("end_header\n");
  EXPECT_NE(end, std::string::npos);
  p.header = bytes.substr(0, end + 11);
  std::size_t pos = end + 11;
  const std::size_t expected = pos + nv * (4 * floats + uchars) + nf * 13;
  EXPECT_EQ(bytes.size(), expected);
  if (bytes.size() != expected) return p;
  for (std::size_t i = 0; i < nv; ++i) {
    for (int k = 0; k < floats; ++k, pos += 4) p.vertex_floats.push_back(f32At(bytes, pos));
    for (int k = 0; k < uchars; ++k, ++pos)
      p.vertex_bytes.push_back(static_cast<unsigned char>(bytes[pos]));
  }
  for (std::size_t i = 0; i < nf; ++i) {
    EXPECT_EQ(bytes[pos], '\3');
    ++pos;
    std::array<int, 3> f;
    for (int k = 0; k < 3; ++k, pos += 4) f[k] = static_cast<int>(u32At(bytes, pos));
    p.faces.push_back(f);
  }
  return p;
}

TEST_F(TriangleMeshTest, PlyWithNormalsAndColoursRoundTrips) {
  TriangleMesh m = box(0.1, 0.2, 0.3);
  for (int i = 0; i < 8; ++i) {
    m.normals.push_back((m.vertices[i] - Eigen::Vector3d(0.05, 0.1, 0.15)).normalized());
    m.colors.emplace_back(static_cast<unsigned char>(30 * i), 255,
                          static_cast<unsigned char>(7 + i));
  }
  writePly(file("m.ply"), m);
  const PlyContents p = parsePly(readAll(file("m.ply")), 8, 12, 6, 3);
  EXPECT_EQ(p.header,
            "ply\nformat binary_little_endian 1.0\ncomment nudge TriangleMesh\nelement vertex 8\n"
            "property float x\nproperty float y\nproperty float z\n"
            "property float nx\nproperty float ny\nproperty float nz\n"
            "property uchar red\nproperty uchar green\nproperty uchar blue\n"
            "element face 12\nproperty list uchar int vertex_indices\nend_header\n");
  ASSERT_EQ(p.vertex_floats.size(), 48u);
  for (int i = 0; i < 8; ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(p.vertex_floats[6 * i + k], static_cast<float>(m.vertices[i][k]));
      EXPECT_EQ(p.vertex_floats[6 * i + 3 + k], static_cast<float>(m.normals[i][k]));
      EXPECT_EQ(p.vertex_bytes[3 * i + k], m.colors[i][k]);
    }
  }
  for (int t = 0; t < 12; ++t) {
    for (int k = 0; k < 3; ++k) EXPECT_EQ(p.faces[t][k], m.faces[t][k]);
  }
}

TEST_F(TriangleMeshTest, PlyWithoutOptionalAttributes) {
  writePly(file("p.ply"), box());
  const PlyContents p = parsePly(readAll(file("p.ply")), 8, 12, 3, 0);
  EXPECT_EQ(p.header.find("nx"), std::string::npos);
  EXPECT_EQ(p.header.find("red"), std::string::npos);
  EXPECT_EQ(p.vertex_floats.size(), 24u);
  EXPECT_EQ(p.vertex_floats[3 * 7 + 2], 1.0f);
}

// ---------------------------------------------------------------------------------------------
// Real files

TEST(TriangleMesh, ReadsTheYcbMugAsAClosedOutwardMesh) {
  const fs::path mug = test::ycbDir() / "025_mug";
  ASSERT_TRUE(fs::exists(mug / "visual.obj")) << "no YCB assets at " << mug;
  const TriangleMesh vis = readObj(mug / "visual.obj");
  EXPECT_EQ(vis.faces.size(), 16384u);
  EXPECT_TRUE(isClosed(vis));
  EXPECT_GT(signedVolume(vis), 0);
  const TriangleMesh piece = readBinaryStl(mug / "collision_01.stl");
  EXPECT_TRUE(isClosed(piece));
  EXPECT_GT(signedVolume(piece), 0);
}

}  // namespace
}  // namespace nudge
