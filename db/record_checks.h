// Input checks the SQLite store applies before writing (see SqliteDatabase's contract):
// each returns INVALID_ARGUMENT naming the field, OK otherwise. Internal to db/.
#pragma once

#include <cstdint>

#include "absl/status/status.h"
#include "db/database.h"

namespace geoloc::internal {

// Finite bounds with min <= max on both axes.
absl::Status CheckEnuBox(const EnuBox& box, const char* what);
// Latitude in [-90, 90], longitude in [-180, 180], height finite.
absl::Status CheckGeodetic(double latitude_deg, double longitude_deg, double height_m,
                           const char* what);
// All `n` values finite.
absl::Status CheckFinite(const double* values, int n, const char* what);
// Fits SQLite's signed 64-bit INTEGER.
absl::Status CheckFitsInt64(uint64_t value, const char* what);
// Kind is one of the four reference kinds (not kUnspecified).
absl::Status CheckReferenceKind(ReferenceKind kind);

// Table holding references of `kind` ("ortho_tiles", ...); "" for kUnspecified / unknown.
const char* ReferenceTable(ReferenceKind kind);

}  // namespace geoloc::internal
