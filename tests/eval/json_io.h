// JSON for the evaluator: nlohmann-json with insertion-ordered objects (metrics.json and
// eval.geojson stay stable and diff-friendly), plus status-returning read/parse/dump wrappers.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "absl/status/statusor.h"

namespace geoloc::eval {

using Json = nlohmann::ordered_json;

// A number, or null where JSON has none (NaN, infinities): a reader must never mistake a
// missing value for one.
Json JsonNumber(double v);

// Parses a complete JSON text. INVALID_ARGUMENT "<source>: <parser message with byte offset>".
absl::StatusOr<Json> ParseJson(const std::string& text, const std::string& source = "JSON");
// Reads and parses a file. NOT_FOUND when it does not exist.
absl::StatusOr<Json> ReadJsonFile(const std::string& path);

// Serialises with `indent` spaces (< 0: one line) and full double precision; invalid UTF-8
// in a string is replaced instead of throwing.
std::string DumpJson(const Json& j, int indent = 2);

}  // namespace geoloc::eval
