// LocalFrame over GeographicLib::LocalCartesian.
#include "common/geo/geodetic.h"

#include <cmath>
#include <vector>

#include "absl/strings/str_format.h"

namespace geoloc {

absl::Status ValidateGeodetic(const GeodeticPoint& p) {
  if (!std::isfinite(p.latitude_deg) || !std::isfinite(p.longitude_deg) ||
      !std::isfinite(p.height_m)) {
    return absl::InvalidArgumentError("geodetic position has a non-finite value");
  }
  if (p.latitude_deg < -90 || p.latitude_deg > 90) {
    return absl::InvalidArgumentError(
        absl::StrFormat("latitude %.9f deg outside [-90, 90]", p.latitude_deg));
  }
  if (p.longitude_deg < -180 || p.longitude_deg > 180) {
    return absl::InvalidArgumentError(
        absl::StrFormat("longitude %.9f deg outside [-180, 180]", p.longitude_deg));
  }
  if (std::abs(p.height_m) > 1.0e5) {
    return absl::InvalidArgumentError(
        absl::StrFormat("ellipsoidal height %.3f m outside [-100 km, 100 km]", p.height_m));
  }
  return absl::OkStatus();
}

LocalFrame::LocalFrame(const GeodeticPoint& origin)
    : origin_(origin),
      cartesian_(origin.latitude_deg, origin.longitude_deg, origin.height_m) {}

Eigen::Vector3d LocalFrame::ToEnu(const GeodeticPoint& p) const {
  Eigen::Vector3d enu;
  cartesian_.Forward(p.latitude_deg, p.longitude_deg, p.height_m, enu.x(), enu.y(), enu.z());
  return enu;
}

GeodeticPoint LocalFrame::ToGeodetic(const Eigen::Vector3d& enu) const {
  GeodeticPoint p;
  cartesian_.Reverse(enu.x(), enu.y(), enu.z(), p.latitude_deg, p.longitude_deg, p.height_m);
  return p;
}

Eigen::Matrix3d LocalFrame::ThisEnuFromEnuAt(const GeodeticPoint& point) const {
  // GeographicLib's M maps vectors in ENU at `point` into this frame (row-major 3x3).
  std::vector<double> m(9);
  double x, y, z;
  cartesian_.Forward(point.latitude_deg, point.longitude_deg, point.height_m, x, y, z, m);
  Eigen::Matrix3d r;
  for (int row = 0; row < 3; ++row)
    for (int col = 0; col < 3; ++col) r(row, col) = m[3 * row + col];
  return r;
}

}  // namespace geoloc
