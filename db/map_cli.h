// The geoloc-map command-line tool: creates a map file (init) and inspects one (info,
// sessions). Argument parsing and each command live here so they can be unit-tested;
// db/map_main.cc only forwards argv. Exit codes: 0 success, 1 failure, 2 usage error.
#pragma once

#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace geoloc {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

struct MapCliArgs {
  enum class Command { kHelp, kInit, kInfo, kSessions };
  Command command = Command::kHelp;
  std::string map_path;
  // init
  bool has_origin = false;
  double origin_latitude_deg = 0, origin_longitude_deg = 0, origin_height_m = 0;
  std::string crs;  // empty: DefaultUtmCrs of the origin
  // info
  bool json = false;
};

// Usage text listing every command.
std::string MapCliUsage();

// Parses argv without the program name. INVALID_ARGUMENT (a usage error) for an unknown command
// or option, a missing map path or --origin, or an origin that is not three numbers. The range
// of the origin is checked by the init command, not here.
absl::StatusOr<MapCliArgs> ParseMapCliArgs(const std::vector<std::string>& args);

// "LAT,LON,HEIGHT" -> {lat_deg, lon_deg, height_m}; INVALID_ARGUMENT unless three numbers.
absl::StatusOr<std::vector<double>> ParseOrigin(std::string_view text);

// EPSG code of the WGS84 / UTM zone holding (lat, lon), Norway and Svalbard exceptions
// included ("EPSG:326zz" north, "EPSG:327zz" south); UPS (EPSG:32661 / 32761) beyond
// 84 N / 80 S.
std::string DefaultUtmCrs(double latitude_deg, double longitude_deg);

// Runs geoloc-map with `args` (argv without the program name); returns the exit code.
int RunMapCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

}  // namespace geoloc
