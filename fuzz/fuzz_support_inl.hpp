#pragma once
// Template part of fuzz_support.hpp.

#include <exception>
#include <typeinfo>

#include "nudge/core/check.hpp"

namespace nudge::fuzz {

template <typename F>
bool expectLoadOrError(const char* what, F&& load) {
  try {
    load();
    return true;
  } catch (const nudge::Error& e) {
    checkErrorMessage(what, e.what());
  } catch (const std::exception& e) {
    const std::string detail = std::string("exception of type ") + typeid(e).name() +
                               " escaped instead of nudge::Error: " + e.what();
    if (!isKnownFinding(detail)) finding(what, detail);
  } catch (...) {
    finding(what, "an exception of unknown type escaped instead of nudge::Error");
  }
  return false;
}

}  // namespace nudge::fuzz
