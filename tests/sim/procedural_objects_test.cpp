// The procedural object set: every folder in exactly the format of ../shared/assets/ycb/README.md,
// visual meshes closed and outward with uvs, collision pieces convex and outward, bowls and mugs
// genuinely concave, and the whole set deterministic per seed.

#include "nudge/sim/procedural_objects.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <regex>
#include <set>
#include <sstream>

#include "nudge/core/check.hpp"
#include "nudge/core/triangle_mesh.hpp"

namespace nudge::sim {
namespace {

namespace fs = std::filesystem;
using Eigen::Vector3d;

std::string readAll(const fs::path& f) {
  std::ifstream in(f, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

class ProceduralObjectsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("nudge_objects_test_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

/// Each directed edge appears exactly once: a closed surface with consistent winding.
bool consistentlyOriented(const TriangleMesh& m) {
  std::vector<std::pair<int, int>> edges;
  for (const auto& f : m.faces) {
    for (int k = 0; k < 3; ++k) edges.emplace_back(f[k], f[(k + 1) % 3]);
  }
  std::sort(edges.begin(), edges.end());
  if (std::adjacent_find(edges.begin(), edges.end()) != edges.end()) return false;
  for (const auto& [a, b] : edges) {
    if (!std::binary_search(edges.begin(), edges.end(), std::pair{b, a})) return false;
  }
  return true;
}

/// Generalised winding number of p (1 inside, 0 outside a closed outward mesh), from the solid
/// angles of the faces (Van Oosterom & Strackee 1983).
double windingNumber(const TriangleMesh& m, const Vector3d& p) {
  double total = 0;
  for (const auto& f : m.faces) {
    const Vector3d a = m.vertices[f[0]] - p, b = m.vertices[f[1]] - p, c = m.vertices[f[2]] - p;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    const double num = a.dot(b.cross(c));
    const double den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    total += 2 * std::atan2(num, den);
  }
  return total / (4 * M_PI);
}

/// Number of connected components of the face graph (shells).
int components(const TriangleMesh& m) {
  std::vector<int> parent(m.vertices.size());
  std::iota(parent.begin(), parent.end(), 0);
  const auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (const auto& f : m.faces) {
    parent[find(f[1])] = find(f[0]);
    parent[find(f[2])] = find(f[0]);
  }
  std::set<int> roots;
  for (const auto& f : m.faces) roots.insert(find(f[0]));
  return static_cast<int>(roots.size());
}

std::string kindOf(const std::string& id) { return id.substr(id.find('_') + 1); }

/// Checks one object folder against the README's format and nudge's own promises; returns the
/// visual volume.
void checkObjectFolder(const fs::path& folder, std::uint64_t seed) {
  const std::string id = folder.filename().string();
  SCOPED_TRACE(folder.string());
  const std::string kind = kindOf(id);
  EXPECT_TRUE(std::regex_match(id, std::regex("p[0-9]{2,3}_(box|can|ball|bottle|bowl|mug)")));

  // object.json: exactly these keys in this order, formatted as the YCB files are.
  const std::string text = readAll(folder / "object.json");
  const auto j = nlohmann::ordered_json::parse(text);
  std::vector<std::string> keys;
  for (const auto& [k, v] : j.items()) keys.push_back(k);
  EXPECT_EQ(keys,
            (std::vector<std::string>{"id", "name", "mass_kg", "bbox_min", "bbox_max", "visual",
                                      "texture", "collision", "source", "license"}));
  EXPECT_EQ(text, j.dump(2) + "\n");
  EXPECT_EQ(j["id"], id);
  ASSERT_TRUE(j["name"].is_string());
  EXPECT_NE(j["name"].get<std::string>().find(kind), std::string::npos);
  ASSERT_TRUE(j["mass_kg"].is_number());
  const double mass = j["mass_kg"];
  EXPECT_GE(mass, 0.05);
  EXPECT_LE(mass, 0.8);
  EXPECT_EQ(j["visual"], "visual.obj");
  EXPECT_EQ(j["texture"], "texture.png");
  EXPECT_EQ(j["source"], "nudge procedural object set (seed " + std::to_string(seed) + ")");
  EXPECT_EQ(j["license"], "CC0");
  ASSERT_TRUE(j["collision"].is_array());
  const std::size_t pieces = j["collision"].size();
  EXPECT_GE(pieces, 1u);
  EXPECT_LE(pieces, 64u);
  std::set<std::string> expected_files = {"object.json", "visual.obj", "texture.png"};
  for (std::size_t i = 0; i < pieces; ++i) {
    char name[48];
    std::snprintf(name, sizeof(name), "collision_%02zu.stl", i);
    EXPECT_EQ(j["collision"][i], name);
    expected_files.insert(name);
  }
  std::set<std::string> files;
  for (const auto& e : fs::directory_iterator(folder)) files.insert(e.path().filename().string());
  EXPECT_EQ(files, expected_files);

  // visual.obj: comment header, v/vt/vn/f only, one uv per vertex in [0, 1], f a/a/a.
  const std::string obj = readAll(folder / "visual.obj");
  EXPECT_EQ(obj.rfind("#", 0), 0u);
  std::istringstream lines(obj);
  std::string line;
  std::size_t nv = 0, nvt = 0, nvn = 0, nf = 0;
  bool uv_in_range = true, face_form = true;
  while (std::getline(lines, line)) {
    if (line.rfind("v ", 0) == 0) {
      ++nv;
    } else if (line.rfind("vt ", 0) == 0) {
      ++nvt;
      double u = -1, v = -1;
      std::istringstream(line.substr(3)) >> u >> v;
      uv_in_range = uv_in_range && u >= 0 && u <= 1 && v >= 0 && v <= 1;
    } else if (line.rfind("vn ", 0) == 0) {
      ++nvn;
    } else if (line.rfind("f ", 0) == 0) {
      ++nf;
      int a, b, c, d, e, g, h, k, l;
      face_form = face_form &&
                  std::sscanf(line.c_str(), "f %d/%d/%d %d/%d/%d %d/%d/%d", &a, &b, &c, &d, &e, &g,
                              &h, &k, &l) == 9 &&
                  a == b && b == c && d == e && e == g && h == k && k == l;
    } else {
      EXPECT_EQ(line.rfind("#", 0), 0u) << "unexpected OBJ line: " << line;
    }
  }
  EXPECT_EQ(nvt, nv);
  EXPECT_EQ(nvn, nv);
  EXPECT_TRUE(uv_in_range);
  EXPECT_TRUE(face_form);
  const TriangleMesh vis = readObj(folder / "visual.obj");
  EXPECT_EQ(vis.faces.size(), nf);
  EXPECT_TRUE(isClosed(vis));
  EXPECT_TRUE(consistentlyOriented(vis));
  const double volume = signedVolume(vis);
  EXPECT_GT(volume, 0);
  for (const auto& f : vis.faces) {
    const double area2 = (vis.vertices[f[1]] - vis.vertices[f[0]])
                             .cross(vis.vertices[f[2]] - vis.vertices[f[0]])
                             .norm();
    ASSERT_GT(area2, 1e-12) << "degenerate visual face";
  }
  EXPECT_EQ(components(vis), kind == "mug" ? 2 : 1);  // a mug's handle is a second shell

  // Bounding box = AABB of the vertices; lowest point in [-3 mm, 0]; household sizes.
  Vector3d lo = vis.vertices[0], hi = lo;
  for (const auto& p : vis.vertices) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(j["bbox_min"][k].get<double>(), lo[k]);
    EXPECT_EQ(j["bbox_max"][k].get<double>(), hi[k]);
  }
  EXPECT_GE(lo.z(), -0.003);
  EXPECT_LE(lo.z(), 0.0);
  const Vector3d extent = hi - lo;
  EXPECT_GE(extent.maxCoeff(), 0.039);
  EXPECT_LE(extent.maxCoeff(), 0.225);
  if (kind != "bowl") {
    // A gripper opening 10 cm can close across the object somewhere (bowls: across the rim).
    EXPECT_LE(std::min(extent.x(), extent.y()), 0.0951);
  }

  // Convex kinds are solid at their centre; bowls and mugs are hollow on the axis above a
  // solid bottom: genuinely concave.
  const double w_bottom = windingNumber(vis, Vector3d(0, 0, 0.0012));
  EXPECT_NEAR(w_bottom, 1.0, 1e-6);
  if (kind == "bowl" || kind == "mug") {
    EXPECT_NEAR(windingNumber(vis, Vector3d(0, 0, 0.6 * hi.z())), 0.0, 1e-6);
  } else {
    EXPECT_NEAR(windingNumber(vis, 0.5 * (lo + hi)), 1.0, 1e-6);
  }

  // texture.png: 512×512 8-bit RGB, with saturated colour somewhere and some structure.
  const cv::Mat tex = cv::imread((folder / "texture.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(tex.empty());
  EXPECT_EQ(tex.type(), CV_8UC3);
  EXPECT_EQ(tex.rows, 512);
  EXPECT_EQ(tex.cols, 512);
  cv::Mat hsv;
  cv::cvtColor(tex, hsv, cv::COLOR_BGR2HSV);
  std::vector<cv::Mat> ch;
  cv::split(hsv, ch);
  EXPECT_GT(cv::countNonZero(ch[1] > 100), 200) << "no saturated colour";
  cv::Scalar mean, stddev;
  cv::meanStdDev(ch[2], mean, stddev);
  EXPECT_GT(stddev[0], 1.0) << "texture without any variation";

  // Collision pieces: closed, outward, convex within 1e-6 m, facet normals set, together close
  // to the visual volume and its bounding box.
  double piece_volume = 0;
  Vector3d clo = Vector3d::Constant(1e9), chi = -clo;
  for (std::size_t i = 0; i < pieces; ++i) {
    const fs::path stl = folder / j["collision"][i].get<std::string>();
    SCOPED_TRACE(stl.filename().string());
    const TriangleMesh piece = readBinaryStl(stl);
    EXPECT_TRUE(isClosed(piece));
    EXPECT_TRUE(consistentlyOriented(piece));
    const double v = signedVolume(piece);
    EXPECT_GT(v, 0);
    piece_volume += v;
    EXPECT_LE(piece.vertices.size(), 400u);
    const std::string bytes = readAll(stl);
    bool convex = true, normals_ok = true;
    for (std::size_t t = 0; t < piece.faces.size(); ++t) {
      const auto& f = piece.faces[t];
      const Vector3d a = piece.vertices[f[0]];
      Vector3d n = (piece.vertices[f[1]] - a).cross(piece.vertices[f[2]] - a);
      ASSERT_GT(n.norm(), 0) << "degenerate collision face";
      n.normalize();
      for (const auto& p : piece.vertices) convex = convex && n.dot(p - a) <= 1e-6;
      float stored[3];
      std::memcpy(stored, bytes.data() + 84 + 50 * t, 12);
      normals_ok = normals_ok && n.dot(Vector3d(stored[0], stored[1], stored[2])) > 0.999;
    }
    EXPECT_TRUE(convex);
    EXPECT_TRUE(normals_ok);
    for (const auto& p : piece.vertices) {
      clo = clo.cwiseMin(p);
      chi = chi.cwiseMax(p);
    }
  }
  // Convex kinds: the pieces are inscribed polyhedra of the (finer) visual surface. Bottles'
  // neck hull fills the upper shoulder's concave flank; bowls' and mugs' wedges fill the chord
  // between their inner corners, a millimetre or so into the cavity.
  // Bowls: 12 wedges fill the chord of the thin wall (sagitta 3.4 % of the radius, < 3 mm),
  // which is a large share of a thin wall's volume but a small change of its surface.
  const std::map<std::string, std::pair<double, double>> volume_ratio = {
      {"box", {0.97, 1.01}},    {"can", {0.97, 1.01}}, {"ball", {0.97, 1.01}},
      {"bottle", {0.99, 1.10}}, {"mug", {1.0, 1.10}},  {"bowl", {1.03, 1.60}}};
  EXPECT_GT(piece_volume / volume, volume_ratio.at(kind).first);
  EXPECT_LT(piece_volume / volume, volume_ratio.at(kind).second);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(clo[k], lo[k], 0.003) << "axis " << k;
    EXPECT_NEAR(chi[k], hi[k], 0.003) << "axis " << k;
  }
  EXPECT_NEAR(clo.z(), lo.z(), 1e-6);  // rests on the same plane as the visual
  EXPECT_EQ(pieces == 1, kind == "box" || kind == "can" || kind == "ball");
}

TEST_F(ProceduralObjectsTest, HundredSeedsGiveValidFolders) {
  std::map<std::string, int> kinds;
  std::set<std::string> colour_words;
  for (std::uint64_t seed = 0; seed < 100; ++seed) {
    const fs::path d = dir_ / std::to_string(seed);
    const auto ids = writeProceduralObjectSet(seed, 1, d);
    ASSERT_EQ(ids.size(), 1u);
    EXPECT_EQ(ids[0].substr(0, 4), "p00_");
    checkObjectFolder(d / ids[0], seed);
    ++kinds[kindOf(ids[0])];
    const auto j = nlohmann::json::parse(readAll(d / ids[0] / "object.json"));
    colour_words.insert(
        j["name"].get<std::string>().substr(0, j["name"].get<std::string>().find(' ')));
    fs::remove_all(d);
    if (HasFatalFailure()) return;
  }
  EXPECT_EQ(kinds.size(), 6u);
  for (const auto& [k, n] : kinds) EXPECT_GE(n, 5) << k;
  EXPECT_GE(colour_words.size(), 6u);  // varied colours, not all the same
}

TEST_F(ProceduralObjectsTest, EachBlockOfSixHoldsEveryKind) {
  const auto ids = writeProceduralObjectSet(7, 12, dir_);
  ASSERT_EQ(ids.size(), 12u);
  std::map<std::string, int> kinds;
  for (std::size_t i = 0; i < ids.size(); ++i) {
    char prefix[32];
    std::snprintf(prefix, sizeof(prefix), "p%02zu_", i);
    EXPECT_EQ(ids[i].rfind(prefix, 0), 0u);
    ++kinds[kindOf(ids[i])];
    EXPECT_TRUE(fs::is_directory(dir_ / ids[i]));
  }
  for (const char* k : {"box", "can", "ball", "bottle", "bowl", "mug"}) EXPECT_EQ(kinds[k], 2) << k;
  checkObjectFolder(dir_ / ids[11], 7);
  for (const auto& e : fs::directory_iterator(dir_)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos)
        << "temporary folder left";
  }
}

TEST_F(ProceduralObjectsTest, SameSeedGivesIdenticalBytesAndSmallerCountsArePrefixes) {
  const auto a = writeProceduralObjectSet(42, 6, dir_ / "a");
  const auto b = writeProceduralObjectSet(42, 6, dir_ / "b");
  const auto c = writeProceduralObjectSet(42, 3, dir_ / "c");
  ASSERT_EQ(a, b);
  ASSERT_EQ(std::vector<std::string>(a.begin(), a.begin() + 3), c);
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (const auto& e : fs::directory_iterator(dir_ / "a" / a[i])) {
      const std::string name = e.path().filename().string();
      EXPECT_EQ(readAll(e.path()), readAll(dir_ / "b" / a[i] / name)) << a[i] << "/" << name;
      if (i < 3) {
        EXPECT_EQ(readAll(e.path()), readAll(dir_ / "c" / a[i] / name)) << a[i] << "/" << name;
      }
    }
  }
}

TEST_F(ProceduralObjectsTest, DifferentSeedsGiveDifferentObjects) {
  const auto a = writeProceduralObjectSet(1, 6, dir_ / "a");
  const auto b = writeProceduralObjectSet(2, 6, dir_ / "b");
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_NE(readAll(dir_ / "a" / a[i] / "visual.obj"), readAll(dir_ / "b" / b[i] / "visual.obj"))
        << i;
    EXPECT_NE(readAll(dir_ / "a" / a[i] / "texture.png"),
              readAll(dir_ / "b" / b[i] / "texture.png"))
        << i;
  }
}

TEST_F(ProceduralObjectsTest, ReplacesAnExistingFolderCompletely) {
  const auto ids = writeProceduralObjectSet(5, 1, dir_);
  std::ofstream(dir_ / ids[0] / "stale.txt") << "old";
  fs::remove(dir_ / ids[0] / "texture.png");
  EXPECT_EQ(writeProceduralObjectSet(5, 1, dir_), ids);
  EXPECT_FALSE(fs::exists(dir_ / ids[0] / "stale.txt"));
  EXPECT_TRUE(fs::exists(dir_ / ids[0] / "texture.png"));
}

TEST_F(ProceduralObjectsTest, RejectsBadArguments) {
  EXPECT_THROW(writeProceduralObjectSet(1, 0, dir_), Error);
  EXPECT_THROW(writeProceduralObjectSet(1, 1001, dir_), Error);
  std::ofstream(dir_ / "file") << "x";
  EXPECT_THROW(writeProceduralObjectSet(1, 1, dir_ / "file"), Error);
}

}  // namespace
}  // namespace nudge::sim
