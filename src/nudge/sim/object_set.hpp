#pragma once
// Object sets in the folder format of ../shared/assets/ycb/README.md: one folder per object with
// object.json, visual.obj, texture.png and convex collision_NN.stl pieces. The loader validates
// every field and file before MuJoCo sees them, so that a broken set gives one clear error.

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace nudge::sim {

struct ObjectAsset {
  std::string id;    ///< folder name, e.g. "025_mug"
  std::string name;  ///< human-readable name
  double mass_kg = 0;
  Eigen::Vector3d bbox_min = Eigen::Vector3d::Zero();  ///< AABB of visual.obj in the object frame [m]
  Eigen::Vector3d bbox_max = Eigen::Vector3d::Zero();
  std::filesystem::path dir;  ///< absolute folder
  std::filesystem::path visual;
  std::filesystem::path texture;
  std::vector<std::filesystem::path> collision;
  std::string source;
  std::string license;

  Eigen::Vector3d extent() const { return bbox_max - bbox_min; }
  /// Radius of the bounding sphere about the bbox centre [m].
  double radius() const { return 0.5 * extent().norm(); }
};

/// Reads and validates one object folder; throws nudge::Error naming the file and field.
ObjectAsset loadObjectAsset(const std::filesystem::path& dir);

/// All object folders below `dir` (sorted by id); throws if there is none or any is broken.
std::vector<ObjectAsset> loadObjectSet(const std::filesystem::path& dir);

/// The embedded default: a procedural set generated from `seed` into a cache folder (created on
/// first use, reused afterwards), then loaded like any other set.
std::vector<ObjectAsset> proceduralObjectSet(std::uint64_t seed, int count);

}  // namespace nudge::sim
