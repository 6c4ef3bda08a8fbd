#pragma once
// JSON files with errors that name the file and the field. Include only from .cpp files:
// nlohmann/json is a large header.

#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <type_traits>
#include <utility>
#include <cstdint>

#include "nudge/core/check.hpp"

namespace nudge {

using Json = nlohmann::json;

/// Parses a JSON file; throws nudge::Error "<file>: <reason>" when missing or malformed.
Json readJsonFile(const std::filesystem::path& file);

/// Writes `value` pretty-printed, via a temporary file and a rename.
void writeJsonFile(const std::filesystem::path& file, const Json& value);

/// The field `key` of object `j` converted to T; throws "<file>: field 'key' ..." when missing
/// or of the wrong type. An integral T needs a JSON integer within T's range (a float such as
/// 1e30 converted to int would be undefined behaviour; a too large integer would wrap).
template <typename T>
T jsonField(const Json& j, const char* key, const std::filesystem::path& file) {
  NUDGE_CHECK(j.is_object(), file.string(), ": expected a JSON object");
  const auto it = j.find(key);
  NUDGE_CHECK(it != j.end(), file.string(), ": missing field '", key, "'");
  if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
    NUDGE_CHECK(it->is_number_integer(), file.string(), ": field '", key,
                "' must be an integer, not ", it->type_name());
    const bool fits = it->is_number_unsigned()
                          ? it->template get<std::uint64_t>() <=
                                static_cast<std::uint64_t>(std::numeric_limits<T>::max())
                          : std::in_range<T>(it->template get<std::int64_t>());
    NUDGE_CHECK(fits, file.string(), ": field '", key, "' is out of range");
    return static_cast<T>(it->is_number_unsigned()
                              ? static_cast<T>(it->template get<std::uint64_t>())
                              : static_cast<T>(it->template get<std::int64_t>()));
  }
  try {
    return it->template get<T>();
  } catch (const nlohmann::json::exception&) {
    NUDGE_FAIL(file.string(), ": field '", key, "' has the wrong type (", it->type_name(), ")");
  }
}

/// A finite number field.
double jsonNumber(const Json& j, const char* key, const std::filesystem::path& file);

}  // namespace nudge
