#pragma once
// Writes a scene directory in the frame format of docs/architecture.md: color.png, depth.png,
// instances.png, camera.json and scene.json (ground truth, for evaluation only).

#include <filesystem>

#include "nudge/core/rgbd_frame.hpp"

namespace nudge::sim {

class World;

/// Captures one sensor frame and the instance image and writes all five files. Files are staged
/// under temporary names and renamed at the end: an interrupted write leaves no scene.json.
void writeSceneDir(World& world, const std::filesystem::path& out);

/// The same for a frame captured earlier (the instance image is rendered now).
void writeSceneDir(World& world, const RgbdFrame& frame, const std::filesystem::path& out);

}  // namespace nudge::sim
