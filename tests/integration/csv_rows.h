// Test helper: reads the CSV files the client and the simulator write (RFC 4180, via
// common/util/csv.h) into rows keyed by the header's column names.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace geoloc::testing {

using CsvRow = std::map<std::string, std::string>;

// Rows of `path`. A missing or malformed file is a test failure (ADD_FAILURE with the reader's
// file:line message) and yields no rows, so a caller's size check cannot pass by accident.
std::vector<CsvRow> ReadCsvRows(const std::string& path);

}  // namespace geoloc::testing
