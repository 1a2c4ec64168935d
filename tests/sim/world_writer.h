// Writes a World as the reference data a real user would import: world.json (options and every
// ground-truth object), orthophoto GeoTIFF tiles in UTM, dem.tif, markers.csv, landmark
// templates with landmarks_gcp.csv, and street-view JPEGs with streetview.csv. Also reads the
// generator options back so a flight can regenerate the identical World.
#pragma once

#include <string>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "tests/sim/world.h"

namespace geoloc::sim {

struct WorldWriteOptions {
  int tile_px = 1024;           // orthophoto tile side
  double dem_spacing_m = 2.0;   // DEM posting
  int streetview_width = 640, streetview_height = 480;
  int jpeg_quality = 92;
  int supersample = 2;
  // Street views: supersample only where a pixel differs from its neighbours (RenderOptions::
  // adaptive; about 2x faster on a city); false = every pixel supersampled.
  bool adaptive_antialiasing = true;
  bool progress = true;  // a progress line on stderr every 5 s while street views render
  // Street views render in parallel, one view per thread (0 = hardware concurrency); the
  // output is byte-identical whatever the count.
  int threads = 0;
};

absl::Status WriteWorld(const World& world, const std::string& dir,
                        const WorldWriteOptions& options);

// The generator options stored in <world_dir>/world.json ("generator" object).
absl::StatusOr<WorldOptions> ReadWorldOptions(const std::string& world_dir);

// Maps continuous UTM raster pixel coordinates (corner convention, north-up grid with corner
// (min_easting, max_northing) and `gsd_m`) to ENU east/north through an exact lattice every
// `step` pixels with bilinear interpolation (error well under 1 mm for steps of 32 px).
class UtmPixelToEnu {
 public:
  UtmPixelToEnu(const World& world, double min_easting, double max_northing, double gsd_m,
                int width, int height, int step = 32);
  Eigen::Vector2d At(double col, double row) const;

 private:
  int step_, nx_, ny_;
  std::vector<Eigen::Vector2d> nodes_;
};

}  // namespace geoloc::sim
