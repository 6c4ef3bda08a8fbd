#include "nudge/sim/object_set.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <unistd.h>

#include "nudge/core/check.hpp"
#include "nudge/core/json_io.hpp"
#include "nudge/sim/procedural_objects.hpp"

namespace nudge::sim {
namespace fs = std::filesystem;

namespace {

constexpr std::array<const char*, 10> kKeys = {"id",     "name",    "mass_kg",   "bbox_min",
                                               "bbox_max", "visual", "texture", "collision",
                                               "source", "license"};

Eigen::Vector3d vec3Field(const Json& j, const char* key, const fs::path& file) {
  const auto v = jsonField<std::vector<double>>(j, key, file);
  NUDGE_CHECK(v.size() == 3, file.string(), ": field '", key, "' must have 3 numbers, has ",
              v.size());
  for (double x : v) NUDGE_CHECK(std::isfinite(x), file.string(), ": field '", key, "' is not finite");
  return {v[0], v[1], v[2]};
}

fs::path assetFile(const fs::path& dir, const std::string& rel, const fs::path& json,
                   const char* key) {
  NUDGE_CHECK(!rel.empty() && fs::path(rel).is_relative() && rel.find("..") == std::string::npos,
              json.string(), ": field '", key, "' must be a file name inside the folder, got '",
              rel, "'");
  const fs::path p = dir / rel;
  NUDGE_CHECK(fs::is_regular_file(p), p.string(), ": file not found (named by '", key, "' in ",
              json.string(), ")");
  return p;
}

std::string readHead(const fs::path& file, size_t n) {
  std::ifstream in(file, std::ios::binary);
  NUDGE_CHECK(in.good(), file.string(), ": cannot open for reading");
  std::string head(n, '\0');
  in.read(head.data(), static_cast<std::streamsize>(n));
  head.resize(static_cast<size_t>(in.gcount()));
  return head;
}

void checkPng(const fs::path& file) {
  static const std::string kSignature = "\x89PNG\r\n\x1a\n";
  const std::string head = readHead(file, 8);
  NUDGE_CHECK(head == kSignature, file.string(),
              ": texture is not a PNG (MuJoCo 2.2.2 decodes PNG textures only; convert it)");
}

void checkBinaryStl(const fs::path& file) {
  const auto size = fs::file_size(file);
  NUDGE_CHECK(size >= 84, file.string(), ": not a binary STL (", size, " bytes)");
  const std::string head = readHead(file, 84);
  std::uint32_t count = 0;
  std::memcpy(&count, head.data() + 80, 4);
  NUDGE_CHECK(size == 84 + 50ULL * count, file.string(), ": not a binary STL (", count,
              " triangles need ", 84 + 50ULL * count, " bytes, file has ", size, ")");
  NUDGE_CHECK(count >= 4 && count <= 200000, file.string(), ": STL has ", count,
              " triangles; MuJoCo 2.2.2 needs 4..200000");
}

void checkObj(const fs::path& file) {
  // MuJoCo parses the mesh itself; here only check that it is a text OBJ with vertices and faces.
  std::ifstream in(file);
  NUDGE_CHECK(in.good(), file.string(), ": cannot open for reading");
  std::string line;
  bool has_v = false, has_f = false;
  for (int n = 0; n < 200000 && std::getline(in, line) && !(has_v && has_f); ++n) {
    if (line.rfind("v ", 0) == 0) has_v = true;
    if (line.rfind("f ", 0) == 0) has_f = true;
  }
  NUDGE_CHECK(has_v && has_f, file.string(), ": not a Wavefront OBJ with 'v' and 'f' lines");
}

}  // namespace

ObjectAsset loadObjectAsset(const fs::path& dir_in) {
  NUDGE_CHECK(fs::is_directory(dir_in), dir_in.string(), ": object folder not found");
  const fs::path dir = fs::absolute(dir_in);
  const fs::path file = dir / "object.json";
  const Json j = readJsonFile(file);
  NUDGE_CHECK(j.is_object(), file.string(), ": expected a JSON object");
  for (const char* key : kKeys) NUDGE_CHECK(j.contains(key), file.string(), ": missing field '", key, "'");

  ObjectAsset a;
  a.id = jsonField<std::string>(j, "id", file);
  NUDGE_CHECK(!a.id.empty() && a.id.find_first_of("/\\\" <>&'") == std::string::npos,
              file.string(), ": field 'id' must be a plain non-empty name, got '", a.id, "'");
  a.name = jsonField<std::string>(j, "name", file);
  a.mass_kg = jsonNumber(j, "mass_kg", file);
  NUDGE_CHECK(a.mass_kg > 0 && a.mass_kg < 50, file.string(),
              ": field 'mass_kg' must be in (0, 50) kg, got ", a.mass_kg);
  a.bbox_min = vec3Field(j, "bbox_min", file);
  a.bbox_max = vec3Field(j, "bbox_max", file);
  NUDGE_CHECK((a.bbox_max - a.bbox_min).minCoeff() > 0 && (a.bbox_max - a.bbox_min).maxCoeff() < 2,
              file.string(), ": bbox_min/bbox_max must span (0, 2) m on every axis");
  a.visual = assetFile(dir, jsonField<std::string>(j, "visual", file), file, "visual");
  a.texture = assetFile(dir, jsonField<std::string>(j, "texture", file), file, "texture");
  const auto collision = jsonField<std::vector<std::string>>(j, "collision", file);
  NUDGE_CHECK(!collision.empty() && collision.size() <= 256, file.string(),
              ": field 'collision' must list 1..256 files, lists ", collision.size());
  for (const std::string& c : collision) a.collision.push_back(assetFile(dir, c, file, "collision"));
  a.source = jsonField<std::string>(j, "source", file);
  a.license = jsonField<std::string>(j, "license", file);
  a.dir = dir;

  checkObj(a.visual);
  checkPng(a.texture);
  for (const fs::path& c : a.collision) checkBinaryStl(c);
  return a;
}

std::vector<ObjectAsset> loadObjectSet(const fs::path& dir) {
  NUDGE_CHECK(fs::is_directory(dir), dir.string(), ": object set folder not found");
  std::vector<fs::path> folders;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_directory() && fs::exists(e.path() / "object.json")) folders.push_back(e.path());
  NUDGE_CHECK(!ec, dir.string(), ": cannot list (", ec.message(), ")");
  NUDGE_CHECK(!folders.empty(), dir.string(),
              ": no object folders (expected <id>/object.json as in the YCB set's README)");
  std::sort(folders.begin(), folders.end());
  std::vector<ObjectAsset> set;
  for (const fs::path& f : folders) set.push_back(loadObjectAsset(f));
  for (size_t i = 1; i < set.size(); ++i)
    NUDGE_CHECK(set[i].id != set[i - 1].id, dir.string(), ": object id '", set[i].id,
                "' appears twice");
  return set;
}

