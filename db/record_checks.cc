// Implementation of the store's input checks (db/record_checks.h).
#include "db/record_checks.h"

#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"

namespace geoloc::internal {

absl::Status CheckEnuBox(const EnuBox& box, const char* what) {
  const double values[4] = {box.min_east_m, box.min_north_m, box.max_east_m, box.max_north_m};
  for (double v : values) {
    if (!std::isfinite(v)) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": non-finite ENU bound"));
    }
  }
  if (box.min_east_m > box.max_east_m || box.min_north_m > box.max_north_m) {
    return absl::InvalidArgumentError(absl::StrCat(
        what, ": min > max (east ", box.min_east_m, "..", box.max_east_m, ", north ",
        box.min_north_m, "..", box.max_north_m, ")"));
  }
  return absl::OkStatus();
}

absl::Status CheckGeodetic(double latitude_deg, double longitude_deg, double height_m,
                           const char* what) {
  if (!(latitude_deg >= -90.0 && latitude_deg <= 90.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": latitude ", latitude_deg, " outside [-90, 90] degrees"));
  }
  if (!(longitude_deg >= -180.0 && longitude_deg <= 180.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": longitude ", longitude_deg, " outside [-180, 180] degrees"));
  }
  if (!std::isfinite(height_m)) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": non-finite height"));
  }
  return absl::OkStatus();
}

absl::Status CheckFinite(const double* values, int n, const char* what) {
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(values[i])) {
      return absl::InvalidArgumentError(absl::StrCat(what, "[", i, "] is not finite"));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckFitsInt64(uint64_t value, const char* what) {
  if (value > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) {
    return absl::InvalidArgumentError(absl::StrCat(what, " ", value, " exceeds INT64_MAX"));
  }
  return absl::OkStatus();
}

absl::Status CheckReferenceKind(ReferenceKind kind) {
  int value = static_cast<int>(kind);
  if (value < 1 || value > 4) {
    return absl::InvalidArgumentError(absl::StrCat("invalid reference kind ", value));
  }
  return absl::OkStatus();
}

const char* ReferenceTable(ReferenceKind kind) {
  switch (kind) {
    case ReferenceKind::kOrthoTile: return "ortho_tiles";
    case ReferenceKind::kStreetView: return "street_views";
    case ReferenceKind::kLandmark: return "landmarks";
    case ReferenceKind::kMarker: return "markers";
    default: return "";
  }
}

}  // namespace geoloc::internal
