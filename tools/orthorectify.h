// Orthorectification of one posed frame onto a DEM/DSM (geoloc-photos orthorectify): for each
// output pixel centre (output CRS) the ground point is the DEM height under it, projected into
// the camera (pinhole + OpenCV distortion) and sampled; pixels the camera does not see, or
// without DEM data, are nodata (alpha 0). No occlusion test: on a DSM, ground hidden behind
// buildings takes the occluder's colour (as a plain DEM ortho would). The result is what a
// survey flown earlier gives as a map: a GeoTIFF for geoloc-map import-ortho.
#pragma once

#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/geo/raster_georeference.h"
#include "tools/posed_frame.h"

namespace geoloc {

// Heights in the pose's vertical datum (world z), CV_32F, NaN = no data. grid.crs horizontal.
struct DemGrid {
  RasterGrid grid;
  cv::Mat heights;
  // Bilinear height at continuous pixel (col, row), GDAL corner convention; NaN without data.
  double HeightAtPixel(double col, double row) const;
};

// Reads a single-band elevation raster with GDAL (no-data -> NaN; a compound CRS keeps its
// horizontal part). INVALID_ARGUMENT / FAILED_PRECONDITION with GDAL's reason.
absl::StatusOr<DemGrid> ReadDem(const std::string& path);

// A georeferenced RGB image with its valid mask (255 = seen).
struct GeoImage {
  RasterGrid grid;
  cv::Mat bgr;    // CV_8UC3
  cv::Mat valid;  // CV_8UC1
};

struct OrthorectifyOptions {
  std::string output_crs;  // empty: the pose's world CRS
  double gsd_m = 0;        // output pixel size in output CRS units; 0: the photo's own GSD
                           // at its footprint centre (3 significant digits)
  int interpolation = 1;   // cv::INTER_LINEAR; cv::INTER_CUBIC = 2
  int lattice_px = 16;     // CRS transforms on this lattice, bilinear in between
  int max_output_px = 12000;  // per side; larger footprints are refused (use a coarser gsd)
};

// `image` BGR of the camera's size. INVALID_ARGUMENT for a size mismatch, a camera that sees no
// DEM ground, or an output larger than max_output_px.
absl::StatusOr<GeoImage> Orthorectify(const cv::Mat& image, const CameraModel& camera,
                                      const PosedFrame& pose, const DemGrid& dem,
                                      const OrthorectifyOptions& options);

// The frame as its own camera sees an ortho (the inverse mapping): per image pixel the ray is
// intersected with the DEM and the ortho sampled there; `valid` marks pixels with data. For
// verification (an ortho re-projected through its own pose must land on its own pixels).
absl::StatusOr<GeoImage> ReprojectToCamera(const GeoImage& ortho, const CameraModel& camera,
                                           const PosedFrame& pose, const DemGrid& dem);

// Ground point (world CRS, DEM height) where the ray of raw pixel (u, v) meets the DEM
// (fixed-point iteration from the DEM median); nullopt when it points above the horizon or
// leaves the DEM.
std::optional<Eigen::Vector3d> GroundPointOfPixel(const CameraModel& camera,
                                                  const PosedFrame& pose, const DemGrid& dem,
                                                  double u, double v);

// Writes a GeoImage as an RGBA GeoTIFF (alpha = valid, RGB 0 outside), deflate compressed.
absl::Status WriteGeoTiff(const GeoImage& image, const std::string& path);

// Horizontal CRS of `crs` (vertical part of a compound CRS stripped), as WKT or unchanged.
std::string HorizontalCrs(const std::string& crs);

}  // namespace geoloc
