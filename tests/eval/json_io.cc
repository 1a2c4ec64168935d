// nlohmann-json wrappers of the evaluator (see json_io.h).
#include "tests/eval/json_io.h"

#include <cmath>

#include "common/util/csv.h"

namespace geoloc::eval {

Json JsonNumber(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

absl::StatusOr<Json> ParseJson(const std::string& text, const std::string& source) {
  try {
    return Json::parse(text);
  } catch (const Json::parse_error& e) {
    return absl::InvalidArgumentError(source + ": " + e.what());
  }
}

absl::StatusOr<Json> ReadJsonFile(const std::string& path) {
  absl::StatusOr<std::string> text = ReadTextFile(path);
  if (!text.ok()) return text.status();
  return ParseJson(*text, path);
}

std::string DumpJson(const Json& j, int indent) {
  return j.dump(indent, ' ', false, Json::error_handler_t::replace);
}

}  // namespace geoloc::eval
