// Importers of reference rasters into the map store (geoloc-map import-ortho / import-xyz /
// import-worldfile / import-dem): a georeferenced raster in any CRS is cut into overlapping
// tiles at native resolution, each tile's footprint goes to the ENU R*Tree and its features are
// precomputed; a DEM is cut into tiles of float heights. One transaction per source, replacing
// whatever an earlier import of the same source name wrote (idempotent re-import); any error
// leaves the map unchanged.
#pragma once

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"
#include "common/image/feature_extractor.h"
#include "db/database.h"
#include "db/importers/gdal_raster.h"

namespace geoloc {

struct OrthoImportOptions {
  int tile_px = 512;    // tile side including the overlap
  int overlap_px = 64;  // shared with the right / lower neighbour
  std::vector<FeatureDetector> detectors = {FeatureDetector::kSift};  // features to store
  FeatureOptions features;   // detector field ignored; max_features per tile
  std::string source_name;   // tile names are "<source_name>/r<row>_c<col>"; default
                             // the file name (XYZ: "xyz:<dir name>/z<zoom>")
  std::string crs_override;  // CRS for rasters without one (world files)
  bool jpeg = false;         // store tiles as JPEG instead of PNG
  int jpeg_quality = 92;
  double min_valid_fraction = 0.02;  // tiles with less valid data are skipped

  OrthoImportOptions() { features.max_features = 4000; }
  absl::Status Validate() const;
};

struct ImportReport {
  std::string source_name;
  std::string crs;
  int tiles = 0;          // written
  int skipped_tiles = 0;  // (almost) no valid pixels
  int replaced = 0;       // tiles of an earlier import of the same source removed
  int64_t features = 0;   // stored, all detectors
  double gsd_m = 0;       // ground sample distance in ENU metres
  EnuBox coverage;        // union of the footprints
};

// Imports any GDAL-readable georeferenced raster (GeoTIFF; PNG/JPEG + world file).
absl::StatusOr<ImportReport> ImportOrthoFile(Database* db, const LocalFrame& frame,
                                             const std::string& path,
                                             const OrthoImportOptions& options);

// Imports a raster that is already open (in-memory mosaics, tests).
absl::StatusOr<ImportReport> ImportOrthoRaster(Database* db, const LocalFrame& frame,
                                               const RasterSource& raster,
                                               const std::string& source_name,
                                               const OrthoImportOptions& options);

// Imports a directory of XYZ web-mercator tiles DIR/z/x/y.(png|jpg) (Google/OSM/Bing layout,
// y = 0 at the north) at `zoom` (-1: the highest zoom present) as one EPSG:3857 mosaic.
// NOT_FOUND when no tile exists; RESOURCE_EXHAUSTED when the mosaic exceeds 400 Mpx.
absl::StatusOr<ImportReport> ImportXyzDirectory(Database* db, const LocalFrame& frame,
                                                const std::string& dir, int zoom,
                                                const OrthoImportOptions& options);

struct DemImportOptions {
  int tile_px = 256;          // tiles share one posting row / column with neighbours
  double geoid_offset_m = 0;  // added to every height (orthometric -> ellipsoidal: N)
  std::string source_name;    // default: the file name
  std::string crs_override;
  absl::Status Validate() const;
};

// Imports a single-band elevation raster (heights in metres; WGS84 ellipsoidal after adding
// geoid_offset_m) as DEM tiles.
absl::StatusOr<ImportReport> ImportDemFile(Database* db, const LocalFrame& frame,
                                           const std::string& path,
                                           const DemImportOptions& options);

}  // namespace geoloc
