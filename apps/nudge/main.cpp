// nudge: discover, segment, model and grasp unknown objects by pushing them.

#include <malloc.h>

#include <cstdio>
#include <iostream>

#include "command.hpp"
#include "nudge/core/check.hpp"

namespace {

/// The message on one printable line: line breaks become spaces, other control bytes (which a
/// broken input file may hold and an error may quote) become \xNN.
std::string oneLine(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (const char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '\n' || c == '\r' || c == '\t') {
      out += ' ';
    } else if (u < 0x20 || u == 0x7f) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02x", u);
      out += hex;
    } else {
      out += c;
    }
  }
  while (!out.empty() && out.back() == ' ') out.pop_back();
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  // Per-frame pipelines allocate and free multi-megabyte buffers; glibc would hand each one back
  // to the kernel and fault its pages in again on the next frame (measured: 58 ms instead of
  // 16 ms for cloud + normals at 640x480). Keep freed memory in the process instead.
  mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);  // glibc's upper limit on 64-bit
  mallopt(M_TRIM_THRESHOLD, 512 * 1024 * 1024);
  CLI::App app{"nudge: segmentation, shape completion and reactive grasping of unknown objects "
               "by physical interaction (Schiebener's thesis, reproduced in a MuJoCo world)",
               "nudge"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "nudge 0.1.0");
  app.failure_message([](const CLI::App*, const CLI::Error& e) {
    return "error: " + oneLine(e.what()) + " (see --help)\n";
  });

  std::vector<std::pair<CLI::App*, nudge::cli::Run>> runs;
  for (const auto& reg : nudge::cli::commands()) {
    const size_t before = app.get_subcommands({}).size();
    nudge::cli::Run run = reg(app);
    const auto subs = app.get_subcommands({});
    if (subs.size() > before) runs.emplace_back(subs.back(), std::move(run));
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }

  try {
    for (auto& [sub, run] : runs)
      if (sub->parsed()) return run();
  } catch (const nudge::Error& e) {
    std::cerr << "error: " << oneLine(e.what()) << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "error: " << oneLine(e.what()) << "\n";
    return 1;
  }
  return 2;
}
