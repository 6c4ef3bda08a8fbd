#pragma once
// Runs the nudge binary (compile definition NUDGE_CLI) in tests and inspects its output.

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace nudge::test {

struct CliRun {
  int code = -1;
  std::string out;  ///< stdout and stderr together
};

/// `nudge <args>` through the shell; returns the exit code and everything it printed.
inline CliRun runNudge(const std::string& args) {
  const std::string cmd = std::string(NUDGE_CLI) + " " + args + " 2>&1";
  CliRun r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf{};
  while (fgets(buf.data(), buf.size(), p)) r.out += buf.data();
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

/// Lines starting with "error: " (progress lines on stderr may precede the error).
inline int errorLines(const std::string& s) {
  int n = 0;
  size_t pos = 0;
  while (pos < s.size()) {
    if (s.compare(pos, 7, "error: ") == 0) ++n;
    pos = s.find('\n', pos);
    if (pos == std::string::npos) break;
    ++pos;
  }
  return n;
}

inline std::string lastLine(std::string s) {
  while (!s.empty() && s.back() == '\n') s.pop_back();
  const size_t nl = s.rfind('\n');
  return s.substr(nl == std::string::npos ? 0 : nl + 1);
}

}  // namespace nudge::test
