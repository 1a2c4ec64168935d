// The geoloc-map command-line tool: creates a map file (init), inspects one (info, sessions)
// and imports reference rasters (import-ortho, import-worldfile, import-xyz, import-dem).
// Argument parsing (CLI11, common/util/cli.h) and each command live here so they can be
// unit-tested; db/map_main.cc only forwards argv. Exit codes: 0 success, 1 failure, 2 usage.
#pragma once

#include <ostream>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/util/cli.h"

namespace geoloc {

inline constexpr int kExitOk = cli::kExitOk;
inline constexpr int kExitFailure = cli::kExitFailure;
inline constexpr int kExitUsage = cli::kExitUsage;

struct MapCliArgs {
  enum class Command {
    kHelp, kInit, kInfo, kSessions, kImportOrtho, kImportWorldFile, kImportXyz, kImportDem,
    kImportLandmarks, kImportMarkers, kImportStreetView
  };
  Command command = Command::kHelp;
  std::string map_path;
  std::string results_store;  // sessions: a results log URL (db/results_store.h) instead of MAP
  // init
  bool has_origin = false;
  double origin_latitude_deg = 0, origin_longitude_deg = 0, origin_height_m = 0;
  std::string crs;  // init: empty = DefaultUtmCrs of the origin; import-*: CRS override
  // info
  bool json = false;
  // import-*: files (directories for import-xyz) after MAP.sqlite, and tiling / feature options
  // (0 / -1 / empty: the importer's default).
  std::vector<std::string> inputs;
  int tile_px = 0;
  int overlap_px = -1;
  std::string detectors;      // comma-separated, e.g. "SIFT,ORB"; "none" stores no features
  int max_features = -1;      // per tile
  std::string source_name;    // tile name prefix (one input only)
  bool jpeg = false;          // store tiles as JPEG
  int zoom = -1;              // import-xyz: -1 = highest present
  double geoid_offset_m = 0;  // import-dem: added to heights (orthometric -> ellipsoidal)
  // import-landmarks: template images (each with a GCP file given by --gcps, in order) or
  // georeferenced GeoTIFF crops (no --gcps: GCPs from the geotransform).
  std::vector<std::string> gcp_files;
  double max_residual_px = -1;         // -1: the importer's default
  std::optional<double> gcp_height_m;  // GeoTIFF GCP height (WGS84 ellipsoidal)
  // import-streetview: street-view CSVs (--name = the source prefix, one input only).
  double view_range_m = -1;     // footprint depth; -1: the importer's default
  double hfov_deg = -1;         // intrinsics of rows without fx; -1: the importer's default
};

// Parses argv without the program name; command kHelp when help or the version was asked for.
// INVALID_ARGUMENT (a usage error) for an unknown command or option, a missing map path or
// --origin, or an origin that is not three numbers. The range of the origin is checked by the
// init command, not here.
absl::StatusOr<MapCliArgs> ParseMapCliArgs(const std::vector<std::string>& args);

// "LAT,LON,HEIGHT" -> {lat_deg, lon_deg, height_m}; INVALID_ARGUMENT unless three numbers.
absl::StatusOr<std::vector<double>> ParseOrigin(absl::string_view text);

// EPSG code of the WGS84 / UTM zone holding (lat, lon), Norway and Svalbard exceptions
// included ("EPSG:326zz" north, "EPSG:327zz" south); UPS (EPSG:32661 / 32761) beyond
// 84 N / 80 S.
std::string DefaultUtmCrs(double latitude_deg, double longitude_deg);

// Runs one import-* command (db/map_cli_import.cc): opens the initialised map read-write and
// imports each input in its own transaction, stopping at the first failure.
absl::Status RunMapImport(const MapCliArgs& args, std::ostream& out);

// Runs geoloc-map with `args` (argv without the program name); returns the exit code.
int RunMapCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

}  // namespace geoloc
