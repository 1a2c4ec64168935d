// Line-oriented text for the flight directory reader: whole files and whitespace-separated TUM
// files with file:line errors. Comma-separated files go through common/util/csv.h.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace geoloc {

struct TextRow {
  int line = 0;                       // 1-based line number in the file
  std::vector<std::string> fields;    // trimmed
};

// Whole file as bytes. NOT_FOUND if it does not exist, INVALID_ARGUMENT if unreadable.
absl::StatusOr<std::string> ReadFileBytes(const std::string& path);

// Rows of a whitespace-separated file ('#' lines and blank lines skipped), each with between
// `min_fields` and `max_fields` fields.
absl::StatusOr<std::vector<TextRow>> ReadWhitespaceTable(const std::string& path,
                                                         size_t min_fields, size_t max_fields);

// "path:line: " prefix for error messages.
std::string Where(const std::string& path, int line);

}  // namespace geoloc
