// Georeferenced rasters read through GDAL for the importers: 8-bit imagery (1, 3 or 4 bands,
// other data types stretched to 8 bits) with its valid-pixel mask, and single-band elevation
// rasters as float heights with no-data as NaN. Every GDAL error becomes an absl::Status here.
#pragma once

#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/geo/raster_georeference.h"

namespace geoloc {

// A raster to tile: its georeference and windows of pixels.
class RasterSource {
 public:
  virtual ~RasterSource() = default;
  virtual const RasterGrid& grid() const = 0;
  // BGR CV_8UC3 pixels of `window` (inside the raster) and the mask of valid pixels (255).
  virtual absl::Status ReadImage(const cv::Rect& window, cv::Mat* bgr, cv::Mat* valid) const = 0;
  // CV_32F heights of `window`, NaN where there is no data (single-band rasters only).
  virtual absl::Status ReadHeights(const cv::Rect& window, cv::Mat* heights) const = 0;
};

// Opens `path` with GDAL (GeoTIFF, PNG/JPEG with a world file, anything GDAL reads).
// `crs_override` (e.g. "EPSG:32632") replaces or supplies the CRS. INVALID_ARGUMENT with GDAL's
// message for an unreadable or corrupt file; FAILED_PRECONDITION for a raster without a
// geotransform (not georeferenced), without a CRS (and no override), or with a rotated /
// degenerate geotransform.
absl::StatusOr<std::unique_ptr<RasterSource>> OpenGdalRaster(const std::string& path,
                                                             const std::string& crs_override);

// An in-memory raster (XYZ mosaics, tests): `bgr` CV_8UC3, `valid` CV_8UC1 or empty (all valid).
std::unique_ptr<RasterSource> MakeMatRaster(cv::Mat bgr, cv::Mat valid, RasterGrid grid);

// "EPSG:nnnn" when the WKT has an EPSG identification, else the WKT itself; "" when empty.
std::string CrsFromWkt(const std::string& wkt);

}  // namespace geoloc
