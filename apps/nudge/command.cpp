#include "command.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cstdio>

namespace nudge::cli {

Run registerScene(CLI::App& app);
Run registerHypotheses(CLI::App& app);
Run registerSegment(CLI::App& app);
Run registerSegmentRecorded(CLI::App& app);
Run registerComplete(CLI::App& app);
Run registerLearn(CLI::App& app);
Run registerRecognize(CLI::App& app);
Run registerEval(CLI::App& app);
Run registerDemo(CLI::App& app);

const std::vector<Register>& commands() {
  static const std::vector<Register> all = {registerDemo, registerScene, registerHypotheses, registerSegment, registerSegmentRecorded, registerComplete, registerLearn, registerRecognize,
                                                  registerEval};
  return all;
}

namespace {
// Initialized before main(): progress times count from the start of the process.
const std::chrono::steady_clock::time_point process_start = std::chrono::steady_clock::now();
}  // namespace

void progress(const std::string& stage, const std::string& message) {
  const double t =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - process_start).count();
  std::fprintf(stderr, "[%7.1f s] %s: %s\n", t, stage.c_str(), message.c_str());
}

QuietStdout::QuietStdout() {
  std::fflush(stdout);
  saved_fd_ = ::dup(STDOUT_FILENO);
  const int null_fd = ::open("/dev/null", O_WRONLY);
  if (saved_fd_ >= 0 && null_fd >= 0) ::dup2(null_fd, STDOUT_FILENO);
  if (null_fd >= 0) ::close(null_fd);
}

QuietStdout::~QuietStdout() {
  std::fflush(stdout);
  if (saved_fd_ >= 0) {
    ::dup2(saved_fd_, STDOUT_FILENO);
    ::close(saved_fd_);
  }
}

}  // namespace nudge::cli
