#include "nudge/core/triangle_mesh.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <string_view>
#include <unordered_map>

#include "nudge/core/check.hpp"
#include "nudge/core/files.hpp"

namespace nudge {
namespace fs = std::filesystem;

namespace {

// ---------------------------------------------------------------------------------------------
// Validation shared by the writers and the geometric queries.

void checkFaceIndices(const TriangleMesh& mesh, const char* what) {
  const auto n = static_cast<long long>(mesh.vertices.size());
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const long long i = mesh.faces[f][k];
      NUDGE_CHECK(i >= 0 && i < n, what, ": face ", f, " refers to vertex ", i,
                  " but the mesh has ", n, " vertices");
    }
  }
}

void checkWritable(const TriangleMesh& mesh, const fs::path& file) {
  const std::string name = file.string();
  NUDGE_CHECK(mesh.vertices.size() <= static_cast<std::size_t>(std::numeric_limits<int>::max()),
              name, ": too many vertices (", mesh.vertices.size(), ")");
  checkFaceIndices(mesh, name.c_str());
  const std::size_t n = mesh.vertices.size();
  NUDGE_CHECK(mesh.uvs.empty() || mesh.uvs.size() == n, name, ": mesh has ", mesh.uvs.size(),
              " uvs for ", n, " vertices (must be 0 or one per vertex)");
  NUDGE_CHECK(mesh.normals.empty() || mesh.normals.size() == n, name, ": mesh has ",
              mesh.normals.size(), " normals for ", n, " vertices (must be 0 or one per vertex)");
  NUDGE_CHECK(mesh.colors.empty() || mesh.colors.size() == n, name, ": mesh has ",
              mesh.colors.size(), " colours for ", n, " vertices (must be 0 or one per vertex)");
  for (std::size_t i = 0; i < n; ++i) {
    NUDGE_CHECK(mesh.vertices[i].allFinite(), name, ": vertex ", i, " is not finite");
    NUDGE_CHECK(mesh.uvs.empty() || mesh.uvs[i].allFinite(), name, ": uv ", i, " is not finite");
    NUDGE_CHECK(mesh.normals.empty() || mesh.normals[i].allFinite(), name, ": normal ", i,
                " is not finite");
  }
}

/// Opens `tmp` for binary writing, runs `body(out)` and checks the stream afterwards.
template <typename Body>
void writeBinaryFile(const fs::path& file, Body&& body) {
  writeAtomically(file, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    NUDGE_CHECK(out.good(), file.string(), ": cannot open for writing");
    body(out);
    out.flush();
    NUDGE_CHECK(out.good(), file.string(), ": write failed");
  });
}

// Little-endian encoding, independent of the host's byte order.
void putU32(std::string& buf, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) buf.push_back(static_cast<char>((v >> (8 * k)) & 0xFFu));
}
void putF32(std::string& buf, float v) { putU32(buf, std::bit_cast<std::uint32_t>(v)); }
std::uint32_t getU32(const unsigned char* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
float getF32(const unsigned char* p) { return std::bit_cast<float>(getU32(p)); }

/// Reads the whole file as bytes; throws when missing or unreadable.
std::string readBytes(const fs::path& file) {
  NUDGE_CHECK(fs::is_regular_file(file), file.string(), ": file not found");
  return readTextFile(file);  // reads in binary mode
}

// ---------------------------------------------------------------------------------------------
// OBJ parsing helpers.

/// Shortest decimal text that parses back to exactly `x` (std::to_chars, locale-independent).
void appendNumber(std::string& out, double x) {
  char buf[64];
  x += 0.0;  // -0.0 -> +0.0, so that files never show "-0"
  const auto res = std::to_chars(buf, buf + sizeof(buf), x);
  out.append(buf, res.ptr);
}

bool isSpace(char c) { return c == ' ' || c == '\t' || c == '\v' || c == '\f'; }

/// Splits `line` at blanks into views of `line`.
void tokenize(std::string_view line, std::vector<std::string_view>& tokens) {
  tokens.clear();
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && isSpace(line[i])) ++i;
    const std::size_t start = i;
    while (i < line.size() && !isSpace(line[i])) ++i;
    if (i > start) tokens.push_back(line.substr(start, i - start));
  }
}

bool parseDouble(std::string_view s, double& value) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const char* end = s.data() + s.size();
  const auto res = std::from_chars(s.data(), end, value);
  return res.ec == std::errc() && res.ptr == end;
}

bool parseInt(std::string_view s, long long& value) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const char* end = s.data() + s.size();
  const auto res = std::from_chars(s.data(), end, value);
  return res.ec == std::errc() && res.ptr == end;
}

bool isKeyword(std::string_view token) {
  if (token.empty() || !std::isalpha(static_cast<unsigned char>(token.front()))) return false;
  return std::all_of(token.begin(), token.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
  });
}

}  // namespace

