// ReadCsvRows on the project's RFC 4180 reader.
#include "tests/integration/csv_rows.h"

#include "common/util/csv.h"
#include "gtest/gtest.h"

namespace geoloc::testing {

std::vector<CsvRow> ReadCsvRows(const std::string& path) {
  absl::StatusOr<CsvTable> table = CsvTable::Read(path);
  std::vector<CsvRow> rows;
  if (!table.ok()) {
    ADD_FAILURE() << table.status();
    return rows;
  }
  for (size_t r = 0; r < table->num_rows(); ++r) {
    CsvRow row;
    for (size_t c = 0; c < table->header().size(); ++c) {
      row[table->header()[c]] = table->fields(r)[c];
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

}  // namespace geoloc::testing
