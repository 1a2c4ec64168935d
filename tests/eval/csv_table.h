// A header-addressed CSV table (RFC 4180 quoting, comma separated) for the evaluator's inputs.
// Cells are kept as strings; typed accessors say explicitly when a cell is empty or malformed,
// so "no value" (e.g. position of a NOT_INITIALIZED pose) is never read as zero.
#pragma once

#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "absl/status/statusor.h"

namespace geoloc::eval {

class CsvTable {
 public:
  // Parses CSV text whose first non-empty line is the header. INVALID_ARGUMENT on an
  // unterminated quote or a row with more cells than the header (short rows are padded).
  static absl::StatusOr<CsvTable> Parse(const std::string& text);
  // Reads a file; NOT_FOUND when it does not exist or cannot be opened.
  static absl::StatusOr<CsvTable> Read(const std::string& path);

  size_t num_rows() const { return rows_.size(); }
  const std::vector<std::string>& header() const { return header_; }
  bool HasColumn(const std::string& name) const { return index_.count(name) > 0; }
  // Cell text (trimmed of surrounding spaces), "" for a missing column.
  const std::string& Cell(size_t row, const std::string& column) const;
  // The cell as a finite double, std::nullopt when empty, absent or not a number.
  std::optional<double> Number(size_t row, const std::string& column) const;
  // INVALID_ARGUMENT naming the first column of `columns` that the header lacks.
  absl::Status RequireColumns(const std::vector<std::string>& columns,
                              const std::string& file_name) const;

 private:
  std::vector<std::string> header_;
  std::unordered_map<std::string, size_t> index_;
  std::vector<std::vector<std::string>> rows_;
};

// Parses a boolean cell: 1/true/yes -> true, 0/false/no -> false, else std::nullopt.
std::optional<bool> ParseBool(const std::string& cell);

// Whether a file exists and is a regular file.
bool FileExists(const std::string& path);

}  // namespace geoloc::eval
