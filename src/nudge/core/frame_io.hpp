#pragma once
// Reading and writing the frame directory format of docs/architecture.md:
// color.png (8-bit RGB), depth.png (16-bit, depth_scale_m_per_unit, default 1 mm; 0 = invalid),
// camera.json (width, height, fx, fy, cx, cy, X_WC, depth_scale_m_per_unit). A directory may also
// hold a sequence NNNNNN-color.png / NNNNNN-depth.png with one camera.json (../shared/real).

#include <filesystem>
#include <string>
#include <vector>

#include "nudge/core/rgbd_frame.hpp"

namespace nudge {

/// The frame names in a directory: {""} for color.png/depth.png, else the sorted "NNNNNN" prefixes.
std::vector<std::string> listFrames(const std::filesystem::path& dir);

/// Loads one frame; `name` is "" (color.png) or a prefix "000003". Throws nudge::Error naming
/// the file and the problem (missing, unreadable, wrong type, size mismatch, bad camera.json).
RgbdFrame loadFrame(const std::filesystem::path& dir, const std::string& name = "");

/// Writes color.png, depth.png (mm) and camera.json to `dir` (created if needed). The files are
/// written under temporary names and renamed at the end, so a failed write leaves no frame that
/// looks complete.
void saveFrame(const RgbdFrame& frame, const std::filesystem::path& dir);

/// Writes camera.json alone.
void saveCameraJson(const CameraModel& camera, const Eigen::Isometry3d& X_WC,
                    const std::filesystem::path& file);

}  // namespace nudge
