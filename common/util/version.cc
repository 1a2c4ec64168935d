#include "common/util/version.h"

#ifndef GEOLOC_VERSION
#error "GEOLOC_VERSION must be defined (common/util/CMakeLists.txt passes PROJECT_VERSION)"
#endif

namespace geoloc {

const char kGeolocVersion[] = GEOLOC_VERSION;

}  // namespace geoloc