// -------------------------------------------------------------------------------------------------
// OBJ

TriangleMesh readObj(const fs::path& file) {
  const std::string text = readBytes(file);
  const std::string name = file.string();
  NUDGE_CHECK(text.find('\0') == std::string::npos, name,
              ": binary content (NUL bytes), not an ASCII OBJ file");

  TriangleMesh mesh;
  long long num_vt = 0;
  long long num_vn = 0;
  std::vector<std::string_view> tokens;
  std::vector<int> polygon;
  std::size_t pos = 0;
  int line_no = 0;

  // Resolves a 1-based (or negative, relative) OBJ index against `count` earlier elements.
  const auto resolve = [&](std::string_view token, long long count, const char* what,
                           std::string_view ref) -> long long {
    long long index = 0;
    NUDGE_CHECK(parseInt(token, index), name, ":", line_no, ": malformed ", what, " index '", ref,
                "'");
    const long long resolved = index > 0 ? index - 1 : count + index;
    NUDGE_CHECK(index != 0 && resolved >= 0 && resolved < count, name, ":", line_no, ": ", what,
                " index ", index, " is out of range (", count, " defined so far)");
    return resolved;
  };

  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string_view line(text.data() + pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (const auto hash = line.find('#'); hash != std::string_view::npos)
      line = line.substr(0, hash);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    tokenize(line, tokens);
    if (tokens.empty()) continue;
    const std::string_view key = tokens.front();

    if (key == "v") {
      // "v x y z [w | r g b]": only x y z are used.
      NUDGE_CHECK(tokens.size() >= 4, name, ":", line_no, ": vertex needs 3 coordinates");
      Eigen::Vector3d p;
      for (int k = 0; k < 3; ++k) {
        NUDGE_CHECK(parseDouble(tokens[1 + k], p[k]), name, ":", line_no, ": malformed number '",
                    tokens[1 + k], "'");
      }
      NUDGE_CHECK(p.allFinite(), name, ":", line_no, ": vertex is not finite");
      NUDGE_CHECK(mesh.vertices.size() < static_cast<std::size_t>(std::numeric_limits<int>::max()),
                  name, ":", line_no, ": too many vertices");
      mesh.vertices.push_back(p);
    } else if (key == "vt") {
      ++num_vt;
    } else if (key == "vn") {
      ++num_vn;
    } else if (key == "f") {
      NUDGE_CHECK(tokens.size() >= 4, name, ":", line_no, ": face needs at least 3 vertices, has ",
                  tokens.size() - 1);
      polygon.clear();
      const auto num_v = static_cast<long long>(mesh.vertices.size());
      for (std::size_t t = 1; t < tokens.size(); ++t) {
        const std::string_view ref = tokens[t];
        // Split "v", "v/vt", "v/vt/vn" or "v//vn".
        const std::size_t s1 = ref.find('/');
        const std::string_view v_part = ref.substr(0, s1);
        polygon.push_back(static_cast<int>(resolve(v_part, num_v, "vertex", ref)));
        if (s1 == std::string_view::npos) continue;
        const std::string_view rest = ref.substr(s1 + 1);
        const std::size_t s2 = rest.find('/');
        const std::string_view vt_part = rest.substr(0, s2);
        NUDGE_CHECK(s2 != std::string_view::npos || !vt_part.empty(), name, ":", line_no,
                    ": malformed vertex reference '", ref, "'");
        if (!vt_part.empty()) resolve(vt_part, num_vt, "texture coordinate", ref);
        if (s2 != std::string_view::npos) {
          const std::string_view vn_part = rest.substr(s2 + 1);
          NUDGE_CHECK(!vn_part.empty() && vn_part.find('/') == std::string_view::npos, name, ":",
                      line_no, ": malformed vertex reference '", ref, "'");
          resolve(vn_part, num_vn, "normal", ref);
        }
      }
      // Fan triangulation around the first corner.
      for (std::size_t k = 1; k + 1 < polygon.size(); ++k) {
        mesh.faces.emplace_back(polygon[0], polygon[k], polygon[k + 1]);
      }
    } else {
      // Any other statement (o, g, s, usemtl, mtllib, l, p, vp, ...) is ignored, but a line
      // that does not even start with a keyword means the file is not OBJ.
      NUDGE_CHECK(isKeyword(key), name, ":", line_no, ": unexpected text '",
                  key.substr(0, std::min<std::size_t>(key.size(), 20)), "', not an OBJ statement");
    }
  }
  NUDGE_CHECK(!mesh.faces.empty(), name, ": no faces (", mesh.vertices.size(), " vertices, ",
              line_no, " lines)");
  return mesh;
}

