// Whole-file and whitespace-table reading with file:line errors.
#include "client/text_table.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/util/csv.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace geoloc {
namespace {

// Lines of a text file without their '\n' / '\r\n'.
absl::StatusOr<std::vector<std::string>> ReadLines(const std::string& path) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  std::vector<std::string> lines = absl::StrSplit(*bytes, '\n');
  if (!lines.empty() && lines.back().empty()) lines.pop_back();
  for (std::string& line : lines) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
  }
  return lines;
}

bool IsSkipped(absl::string_view line) {
  const absl::string_view t = absl::StripAsciiWhitespace(line);
  return t.empty() || t.front() == '#';
}

}  // namespace

std::string Where(const std::string& path, int line) { return absl::StrCat(path, ":", line, ": "); }

absl::StatusOr<std::string> ReadFileBytes(const std::string& path) {
  return ReadTextFile(path);  // common/util: binary-safe, NOT_FOUND for a missing file
}

absl::StatusOr<std::vector<TextRow>> ReadWhitespaceTable(const std::string& path,
                                                         size_t min_fields, size_t max_fields) {
  absl::StatusOr<std::vector<std::string>> lines = ReadLines(path);
  if (!lines.ok()) return lines.status();
  std::vector<TextRow> rows;
  for (size_t i = 0; i < lines->size(); ++i) {
    const std::string& line = (*lines)[i];
    const int line_no = static_cast<int>(i) + 1;
    if (IsSkipped(line)) continue;
    std::vector<std::string> fields =
        absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    if (fields.size() < min_fields || fields.size() > max_fields) {
      return absl::InvalidArgumentError(
          absl::StrCat(Where(path, line_no), "expected ", min_fields,
                       min_fields == max_fields ? "" : absl::StrCat(" to ", max_fields),
                       " whitespace-separated columns, got ", fields.size()));
    }
    rows.push_back({line_no, std::move(fields)});
  }
  return rows;
}

}  // namespace geoloc
