// Coordinate transforms between any two CRSs PROJ knows (EPSG codes, WKT, PROJ strings),
// always in x=east/longitude, y=north/latitude order (PROJ "always_xy"). Used for imported
// rasters and projected outputs; UTM helpers sit on GeographicLib for speed and exactness.
#pragma once

#include <memory>
#include <string>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"

namespace geoloc {

// A PROJ transformation with its own PROJ context (one per thread that uses it).
class CrsTransform {
 public:
  // source/target: e.g. "EPSG:4979" (WGS84 3D), "EPSG:32632", WKT or a PROJ string.
  // INVALID_ARGUMENT naming the CRS PROJ refused.
  static absl::StatusOr<CrsTransform> Create(const std::string& source_crs,
                                             const std::string& target_crs);
  CrsTransform(CrsTransform&&) noexcept;
  CrsTransform& operator=(CrsTransform&&) noexcept;
  ~CrsTransform();

  // Transforms one point (x, y, z) in source axis order east/north/up (lon/lat for geographic).
  absl::StatusOr<Eigen::Vector3d> Forward(const Eigen::Vector3d& source) const;
  absl::StatusOr<Eigen::Vector3d> Inverse(const Eigen::Vector3d& target) const;

 private:
  struct Impl;
  explicit CrsTransform(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

struct UtmPoint {
  int zone = 0;          // 1..60, 0 = UPS
  bool northern = true;
  double easting_m = 0;
  double northing_m = 0;
  double height_m = 0;   // WGS84 ellipsoidal, passed through
};

// WGS84 -> UTM/UPS in the standard zone (GeographicLib::UTMUPS). INVALID_ARGUMENT on bad input.
absl::StatusOr<UtmPoint> ToUtm(const GeodeticPoint& point);
// UTM/UPS -> WGS84. INVALID_ARGUMENT on an impossible zone or coordinate.
absl::StatusOr<GeodeticPoint> FromUtm(const UtmPoint& point);
// EPSG code of a UTM zone on WGS84 (326zz north, 327zz south).
int UtmEpsg(int zone, bool northern);

}  // namespace geoloc