void writeObj(const fs::path& file, const TriangleMesh& mesh) {
  checkWritable(mesh, file);
  const bool has_uv = !mesh.uvs.empty();
  const bool has_n = !mesh.normals.empty();
  std::string out;
  // About 30 bytes per vertex line and 25 per face line.
  out.reserve(mesh.vertices.size() * (has_uv ? 60 : 35) + mesh.faces.size() * 40 + 128);
  out += "# nudge TriangleMesh\n# Vertices: " + std::to_string(mesh.vertices.size()) +
         "\n# Faces: " + std::to_string(mesh.faces.size()) + "\n";
  for (const auto& p : mesh.vertices) {
    out += "v";
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      appendNumber(out, p[k]);
    }
    out += '\n';
  }
  for (const auto& t : mesh.uvs) {
    out += "vt ";
    appendNumber(out, t.x());
    out += ' ';
    appendNumber(out, t.y());
    out += '\n';
  }
  for (const auto& n : mesh.normals) {
    out += "vn";
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      appendNumber(out, n[k]);
    }
    out += '\n';
  }
  for (const auto& f : mesh.faces) {
    out += 'f';
    for (int k = 0; k < 3; ++k) {
      const std::string i = std::to_string(f[k] + 1);
      out += ' ';
      out += i;
      if (has_uv && has_n) {
        out += '/' + i + '/' + i;
      } else if (has_uv) {
        out += '/' + i;
      } else if (has_n) {
        out += "//" + i;
      }
    }
    out += '\n';
  }
  writeBinaryFile(file, [&](std::ofstream& os) {
    os.write(out.data(), static_cast<std::streamsize>(out.size()));
  });
}

// -------------------------------------------------------------------------------------------------
// STL

TriangleMesh readBinaryStl(const fs::path& file) {
  const std::string bytes = readBytes(file);
  const std::string name = file.string();
  const auto* data = reinterpret_cast<const unsigned char*>(bytes.data());
  const std::uint64_t size = bytes.size();
  const bool looks_ascii = size >= 5 && bytes.compare(0, 5, "solid") == 0;
  NUDGE_CHECK(size >= 84, name, ": too short for a binary STL (", size, " bytes, need at least 84)",
              looks_ascii ? "; looks like an ASCII STL, only binary STL is supported" : "");
  const std::uint64_t n = getU32(data + 80);
  NUDGE_CHECK(size == 84 + 50 * n, name, ": size ", size, " bytes does not match ", n,
              " triangles (expected ", 84 + 50 * n, ")",
              looks_ascii ? "; looks like an ASCII STL, only binary STL is supported" : "");
  NUDGE_CHECK(n > 0, name, ": binary STL without triangles");

  struct KeyHash {
    std::size_t operator()(const std::array<std::uint32_t, 3>& k) const {
      std::uint64_t h = 1469598103934665603ULL;  // FNV-1a over the three words
      for (std::uint32_t w : k) h = (h ^ w) * 1099511628211ULL;
      return static_cast<std::size_t>(h);
    }
  };
  std::unordered_map<std::array<std::uint32_t, 3>, int, KeyHash> index_of;
  index_of.reserve(static_cast<std::size_t>(n) * 3 / 2 + 1);

  TriangleMesh mesh;
  mesh.faces.reserve(static_cast<std::size_t>(n));
  for (std::uint64_t t = 0; t < n; ++t) {
    const unsigned char* rec = data + 84 + 50 * t;
    Eigen::Vector3i face;
    for (int c = 0; c < 3; ++c) {
      std::array<std::uint32_t, 3> key;
      Eigen::Vector3d p;
      for (int k = 0; k < 3; ++k) {
        // + 0.0f folds -0 into +0 so both spellings of a zero coordinate merge.
        const float v = getF32(rec + 12 + 12 * c + 4 * k) + 0.0f;
        NUDGE_CHECK(std::isfinite(v), name, ": triangle ", t, " has a non-finite coordinate");
        key[k] = std::bit_cast<std::uint32_t>(v);
        p[k] = v;
      }
      const auto [it, inserted] = index_of.try_emplace(key, static_cast<int>(mesh.vertices.size()));
      if (inserted) mesh.vertices.push_back(p);
      face[c] = it->second;
    }
    mesh.faces.push_back(face);
  }
  return mesh;
}

