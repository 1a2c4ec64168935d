// Test-only helpers: a strict JSON parse (nlohmann-json; duplicate keys, which nlohmann would
// silently collapse, are an error) so the client's tests can check that summary.json /
// results.geojson are valid JSON and inspect them. Not linked into the client library.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace geoloc::testing {

// Parses `text` in full; nullopt (with *error) on a syntax error, trailing garbage or a key
// repeated within one object.
inline std::optional<nlohmann::json> ParseStrictJson(const std::string& text,
                                                     std::string* error = nullptr) {
  std::vector<std::set<std::string>> keys;  // one set per open object
  std::string duplicate;
  const nlohmann::json::parser_callback_t check = [&](int, nlohmann::json::parse_event_t event,
                                                      nlohmann::json& parsed) {
    using Event = nlohmann::json::parse_event_t;
    if (event == Event::object_start) keys.emplace_back();
    if (event == Event::object_end && !keys.empty()) keys.pop_back();
    if (event == Event::key && !keys.empty() &&
        !keys.back().insert(parsed.get<std::string>()).second && duplicate.empty()) {
      duplicate = parsed.get<std::string>();
    }
    return true;
  };
  try {
    nlohmann::json value = nlohmann::json::parse(text, check);
    if (!duplicate.empty()) {
      if (error) *error = "duplicate key '" + duplicate + "'";
      return std::nullopt;
    }
    return value;
  } catch (const nlohmann::json::parse_error& e) {
    if (error) *error = e.what();
    return std::nullopt;
  }
}

}  // namespace geoloc::testing
