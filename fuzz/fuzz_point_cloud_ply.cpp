// Fuzzes the point-cloud PLY reader (geometry/point_cloud_io: readPointCloudPly), ascii and
// binary_little_endian, with the whole input as the file.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "fuzz_support.hpp"
#include "nudge/geometry/point_cloud_io.hpp"

namespace nudge::fuzz {
namespace fs = std::filesystem;

namespace {
fs::path g_file;

PointCloud sampleCloud(bool normals, bool pixels) {
  PointCloud c;
  for (int i = 0; i < 3; ++i) {
    c.points_W.emplace_back(0.1f * static_cast<float>(i), -0.25f, 1.0f + static_cast<float>(i));
    c.colors.push_back(Rgb8(static_cast<unsigned char>(10 * i), 200, 7));
    c.pixels.push_back(pixels ? Eigen::Vector2i(i, 2 * i) : PointCloud::noPixel());
    if (normals) c.normals_W.emplace_back(0.0f, 0.0f, 1.0f);
  }
  return c;
}

std::string written(const PointCloud& cloud, bool binary) {
  const fs::path file = freshDir("seed") / "seed.ply";
  writePointCloudPly(file, cloud, binary);
  return readFile(file);
}
}  // namespace

void setUp() { g_file = freshDir("ply") / "cloud.ply"; }

std::vector<Seed> seeds() {
  return {
      {"binary-normals-pixels", written(sampleCloud(true, true), true)},
      {"binary-plain", written(sampleCloud(false, false), true)},
      {"ascii-normals-pixels", written(sampleCloud(true, true), false)},
      {"ascii-plain", written(sampleCloud(false, false), false)},
      // Another element before the vertices, double coordinates, an unused property.
      {"ascii-face-first-double",
       "ply\nformat ascii 1.0\ncomment x\nelement face 1\nproperty list uchar int vertex_indices\n"
       "element vertex 2\nproperty double x\nproperty double y\nproperty double z\n"
       "property ushort quality\nend_header\n3 0 1 1\n1.5 -2 3e-3 7\n+4 5 6 65535\n"},
      {"binary-face-first",
       std::string("ply\nformat binary_little_endian 1.0\nelement face 1\n"
                   "property list uchar int vertex_indices\nelement vertex 1\n"
                   "property float x\nproperty float y\nproperty float z\nend_header\n") +
           std::string("\x01\x00\x00\x00\x00", 5) + std::string(12, '\0')},
  };
}

}  // namespace nudge::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace nudge::fuzz;
  writeFile(g_file, std::string_view(reinterpret_cast<const char*>(data), size));
  expectLoadOrError("readPointCloudPly", [&] {
    const nudge::PointCloud cloud = nudge::readPointCloudPly(g_file);
    if (const std::string e = cloud.validate(); !e.empty()) {
      finding("readPointCloudPly", "returned a cloud that fails PointCloud::validate(): " + e);
    }
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      if (!cloud.points_W[i].allFinite()) finding("readPointCloudPly", "returned a non-finite point");
    }
  });
  return 0;
}
