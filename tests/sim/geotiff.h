// Minimal GeoTIFF I/O over the GDAL C API: write a north-up raster (8-bit BGR image written as
// RGB, or one float band) with a geotransform and an EPSG CRS; read back the georeference.
#pragma once

#include <array>
#include <string>

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"

namespace geoloc::sim {

// GDAL geotransform: x = gt[0] + col * gt[1] + row * gt[2]; y = gt[3] + col * gt[4] + row * gt[5]
// at pixel corners (col, row continuous, (0, 0) = top-left corner of the top-left pixel).
using GeoTransform = std::array<double, 6>;

// Writes CV_8UC3 (BGR, stored as RGB bands) or CV_32FC1 with DEFLATE compression.
absl::Status WriteGeoTiff(const std::string& path, const cv::Mat& image, const GeoTransform& gt,
                          int epsg);

struct GeoTiffInfo {
  int width = 0, height = 0, bands = 0;
  GeoTransform geotransform{};
  int epsg = 0;  // 0 when the CRS has no EPSG authority code
};

absl::StatusOr<GeoTiffInfo> ReadGeoTiffInfo(const std::string& path);
// Reads the raster back (CV_8UC3 BGR for 3 byte bands, CV_32FC1 for one float band).
absl::StatusOr<cv::Mat> ReadGeoTiff(const std::string& path);

}  // namespace geoloc::sim
