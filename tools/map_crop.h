// A north-up crop of the map's orthophoto mosaic in the map's ENU frame at any resolution, read
// through ReferenceStore like the engines read it: every ortho tile intersecting the square is
// warped in through its georeference (any source CRS; sources mixed freely). For the plain
// baseline registration and for figures.
#pragma once

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"
#include "common/map/reference_store.h"

namespace geoloc {

struct EnuCrop {
  cv::Mat bgr;            // CV_8UC3
  cv::Mat valid;          // CV_8UC1, 255 where a tile had data
  double min_east_m = 0;  // west edge
  double max_north_m = 0; // north edge
  double gsd_m = 0;       // metres per crop pixel
  double source_gsd_m = 0;  // finest tile GSD seen
  int tiles = 0;
  // ENU (east, north) of continuous crop pixel (x, y), OpenCV pixel-centre convention.
  Eigen::Vector2d EnuAt(double x, double y) const {
    return {min_east_m + (x + 0.5) * gsd_m, max_north_m - (y + 0.5) * gsd_m};
  }
};

// Square of half-side `radius_m` around (east, north) at `gsd_m` (0: the tiles' own GSD).
// NOT_FOUND when no ortho tile intersects it; RESOURCE_EXHAUSTED above 8000 px per side.
absl::StatusOr<EnuCrop> CropOrtho(ReferenceStore* store, const LocalFrame& frame, double east_m,
                                  double north_m, double radius_m, double gsd_m);

// Finest GSD (ENU metres per pixel) of the ortho tiles around (east, north), NOT_FOUND if none.
absl::StatusOr<double> OrthoGsdAround(ReferenceStore* store, const LocalFrame& frame,
                                      double east_m, double north_m, double radius_m);

}  // namespace geoloc
