#pragma once
// Where tests find ../shared (assets and real frames) and the nudge binary.

#include <filesystem>

namespace nudge::test {

inline std::filesystem::path sharedDir() { return NUDGE_SHARED_DIR; }
inline std::filesystem::path ycbDir() { return sharedDir() / "assets" / "ycb"; }
inline std::filesystem::path realDir() { return sharedDir() / "real"; }

}  // namespace nudge::test
