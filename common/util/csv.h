// RFC 4180 CSV: one reader and one writer for every comma-separated file of the project
// (flight directories, client results, simulator ground truth, evaluator inputs).
//
// Reading: fields may be quoted ("a, ""b""" -> a, "b"), quoted fields may hold commas, quotes
// and line breaks; records end at LF, CRLF or CR. Unquoted fields and the space around quoted
// ones are trimmed of ASCII whitespace (so "t, roll_deg" names the column roll_deg). Blank lines
// are skipped, and so are lines starting with '#' when CsvReadOptions::comments is set. Every
// error names the source and the 1-based line the record starts on ("attitude.csv:2: ...").
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace geoloc {

struct CsvReadOptions {
  // Skip records whose first non-blank character is '#' (outside quotes).
  bool comments = false;
  // Rows shorter than the header are padded with empty cells instead of being an error.
  bool pad_short_rows = false;
};

struct CsvRecord {
  int line = 0;  // 1-based line of the record's first character
  std::vector<std::string> fields;
};

// Splits `text` into records. `source` (a file name) prefixes error messages. INVALID_ARGUMENT
// on an unterminated quote or text between a closing quote and the next separator.
absl::StatusOr<std::vector<CsvRecord>> ParseCsvRecords(absl::string_view text,
                                                       const std::string& source,
                                                       const CsvReadOptions& options = {});

// "source:line: " prefix for error messages.
std::string CsvWhere(const std::string& source, int line);

// Field parsers whose errors read "<where>column <column>: 'x' is not a finite number".
absl::StatusOr<double> ParseCsvDouble(absl::string_view field, absl::string_view column,
                                      const std::string& where);
absl::StatusOr<uint64_t> ParseCsvUint64(absl::string_view field, absl::string_view column,
                                        const std::string& where);
absl::StatusOr<int64_t> ParseCsvInt64(absl::string_view field, absl::string_view column,
                                      const std::string& where);

// A CSV file whose first record is the header; cells are addressed by column name.
class CsvTable {
 public:
  // INVALID_ARGUMENT when the text has no header, a duplicate or empty column name, a row
  // with more cells than the header, or (without pad_short_rows) fewer.
  static absl::StatusOr<CsvTable> Parse(absl::string_view text, const std::string& source,
                                        const CsvReadOptions& options = {});
  // NOT_FOUND when `path` does not exist; errors name `path`.
  static absl::StatusOr<CsvTable> Read(const std::string& path, const CsvReadOptions& options = {});

  const std::string& source() const { return source_; }
  const std::vector<std::string>& header() const { return header_; }
  int header_line() const { return header_line_; }
  size_t num_rows() const { return rows_.size(); }
  bool HasColumn(absl::string_view name) const;
  std::optional<size_t> ColumnIndex(absl::string_view name) const;
  // INVALID_ARGUMENT "source:line: missing column 'x' (header 'a,b')" for the first absent one.
  absl::Status RequireColumns(const std::vector<std::string>& names) const;

  int line(size_t row) const { return rows_[row].line; }
  // "source:line: " of a data row.
  std::string Where(size_t row) const { return CsvWhere(source_, line(row)); }
  const std::vector<std::string>& fields(size_t row) const { return rows_[row].fields; }
  // The cell, "" when the column is absent.
  const std::string& Cell(size_t row, absl::string_view column) const;

  // Typed cells; errors name source, line and column (an absent column is an error too).
  absl::StatusOr<double> Double(size_t row, absl::string_view column) const;
  absl::StatusOr<uint64_t> Uint64(size_t row, absl::string_view column) const;
  absl::StatusOr<int64_t> Int64(size_t row, absl::string_view column) const;
  // nullopt for an empty cell or an absent column; an error only for a malformed value.
  absl::StatusOr<std::optional<double>> OptionalDouble(size_t row, absl::string_view column) const;

 private:
  absl::StatusOr<std::string> RequiredCell(size_t row, absl::string_view column) const;

  std::string source_;
  std::vector<std::string> header_;
  int header_line_ = 0;
  std::unordered_map<std::string, size_t> index_;
  std::vector<CsvRecord> rows_;
};

// One field as RFC 4180 wants it: quoted (quotes doubled) when it holds a comma, a quote, a
// line break or leading/trailing whitespace (which the reader would otherwise trim).
std::string CsvEscape(absl::string_view field);
// A record: escaped fields joined by commas, ending in "\n".
std::string CsvLine(const std::vector<std::string>& fields);

// Builds a CSV text: a header, then rows that must have the header's width.
class CsvWriter {
 public:
  explicit CsvWriter(std::vector<std::string> header);
  // Appends a row (fields are escaped here). INVALID_ARGUMENT, writing nothing, when its width
  // differs from the header's: a ragged file would be misread by every reader.
  absl::Status AddRow(const std::vector<std::string>& fields);
  const std::string& str() const { return text_; }
  size_t num_columns() const { return width_; }

 private:
  size_t width_;
  std::string text_;
};

// Writes `text` to `path` (binary, truncating). INTERNAL naming the path on failure.
absl::Status WriteTextFile(const std::string& path, absl::string_view text);
// Reads a whole file. NOT_FOUND "path: no such file"; INVALID_ARGUMENT when unreadable.
absl::StatusOr<std::string> ReadTextFile(const std::string& path);

}  // namespace geoloc
