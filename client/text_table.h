// Line-oriented text tables for the flight directory reader: comma-separated files with a
// fixed header, whitespace-separated TUM files, and field parsers whose errors name the
// file, line and column ("vo.csv:12: column tx: 'abc' is not a finite number").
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

// Data rows of a comma-separated file whose first non-blank, non-'#' line must equal
// `header` (fields trimmed). Every data row must have header.size() fields.
absl::StatusOr<std::vector<TextRow>> ReadCsvTable(const std::string& path,
                                                  const std::vector<std::string>& header);

// Rows of a whitespace-separated file ('#' lines and blank lines skipped), each with between
// `min_fields` and `max_fields` fields.
absl::StatusOr<std::vector<TextRow>> ReadWhitespaceTable(const std::string& path,
                                                         size_t min_fields, size_t max_fields);

// "path:line: " prefix for error messages.
std::string Where(const std::string& path, int line);

// Field parsers; `where` is Where(path, line), `column` the column name.
absl::StatusOr<double> ParseFiniteDouble(absl::string_view field, absl::string_view column,
                                         const std::string& where);
absl::StatusOr<uint64_t> ParseUint64(absl::string_view field, absl::string_view column,
                                     const std::string& where);

}  // namespace geoloc
