// EGM96 geoid undulation N (ellipsoidal height = orthometric height + N) from PROJ's
// proj-data grid (egm96_15.gtx, 15' posts, bilinear), read through GDAL. Photo EXIF altitudes
// and many DEMs are above mean sea level; the project's heights are WGS84 ellipsoidal.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace geoloc {

class Geoid {
 public:
  // `path` empty: $GEOLOC_GEOID_GRID, else /usr/share/proj/egm96_15.gtx or
  // us_nga_egm96_15.tif. NOT_FOUND naming the paths tried when no grid is readable.
  static absl::StatusOr<std::unique_ptr<Geoid>> Load(const std::string& path = "");
  // Undulation in metres at WGS84 (lat, lon) degrees.
  double UndulationM(double latitude_deg, double longitude_deg) const;
  const std::string& path() const { return path_; }

 private:
  Geoid() = default;
  std::string path_;
  int width_ = 0, height_ = 0;
  double gt_[6] = {0, 1, 0, 0, 0, -1};
  std::vector<float> values_;
};

}  // namespace geoloc
