#include "command.hpp"

#include <cstdio>

namespace nudge::cli {

Run registerScene(CLI::App& app);
Run registerHypotheses(CLI::App& app);
Run registerSegment(CLI::App& app);
Run registerComplete(CLI::App& app);
Run registerEval(CLI::App& app);

const std::vector<Register>& commands() {
  static const std::vector<Register> all = {registerScene, registerHypotheses, registerSegment, registerComplete,
                                                  registerEval};
  return all;
}

void progress(const std::string& stage, const std::string& message) {
  static const auto start = std::chrono::steady_clock::now();
  const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::fprintf(stderr, "[%7.1f s] %s: %s\n", t, stage.c_str(), message.c_str());
}

}  // namespace nudge::cli
