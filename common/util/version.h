// The project version, CMake's PROJECT_VERSION (top-level CMakeLists.txt). Defined in version.cc,
// which alone gets the version as a compile definition, so a version bump rebuilds one file.
#pragma once

namespace geoloc {

extern const char kGeolocVersion[];  // e.g. "0.1.0"

}  // namespace geoloc
