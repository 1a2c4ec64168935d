// ReadCsvRows: header line, then one row per non-empty line.
#include "tests/integration/csv_rows.h"

#include <fstream>

#include "absl/strings/str_split.h"

namespace geoloc::testing {

std::vector<CsvRow> ReadCsvRows(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::vector<CsvRow> rows;
  if (!std::getline(in, line)) return rows;
  const std::vector<std::string> header = absl::StrSplit(line, ',');
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    const std::vector<std::string> fields =
        absl::StrSplit(line, absl::MaxSplits(',', header.size() - 1));
    CsvRow row;
    for (size_t i = 0; i < header.size() && i < fields.size(); ++i) row[header[i]] = fields[i];
    rows.push_back(std::move(row));
  }
  return rows;
}

}  // namespace geoloc::testing
