// Text table reading and field parsing with file:line errors.
#include "client/text_table.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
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

std::vector<std::string> SplitComma(absl::string_view line) {
  std::vector<std::string> fields = absl::StrSplit(line, ',');
  for (std::string& f : fields) absl::StripAsciiWhitespace(&f);
  return fields;
}

}  // namespace

std::string Where(const std::string& path, int line) { return absl::StrCat(path, ":", line, ": "); }

absl::StatusOr<std::string> ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) {
      return absl::NotFoundError(absl::StrCat(path, ": no such file"));
    }
    return absl::InvalidArgumentError(absl::StrCat(path, ": cannot open for reading"));
  }
  std::ostringstream out;
  out << in.rdbuf();
  if (in.bad()) return absl::InvalidArgumentError(absl::StrCat("error reading ", path));
  return out.str();
}

absl::StatusOr<std::vector<TextRow>> ReadCsvTable(const std::string& path,
                                                  const std::vector<std::string>& header) {
  absl::StatusOr<std::vector<std::string>> lines = ReadLines(path);
  if (!lines.ok()) return lines.status();
  std::vector<TextRow> rows;
  bool have_header = false;
  for (size_t i = 0; i < lines->size(); ++i) {
    const std::string& line = (*lines)[i];
    const int line_no = static_cast<int>(i) + 1;
    if (IsSkipped(line)) continue;
    std::vector<std::string> fields = SplitComma(line);
    if (!have_header) {
      if (fields != header) {
        return absl::InvalidArgumentError(absl::StrCat(
            Where(path, line_no), "expected header '", absl::StrJoin(header, ","), "', got '",
            absl::StripAsciiWhitespace(line), "'"));
      }
      have_header = true;
      continue;
    }
    if (fields.size() != header.size()) {
      return absl::InvalidArgumentError(absl::StrCat(Where(path, line_no), "expected ",
                                                     header.size(), " columns, got ",
                                                     fields.size()));
    }
    rows.push_back({line_no, std::move(fields)});
  }
  if (!have_header) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": empty file, expected header '",
                                                   absl::StrJoin(header, ","), "'"));
  }
  return rows;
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

absl::StatusOr<double> ParseFiniteDouble(absl::string_view field, absl::string_view column,
                                         const std::string& where) {
  double value = 0;
  if (field.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(where, "column ", column, ": empty value"));
  }
  if (!absl::SimpleAtod(field, &value) || !std::isfinite(value)) {
    return absl::InvalidArgumentError(
        absl::StrCat(where, "column ", column, ": '", field, "' is not a finite number"));
  }
  return value;
}

absl::StatusOr<uint64_t> ParseUint64(absl::string_view field, absl::string_view column,
                                     const std::string& where) {
  uint64_t value = 0;
  if (field.empty() || field.front() == '-' || !absl::SimpleAtoi(field, &value)) {
    return absl::InvalidArgumentError(absl::StrCat(
        where, "column ", column, ": '", field, "' is not a non-negative integer"));
  }
  return value;
}

}  // namespace geoloc
