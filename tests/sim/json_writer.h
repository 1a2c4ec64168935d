// world.json and flight.json: nlohmann-json values with insertion-ordered keys (the files are
// deterministic and diff-friendly), numbers at full double precision. DumpJson pretty-prints the
// outer levels and writes deeper values on one line, so long arrays of polygons stay readable.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace geoloc::sim {

using Json = nlohmann::ordered_json;

namespace json_internal {

inline void Dump(const Json& j, int depth, int pretty_depth, std::string& out) {
  const bool expand = (j.is_object() || j.is_array()) && !j.empty() && depth < pretty_depth;
  if (!expand) {
    out += j.dump(-1, ' ', false, Json::error_handler_t::replace);
    return;
  }
  out += j.is_object() ? '{' : '[';
  const std::string pad(2 * (depth + 1), ' ');
  for (auto it = j.begin(); it != j.end(); ++it) {
    out += it == j.begin() ? "\n" : ",\n";
    out += pad;
    if (j.is_object()) out += Json(it.key()).dump() + ": ";
    Dump(*it, depth + 1, pretty_depth, out);
  }
  out += "\n" + std::string(2 * depth, ' ') + (j.is_object() ? '}' : ']');
}

}  // namespace json_internal

// Nesting deeper than `pretty_depth` is written on one line; ends with a newline.
inline std::string DumpJson(const Json& j, int pretty_depth = 2) {
  std::string out;
  json_internal::Dump(j, 0, pretty_depth, out);
  return out + "\n";
}

}  // namespace geoloc::sim
