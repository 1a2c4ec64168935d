// CsvTable: RFC 4180 reader.
#include "tests/eval/csv_table.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/ascii.h"
#include "absl/strings/str_format.h"

namespace geoloc::eval {
namespace {

// Splits text into records of cells; quotes may span newlines.
absl::StatusOr<std::vector<std::vector<std::string>>> SplitRecords(const std::string& text) {
  std::vector<std::vector<std::string>> records;
  std::vector<std::string> record;
  std::string cell;
  bool in_quotes = false;
  bool any_in_record = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_quotes) {
      if (c == '"') {
        if (i + 1 < text.size() && text[i + 1] == '"') {
          cell.push_back('"');
          ++i;
        } else {
          in_quotes = false;
        }
      } else {
        cell.push_back(c);
      }
      continue;
    }
    if (c == '"') {
      in_quotes = true;
      any_in_record = true;
    } else if (c == ',') {
      record.push_back(std::move(cell));
      cell.clear();
      any_in_record = true;
    } else if (c == '\n' || c == '\r') {
      if (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ++i;
      if (any_in_record || !cell.empty()) {
        record.push_back(std::move(cell));
        records.push_back(std::move(record));
      }
      record.clear();
      cell.clear();
      any_in_record = false;
    } else {
      cell.push_back(c);
      any_in_record = true;
    }
  }
  if (in_quotes) return absl::InvalidArgumentError("CSV: unterminated quoted cell");
  if (any_in_record || !cell.empty()) {
    record.push_back(std::move(cell));
    records.push_back(std::move(record));
  }
  return records;
}

}  // namespace

absl::StatusOr<CsvTable> CsvTable::Parse(const std::string& text) {
  auto records = SplitRecords(text);
  if (!records.ok()) return records.status();
  CsvTable table;
  bool have_header = false;
  for (auto& record : *records) {
    for (auto& cell : record) cell = std::string(absl::StripAsciiWhitespace(cell));
    if (!have_header) {
      if (record.size() == 1 && record[0].empty()) continue;
      table.header_ = record;
      for (size_t i = 0; i < record.size(); ++i) table.index_.emplace(record[i], i);
      have_header = true;
      continue;
    }
    if (record.size() == 1 && record[0].empty()) continue;
    if (record.size() > table.header_.size()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("CSV: data row %d has %d cells, header has %d", table.rows_.size() + 1,
                          record.size(), table.header_.size()));
    }
    record.resize(table.header_.size());
    table.rows_.push_back(std::move(record));
  }
  if (!have_header) return absl::InvalidArgumentError("CSV: no header line");
  return table;
}

absl::StatusOr<CsvTable> CsvTable::Read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError("cannot open " + path);
  std::stringstream buffer;
  buffer << in.rdbuf();
  auto table = Parse(buffer.str());
  if (!table.ok()) {
    return absl::InvalidArgumentError(path + ": " + std::string(table.status().message()));
  }
  return table;
}

const std::string& CsvTable::Cell(size_t row, const std::string& column) const {
  static const std::string kEmpty;
  auto it = index_.find(column);
  if (it == index_.end() || row >= rows_.size()) return kEmpty;
  return rows_[row][it->second];
}

std::optional<double> CsvTable::Number(size_t row, const std::string& column) const {
  const std::string& cell = Cell(row, column);
  if (cell.empty()) return std::nullopt;
  char* end = nullptr;
  const double v = std::strtod(cell.c_str(), &end);
  if (end != cell.c_str() + cell.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

absl::Status CsvTable::RequireColumns(const std::vector<std::string>& columns,
                                      const std::string& file_name) const {
  for (const auto& column : columns) {
    if (!HasColumn(column)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: missing column '%s'", file_name, column));
    }
  }
  return absl::OkStatus();
}

std::optional<bool> ParseBool(const std::string& cell) {
  const std::string v = absl::AsciiStrToLower(absl::StripAsciiWhitespace(cell));
  if (v == "1" || v == "true" || v == "yes" || v == "y") return true;
  if (v == "0" || v == "false" || v == "no" || v == "n") return false;
  return std::nullopt;
}

bool FileExists(const std::string& path) {
  std::error_code ec;
  return std::filesystem::is_regular_file(path, ec);
}

}  // namespace geoloc::eval
