#pragma once
// A scratch directory for one test (or fixture): created empty as
// <temp>/nudge-<tag>-<pid>, removed with everything in it when the object goes out of scope,
// so that a test run leaves nothing behind in /tmp.

#include <unistd.h>

#include <filesystem>
#include <string>
#include <system_error>

namespace nudge::test {

class TempDir {
 public:
  explicit TempDir(const std::string& tag)
      : path_(std::filesystem::temp_directory_path() /
              ("nudge-" + tag + "-" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ignored;  // a destructor must not throw; a leftover is harmless
    std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace nudge::test