void writeBinaryStl(const fs::path& file, const TriangleMesh& mesh) {
  checkWritable(mesh, file);
  NUDGE_CHECK(mesh.faces.size() <= std::numeric_limits<std::uint32_t>::max(), file.string(),
              ": too many faces for STL (", mesh.faces.size(), ")");
  std::string buf;
  buf.reserve(84 + 50 * mesh.faces.size());
  std::string header = "nudge binary STL";  // never "solid...", which readers take for ASCII
  header.resize(80, '\0');
  buf += header;
  putU32(buf, static_cast<std::uint32_t>(mesh.faces.size()));
  for (const auto& f : mesh.faces) {
    std::array<Eigen::Vector3f, 3> c;
    for (int k = 0; k < 3; ++k) c[k] = mesh.vertices[f[k]].cast<float>();
    // Normal from the stored (float) corners, computed in double for accuracy.
    const Eigen::Vector3d a = c[0].cast<double>(), b = c[1].cast<double>(), d = c[2].cast<double>();
    Eigen::Vector3d nrm = (b - a).cross(d - a);
    const double len = nrm.norm();
    nrm = len > 0 ? Eigen::Vector3d(nrm / len) : Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) putF32(buf, static_cast<float>(nrm[k]));
    for (int k = 0; k < 3; ++k) {
      for (int j = 0; j < 3; ++j) putF32(buf, c[k][j]);
    }
    buf.push_back('\0');  // attribute byte count (uint16 0)
    buf.push_back('\0');
  }
  writeBinaryFile(file, [&](std::ofstream& os) {
    os.write(buf.data(), static_cast<std::streamsize>(buf.size()));
  });
}

// -------------------------------------------------------------------------------------------------
// PLY

void writePly(const fs::path& file, const TriangleMesh& mesh) {
  checkWritable(mesh, file);
  const bool has_n = !mesh.normals.empty();
  const bool has_c = !mesh.colors.empty();
  std::string buf = "ply\nformat binary_little_endian 1.0\ncomment nudge TriangleMesh\n";
  buf += "element vertex " + std::to_string(mesh.vertices.size()) + "\n";
  buf += "property float x\nproperty float y\nproperty float z\n";
  if (has_n) buf += "property float nx\nproperty float ny\nproperty float nz\n";
  if (has_c) buf += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  buf += "element face " + std::to_string(mesh.faces.size()) + "\n";
  buf += "property list uchar int vertex_indices\nend_header\n";
  buf.reserve(buf.size() + mesh.vertices.size() * 27 + mesh.faces.size() * 13);
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    for (int k = 0; k < 3; ++k) putF32(buf, static_cast<float>(mesh.vertices[i][k]));
    if (has_n) {
      for (int k = 0; k < 3; ++k) putF32(buf, static_cast<float>(mesh.normals[i][k]));
    }
    if (has_c) {
      for (int k = 0; k < 3; ++k) buf.push_back(static_cast<char>(mesh.colors[i][k]));
    }
  }
  for (const auto& f : mesh.faces) {
    buf.push_back('\3');
    for (int k = 0; k < 3; ++k) putU32(buf, static_cast<std::uint32_t>(f[k]));
  }
  writeBinaryFile(file, [&](std::ofstream& os) {
    os.write(buf.data(), static_cast<std::streamsize>(buf.size()));
  });
}

// -------------------------------------------------------------------------------------------------
// Geometry

double signedVolume(const TriangleMesh& mesh) {
  checkFaceIndices(mesh, "signedVolume");
  if (mesh.faces.empty()) return 0.0;
  // Tetrahedra from a reference point on the mesh instead of the origin: the result is the same
  // for a closed mesh, with less cancellation when the mesh lies far from the origin.
  const Eigen::Vector3d o = mesh.vertices[mesh.faces.front()[0]];
  double six_v = 0.0;
  for (const auto& f : mesh.faces) {
    const Eigen::Vector3d a = mesh.vertices[f[0]] - o;
    const Eigen::Vector3d b = mesh.vertices[f[1]] - o;
    const Eigen::Vector3d c = mesh.vertices[f[2]] - o;
    six_v += a.dot(b.cross(c));
  }
  return six_v / 6.0;
}

bool isClosed(const TriangleMesh& mesh) {
  checkFaceIndices(mesh, "isClosed");
  if (mesh.faces.empty()) return false;
  std::vector<std::uint64_t> edges;
  edges.reserve(mesh.faces.size() * 3);
  for (const auto& f : mesh.faces) {
    for (int k = 0; k < 3; ++k) {
      const auto a = static_cast<std::uint32_t>(f[k]);
      const auto b = static_cast<std::uint32_t>(f[(k + 1) % 3]);
      edges.push_back((static_cast<std::uint64_t>(std::min(a, b)) << 32) | std::max(a, b));
    }
  }
  std::sort(edges.begin(), edges.end());
  for (std::size_t i = 0; i < edges.size();) {
    std::size_t j = i;
    while (j < edges.size() && edges[j] == edges[i]) ++j;
    if (j - i != 2) return false;
    i = j;
  }
  return true;
}

TriangleMesh transformed(const TriangleMesh& mesh, const Eigen::Isometry3d& X_BA) {
  TriangleMesh out = mesh;
  for (auto& p : out.vertices) p = X_BA * p;
  const Eigen::Matrix3d R = X_BA.linear();
  for (auto& n : out.normals) n = R * n;
  return out;
}

}  // namespace nudge
