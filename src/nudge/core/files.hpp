#pragma once
// Small filesystem helpers: directories that must be writable, writes that never leave a
// half-written file under the final name.

#include <filesystem>
#include <functional>
#include <string>

namespace nudge {

/// Creates `dir` (and parents) and checks that a file can be created in it.
void ensureWritableDir(const std::filesystem::path& dir);

/// Calls write(tmp) with a temporary path next to `file`, then renames tmp to `file`.
/// On an exception the temporary file is removed and the exception propagates.
void writeAtomically(const std::filesystem::path& file,
                     const std::function<void(const std::filesystem::path&)>& write);

/// Whole file as a string; throws nudge::Error naming the file.
std::string readTextFile(const std::filesystem::path& file);

}  // namespace nudge
