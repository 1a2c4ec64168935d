// The geometry of a map plot: an axis-aligned ENU rectangle drawn north-up at a fixed
// metres-per-pixel, and the GeoTIFF orthophoto background rendered into it through GDAL/PROJ.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"

namespace geoloc::eval {

struct MapView {
  double min_east_m = 0, max_north_m = 0;  // ENU of the top-left pixel corner
  double metres_per_px = 1;
  int width_px = 0, height_px = 0;

  // Pixel (sub-pixel, x right, y down) of an ENU point; pixel centres at integer + 0.5.
  cv::Point2d ToPixel(const Eigen::Vector2d& en) const {
    return {(en.x() - min_east_m) / metres_per_px, (max_north_m - en.y()) / metres_per_px};
  }
  cv::Point ToPixelInt(const Eigen::Vector2d& en) const {
    const cv::Point2d p = ToPixel(en);
    return {static_cast<int>(std::floor(p.x)), static_cast<int>(std::floor(p.y))};
  }
  Eigen::Vector2d ToEnu(double x_px, double y_px) const {
    return {min_east_m + x_px * metres_per_px, max_north_m - y_px * metres_per_px};
  }
};

// A north-up view holding every point with `margin_fraction` of the extent (at least
// `min_margin_m`) around it, the longer side `max_side_px` pixels, extent at least min_extent_m.
MapView FitMapView(const std::vector<Eigen::Vector2d>& points_en, int max_side_px,
                   double margin_fraction = 0.12, double min_margin_m = 15.0,
                   double min_extent_m = 60.0);

// Renders the parts of `geotiff_paths` that fall in `view` onto `canvas` (CV_8UC3, view size),
// leaving other pixels untouched. Returns how many tiles contributed; tiles without a CRS or
// outside the view are skipped. INTERNAL only if no tile could be opened at all.
absl::StatusOr<int> RenderOrthoBackground(const std::vector<std::string>& geotiff_paths,
                                          const LocalFrame& frame, const MapView& view,
                                          cv::Mat& canvas);

}  // namespace geoloc::eval
