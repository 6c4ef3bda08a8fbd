#pragma once
// JSON files with errors that name the file and the field. Include only from .cpp files:
// nlohmann/json is a large header.

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "nudge/core/check.hpp"

namespace nudge {

using Json = nlohmann::json;

/// Parses a JSON file; throws nudge::Error "<file>: <reason>" when missing or malformed.
Json readJsonFile(const std::filesystem::path& file);

/// Writes `value` pretty-printed, via a temporary file and a rename.
void writeJsonFile(const std::filesystem::path& file, const Json& value);

/// The field `key` of object `j` converted to T; throws "<file>: field 'key' ..." when missing
/// or of the wrong type.
template <typename T>
T jsonField(const Json& j, const char* key, const std::filesystem::path& file) {
  NUDGE_CHECK(j.is_object(), file.string(), ": expected a JSON object");
  const auto it = j.find(key);
  NUDGE_CHECK(it != j.end(), file.string(), ": missing field '", key, "'");
  try {
    return it->template get<T>();
  } catch (const nlohmann::json::exception&) {
    NUDGE_FAIL(file.string(), ": field '", key, "' has the wrong type (", it->type_name(), ")");
  }
}

/// A finite number field.
double jsonNumber(const Json& j, const char* key, const std::filesystem::path& file);

}  // namespace nudge
