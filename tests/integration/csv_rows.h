// Test helper: reads the CSV files the client and the simulator write into rows keyed by the
// header's column names. The last column may contain commas (the client's `reason`).
#pragma once

#include <map>
#include <string>
#include <vector>

namespace geoloc::testing {

using CsvRow = std::map<std::string, std::string>;

// Rows of `path` (empty when the file is missing or has no header).
std::vector<CsvRow> ReadCsvRows(const std::string& path);

}  // namespace geoloc::testing
