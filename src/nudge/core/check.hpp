#pragma once
// Errors at API boundaries: throw with context, never print-and-abort (STYLE.md §10).
// The CLI turns a nudge::Error into one "error: ..." line and exit code 1.

#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace nudge {

/// The one exception type of nudge: a message that names the file, field or value at fault.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

namespace detail {
template <typename... Args>
[[noreturn]] void throwError(const char* condition, const char* file, int line, Args&&... args) {
  std::ostringstream os;
  (os << ... << std::forward<Args>(args));
  if (os.tellp() == 0) os << "internal check failed: " << condition << " (" << file << ":" << line << ")";
  throw Error(os.str());
}
}  // namespace detail

}  // namespace nudge

/// NUDGE_CHECK(cond, "message parts", value, ...): throws nudge::Error with the joined message.
#define NUDGE_CHECK(cond, ...)                                                    \
  do {                                                                            \
    if (!(cond)) ::nudge::detail::throwError(#cond, __FILE__, __LINE__, __VA_ARGS__); \
  } while (false)

/// NUDGE_FAIL("message parts", ...): unconditional throw.
#define NUDGE_FAIL(...) ::nudge::detail::throwError("", __FILE__, __LINE__, __VA_ARGS__)