std::vector<ObjectAsset> proceduralObjectSet(std::uint64_t seed, int count) {
  NUDGE_CHECK(count >= 1 && count <= 64, "procedural object count must be in 1..64, got ", count);
  const char* xdg = std::getenv("XDG_CACHE_HOME");
  const char* home = std::getenv("HOME");
  fs::path root = xdg && *xdg ? fs::path(xdg) : home && *home ? fs::path(home) / ".cache"
                                                              : fs::temp_directory_path();
  const fs::path dir =
      root / "nudge" / ("procedural-v2-seed" + std::to_string(seed) + "-n" + std::to_string(count));
  if (!fs::exists(dir / "complete")) {
    // Generate into a private folder and rename it into place, so that concurrent processes
    // (ctest -j) never see a half-written set; the loser of the race discards its copy.
    std::error_code ec;
    fs::create_directories(dir.parent_path(), ec);
    NUDGE_CHECK(!ec, dir.parent_path().string(), ": cannot create the procedural object cache (",
                ec.message(), ")");
    const fs::path tmp = dir.string() + ".tmp-" + std::to_string(::getpid());
    fs::remove_all(tmp, ec);
    fs::create_directories(tmp, ec);
    writeProceduralObjectSet(seed, count, tmp);
    std::ofstream(tmp / "complete") << "ok\n";
    fs::rename(tmp, dir, ec);
    if (ec) fs::remove_all(tmp, ec);
    NUDGE_CHECK(fs::exists(dir / "complete"), dir.string(), ": procedural object set missing");
  }
  return loadObjectSet(dir);
}

}  // namespace nudge::sim
