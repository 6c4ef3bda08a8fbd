#pragma once
// Every subcommand of the nudge CLI registers itself here: it adds a CLI11 subcommand with its
// options and a callback. main.cpp turns exceptions into one "error: ..." line (exit 1) and
// usage errors into exit 2, as docs/architecture.md's CLI contract says.

#include <CLI/CLI.hpp>
#include <chrono>
#include <functional>
#include <string>
#include <vector>

namespace nudge::cli {

/// The callback a subcommand runs after parsing; returns the process exit code.
using Run = std::function<int()>;

/// Adds the subcommand to `app` and returns the callback to run when it was selected.
using Register = std::function<Run(CLI::App& app)>;

/// All subcommands, in the order `nudge --help` lists them.
const std::vector<Register>& commands();

/// Progress on stderr: "[ 12.3 s] stage: message".
void progress(const std::string& stage, const std::string& message);

/// While alive, the process's stdout (fd 1) goes to /dev/null: for library code that prints
/// where it should not (PCL's Poisson reconstruction writes "Vertex pair not in list" lines to
/// stdout, which holds the CLI's one summary line). Not for use while other threads print.
class QuietStdout {
 public:
  QuietStdout();
  ~QuietStdout();
  QuietStdout(const QuietStdout&) = delete;
  QuietStdout& operator=(const QuietStdout&) = delete;

 private:
  int saved_fd_ = -1;
};

}  // namespace nudge::cli
