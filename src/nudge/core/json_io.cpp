#include "nudge/core/json_io.hpp"

#include <cmath>
#include <fstream>

#include "nudge/core/files.hpp"

namespace nudge {
namespace fs = std::filesystem;

Json readJsonFile(const fs::path& file) {
  NUDGE_CHECK(fs::is_regular_file(file), file.string(), ": file not found");
  const std::string text = readTextFile(file);
  try {
    return Json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    NUDGE_FAIL(file.string(), ": invalid JSON at byte ", e.byte);
  } catch (const nlohmann::json::exception&) {
    // e.g. out_of_range 406: a number beyond double's range (1e400).
    NUDGE_FAIL(file.string(), ": invalid JSON (a number out of range)");
  }
}

void writeJsonFile(const fs::path& file, const Json& value) {
  writeAtomically(file, [&](const fs::path& tmp) {
    std::ofstream out(tmp);
    NUDGE_CHECK(out.good(), file.string(), ": cannot open for writing");
    out << value.dump(2) << '\n';
    NUDGE_CHECK(out.good(), file.string(), ": write failed");
  });
}

double jsonNumber(const Json& j, const char* key, const fs::path& file) {
  NUDGE_CHECK(j.is_object(), file.string(), ": expected a JSON object");
  const auto it = j.find(key);
  NUDGE_CHECK(it != j.end(), file.string(), ": missing field '", key, "'");
  NUDGE_CHECK(it->is_number(), file.string(), ": field '", key, "' must be a number, not ",
              it->type_name());
  const double v = it->get<double>();
  NUDGE_CHECK(std::isfinite(v), file.string(), ": field '", key, "' is not finite");
  return v;
}

}  // namespace nudge
