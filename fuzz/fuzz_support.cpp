#include "fuzz_support.hpp"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <system_error>

namespace nudge::fuzz {
namespace fs = std::filesystem;

namespace {

fs::path makeScratchDir() {
  std::string tmpl = (fs::temp_directory_path() / "nudge-fuzz-XXXXXX").string();
  if (::mkdtemp(tmpl.data()) == nullptr) {
    std::perror("nudge-fuzz: mkdtemp");
    std::abort();
  }
  return tmpl;
}

void removeScratchDir() {
  std::error_code ec;
  fs::remove_all(scratchDir(), ec);
}

}  // namespace

const fs::path& scratchDir() {
  static const fs::path dir = [] {
    fs::path d = makeScratchDir();
    std::atexit(removeScratchDir);
    return d;
  }();
  return dir;
}

fs::path freshDir(const std::string& name) {
  const fs::path dir = scratchDir() / name;
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(dir, ec);
  if (ec) finding("harness", "cannot create " + dir.string() + ": " + ec.message());
  return dir;
}

void writeFile(const fs::path& file, std::string_view bytes) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out.good()) finding("harness", "cannot write " + file.string());
}

std::string readFile(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in.good()) finding("harness", "cannot read " + file.string());
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void finding(const char* what, const std::string& detail) {
  std::fprintf(stderr, "nudge-fuzz finding (%s): %s\n", what, detail.c_str());
  std::fflush(stderr);
  std::abort();
}

bool isKnownFinding(const std::string& detail) {
  static const std::vector<std::string> known = [] {
    std::vector<std::string> out;
    const char* env = std::getenv("NUDGE_FUZZ_KNOWN");
    std::string_view list = env != nullptr ? env : "";
    while (!list.empty()) {
      const std::size_t bar = list.find('|');
      if (bar != 0) out.emplace_back(list.substr(0, bar));
      list = bar == std::string_view::npos ? std::string_view() : list.substr(bar + 1);
    }
    return out;
  }();
  for (const std::string& k : known) {
    if (detail.find(k) != std::string::npos) return true;
  }
  return false;
}

void checkErrorMessage(const char* what, const char* message) {
  const std::string_view m = message;
  // NUDGE_FUZZ_VERBOSE=1 prints every accepted error, to see what a corpus input exercises.
  static const bool verbose = std::getenv("NUDGE_FUZZ_VERBOSE") != nullptr;
  if (verbose) std::fprintf(stderr, "nudge-fuzz: %s: error: %s\n", what, message);
  if (m.empty()) finding(what, "nudge::Error with an empty message");
  // Line breaks are allowed: the CLI prints the message through oneLine() (apps/nudge/main.cpp),
  // which turns '\n' and '\r' into blanks, so the user still sees one `error:` line.
  if (m.find(scratchDir().string()) == std::string_view::npos) {
    const std::string detail = "nudge::Error message names no input file: " + std::string(m);
    if (!isKnownFinding(detail)) finding(what, detail);
  }
}

}  // namespace nudge::fuzz

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  namespace fs = std::filesystem;
  if (const char* out = std::getenv("NUDGE_FUZZ_WRITE_SEEDS"); out != nullptr && *out != '\0') {
    fs::create_directories(out);
    for (const auto& [name, bytes] : nudge::fuzz::seeds()) {
      nudge::fuzz::writeFile(fs::path(out) / name, bytes);
    }
    std::printf("nudge-fuzz: wrote %zu seeds to %s\n", nudge::fuzz::seeds().size(), out);
    std::exit(0);
  }
  nudge::fuzz::setUp();
  return 0;
}
