// WGS84 geodetic points and the local ENU working frame (GeographicLib::LocalCartesian).
// Heights are always above the WGS84 ellipsoid in metres; nothing here knows about AMSL.
#pragma once

#include <Eigen/Core>

#include "GeographicLib/LocalCartesian.hpp"
#include "absl/status/status.h"

namespace geoloc {

struct GeodeticPoint {
  double latitude_deg = 0;   // WGS84, [-90, 90]
  double longitude_deg = 0;  // WGS84, [-180, 180]
  double height_m = 0;       // above the WGS84 ellipsoid
};

// OK when latitude/longitude are within range and all three values are finite.
absl::Status ValidateGeodetic(const GeodeticPoint& point);

// A local East-North-Up tangent frame anchored at `origin` (exact ellipsoidal conversion,
// not a flat-earth approximation). Thread-compatible: const methods may run concurrently.
class LocalFrame {
 public:
  explicit LocalFrame(const GeodeticPoint& origin);

  const GeodeticPoint& origin() const { return origin_; }
  // ENU metres of a WGS84 point.
  Eigen::Vector3d ToEnu(const GeodeticPoint& point) const;
  // WGS84 point of ENU metres.
  GeodeticPoint ToGeodetic(const Eigen::Vector3d& point_in_enu) const;
  // Rotation taking vectors in the ENU frame at `point` to this frame's ENU axes
  // (identity at the origin; differs by meridian convergence elsewhere).
  Eigen::Matrix3d ThisEnuFromEnuAt(const GeodeticPoint& point) const;

 private:
  GeodeticPoint origin_;
  GeographicLib::LocalCartesian cartesian_;
};

}  // namespace geoloc
