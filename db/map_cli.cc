// geoloc-map commands (db/map_cli.h): init writes map metadata into a new or empty file; info
// and sessions open the file read-only and print what it holds.
#include "db/map_cli.h"

#include <cmath>
#include <ctime>
#include <memory>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/util/status_macros.h"
#include "db/sqlite_database.h"

namespace geoloc {
namespace {

std::string JsonString(std::string_view text) {
  std::string out = "\"";
  for (char c : text) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          absl::StrAppendFormat(&out, "\\u%04x", static_cast<unsigned char>(c));
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

std::string FormatUnixUtc(double unix_s) {
  std::time_t t = static_cast<std::time_t>(unix_s);
  std::tm utc{};
  gmtime_r(&t, &utc);
  char buffer[32];
  std::strftime(buffer, sizeof(buffer), "%Y-%m-%dT%H:%M:%SZ", &utc);
  return buffer;
}

const char* CommandName(MapCliArgs::Command command) {
  switch (command) {
    case MapCliArgs::Command::kInit: return "init";
    case MapCliArgs::Command::kInfo: return "info";
    case MapCliArgs::Command::kSessions: return "sessions";
    case MapCliArgs::Command::kImportOrtho: return "import-ortho";
    case MapCliArgs::Command::kImportWorldFile: return "import-worldfile";
    case MapCliArgs::Command::kImportXyz: return "import-xyz";
    case MapCliArgs::Command::kImportDem: return "import-dem";
    default: return "help";
  }
}

absl::StatusOr<std::unique_ptr<SqliteDatabase>> OpenForReading(const std::string& path) {
  DatabaseOptions options;
  options.read_only = true;
  return SqliteDatabase::Open(path, options);
}

absl::Status RunInit(const MapCliArgs& args, std::ostream& out) {
  MapMeta meta;
  meta.origin_latitude_deg = args.origin_latitude_deg;
  meta.origin_longitude_deg = args.origin_longitude_deg;
  meta.origin_height_m = args.origin_height_m;
  // Check the origin before creating anything, so a typo leaves no file behind.
  if (!(std::abs(meta.origin_latitude_deg) <= 90.0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "bad --origin: latitude ", meta.origin_latitude_deg, " outside [-90, 90] degrees"));
  }
  if (!(std::abs(meta.origin_longitude_deg) <= 180.0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "bad --origin: longitude ", meta.origin_longitude_deg, " outside [-180, 180] degrees"));
  }
  if (!std::isfinite(meta.origin_height_m)) {
    return absl::InvalidArgumentError("bad --origin: height is not finite");
  }
  meta.crs = args.crs.empty()
                 ? DefaultUtmCrs(meta.origin_latitude_deg, meta.origin_longitude_deg)
                 : args.crs;
  DatabaseOptions options;
  options.create_if_missing = true;
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<SqliteDatabase> db,
                          SqliteDatabase::Open(args.map_path, options));
  GEOLOC_RETURN_IF_ERROR(db->InitMap(meta));
  GEOLOC_ASSIGN_OR_RETURN(MapMeta written, db->GetMapMeta());
  GEOLOC_RETURN_IF_ERROR(db->Checkpoint());
  out << absl::StrFormat(
      "initialised map %s\n  map id: %s\n  schema version: %d\n"
      "  origin: %.9f, %.9f, %.3f m (WGS84 lat, lon, ellipsoidal height)\n  crs: %s\n",
      args.map_path, written.map_id, written.schema_version, written.origin_latitude_deg,
      written.origin_longitude_deg, written.origin_height_m, written.crs);
  return absl::OkStatus();
}

absl::Status RunInfo(const MapCliArgs& args, std::ostream& out) {
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<SqliteDatabase> db, OpenForReading(args.map_path));
  GEOLOC_ASSIGN_OR_RETURN(MapMeta meta, db->GetMapMeta());
  GEOLOC_ASSIGN_OR_RETURN(ReferenceCounts counts, db->CountReferences());
  GEOLOC_ASSIGN_OR_RETURN(std::vector<ReferenceFootprint> coverage, db->CoveragePerKind());
  GEOLOC_ASSIGN_OR_RETURN(ResultsCounts results, db->CountResults());
  if (args.json) {
    std::string coverage_json;
    for (const ReferenceFootprint& c : coverage) {
      absl::StrAppendFormat(&coverage_json,
                            "%s{\"kind\": %s, \"min_east_m\": %.3f, \"min_north_m\": %.3f, "
                            "\"max_east_m\": %.3f, \"max_north_m\": %.3f}",
                            coverage_json.empty() ? "" : ", ", JsonString(c.name),
                            c.footprint.min_east_m, c.footprint.min_north_m,
                            c.footprint.max_east_m, c.footprint.max_north_m);
    }
    out << absl::StrFormat(
        "{\"path\": %s, \"schema_version\": %d, \"map_id\": %s, \"created_utc\": %s, "
        "\"origin\": {\"latitude_deg\": %.9f, \"longitude_deg\": %.9f, \"height_m\": %.3f}, "
        "\"crs\": %s, \"counts\": {\"ortho_tiles\": %d, \"street_views\": %d, "
        "\"landmarks\": %d, \"markers\": %d, \"dem_tiles\": %d}, \"coverage\": [%s], \"sessions\": %d, "
        "\"keyframes\": %d, \"poses\": %d, \"objects\": %d}\n",
        JsonString(args.map_path), meta.schema_version, JsonString(meta.map_id),
        JsonString(meta.created_utc), meta.origin_latitude_deg, meta.origin_longitude_deg,
        meta.origin_height_m, JsonString(meta.crs), counts.ortho_tiles, counts.street_views,
        counts.landmarks, counts.markers, counts.dem_tiles, coverage_json, results.sessions,
        results.keyframes,
        results.poses, results.objects);
    return absl::OkStatus();
  }
  out << absl::StrFormat(
      "map:            %s\nschema version: %d\nmap id:         %s\ncreated:        %s\n"
      "origin:         %.9f, %.9f, %.3f m (WGS84 lat, lon, ellipsoidal height)\n"
      "crs:            %s\n"
      "references:     ortho_tiles %d, street_views %d, landmarks %d, markers %d\n",
      args.map_path, meta.schema_version, meta.map_id, meta.created_utc,
      meta.origin_latitude_deg, meta.origin_longitude_deg, meta.origin_height_m, meta.crs,
      counts.ortho_tiles, counts.street_views, counts.landmarks, counts.markers);
  if (counts.dem_tiles > 0) out << absl::StrFormat("terrain:        dem_tiles %d\n", counts.dem_tiles);
  out << "coverage (ENU m, east x north):" << (coverage.empty() ? " none\n" : "\n");
  for (const ReferenceFootprint& c : coverage) {
    out << absl::StrFormat("  %-13s [%.1f, %.1f] x [%.1f, %.1f]\n", c.name,
                           c.footprint.min_east_m, c.footprint.max_east_m,
                           c.footprint.min_north_m, c.footprint.max_north_m);
  }
  out << absl::StrFormat("sessions:       %d\nkeyframes:      %d\nposes:          %d\n"
                         "objects:        %d\n",
                         results.sessions, results.keyframes, results.poses, results.objects);
  return absl::OkStatus();
}

absl::Status RunSessions(const MapCliArgs& args, std::ostream& out) {
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<SqliteDatabase> db, OpenForReading(args.map_path));
  GEOLOC_ASSIGN_OR_RETURN(std::vector<SessionSummary> sessions, db->ListSessions());
  if (sessions.empty()) {
    out << "no sessions\n";
    return absl::OkStatus();
  }
  out << absl::StrFormat("%-5s %-34s %-16s %-20s %-20s %9s %9s %7s %7s\n", "id", "public_id",
                         "drone_id", "started_utc", "ended_utc", "last_seq", "keyframes",
                         "poses", "objects");
  for (const SessionSummary& s : sessions) {
    std::string ended =
        s.session.ended_unix_s > 0 ? FormatUnixUtc(s.session.ended_unix_s) : "open";
    out << absl::StrFormat("%-5d %-34s %-16s %-20s %-20s %9d %9d %7d %7d\n", s.session.id,
                           s.session.public_id, s.session.drone_id,
                           FormatUnixUtc(s.session.started_unix_s), ended, s.session.last_seq,
                           s.keyframes, s.poses, s.objects);
  }
  return absl::OkStatus();
}

}  // namespace

std::string MapCliUsage() {
  return "usage: geoloc-map COMMAND MAP.sqlite [options]\n"
         "commands:\n"
         "  init MAP.sqlite --origin LAT,LON,HEIGHT [--crs EPSG:XXXXX]\n"
         "      create a map file with its ENU origin (WGS84 degrees, ellipsoidal metres);\n"
         "      --crs defaults to the origin's UTM zone\n"
         "  info MAP.sqlite [--json]\n"
         "      print schema version, map id, origin, crs, reference counts, coverage, results\n"
         "  sessions MAP.sqlite\n"
         "      list sessions with their keyframe, pose and object counts\n"
         "  import-ortho MAP.sqlite FILE.tif... [--tile-px 512] [--overlap-px 64]\n"
         "      [--detectors SIFT[,AKAZE,ORB|none]] [--max-features 4000] [--name NAME]\n"
         "      [--crs EPSG:XXXXX] [--jpeg]\n"
         "      georeferenced rasters in any CRS -> overlapping tiles with footprints and\n"
         "      features; one transaction per file; re-importing a name replaces its tiles\n"
         "  import-worldfile MAP.sqlite IMAGE.png|jpg... --crs EPSG:XXXXX [tiling options]\n"
         "      images with a world file (.pgw/.jgw/.wld) beside them\n"
         "  import-xyz MAP.sqlite DIR [--zoom Z] [tiling options]\n"
         "      a web-mercator tile directory DIR/z/x/y.png (highest zoom by default)\n"
         "  import-dem MAP.sqlite DEM.tif... [--tile-px 256] [--geoid-offset-m N] [--name NAME]\n"
         "      [--crs EPSG:XXXXX]\n"
         "      elevation rasters (metres; WGS84 ellipsoidal after adding --geoid-offset-m)\n"
         "  --help\n"
         "      print this text\n"
         "exit status: 0 success, 1 failure, 2 usage error\n";
}

absl::StatusOr<std::vector<double>> ParseOrigin(std::string_view text) {
  const std::string whole(text);
  std::vector<std::string> parts = absl::StrSplit(whole, ',');
  if (parts.size() != 3) {
    return absl::InvalidArgumentError(
        absl::StrCat("--origin wants LAT,LON,HEIGHT, got '", whole, "'"));
  }
  std::vector<double> values;
  for (const std::string& part : parts) {
    double value = 0;
    if (!absl::SimpleAtod(part, &value)) {
      return absl::InvalidArgumentError(
          absl::StrCat("--origin: '", part, "' is not a number (in '", whole, "')"));
    }
    values.push_back(value);
  }
  return values;
}

absl::StatusOr<MapCliArgs> ParseMapCliArgs(const std::vector<std::string>& args) {
  MapCliArgs parsed;
  if (args.empty()) return absl::InvalidArgumentError("no command given");
  const std::string& command = args[0];
  if (command == "--help" || command == "-h" || command == "help") return parsed;
  if (command == "init") {
    parsed.command = MapCliArgs::Command::kInit;
  } else if (command == "info") {
    parsed.command = MapCliArgs::Command::kInfo;
  } else if (command == "sessions") {
    parsed.command = MapCliArgs::Command::kSessions;
  } else if (command == "import-ortho") {
    parsed.command = MapCliArgs::Command::kImportOrtho;
  } else if (command == "import-worldfile") {
    parsed.command = MapCliArgs::Command::kImportWorldFile;
  } else if (command == "import-xyz") {
    parsed.command = MapCliArgs::Command::kImportXyz;
  } else if (command == "import-dem") {
    parsed.command = MapCliArgs::Command::kImportDem;
  } else {
    return absl::InvalidArgumentError(absl::StrCat("unknown command '", command, "'"));
  }
  const bool is_init = parsed.command == MapCliArgs::Command::kInit;
  const bool is_import = parsed.command == MapCliArgs::Command::kImportOrtho ||
                         parsed.command == MapCliArgs::Command::kImportWorldFile ||
                         parsed.command == MapCliArgs::Command::kImportXyz ||
                         parsed.command == MapCliArgs::Command::kImportDem;
  const bool is_dem = parsed.command == MapCliArgs::Command::kImportDem;
  auto take_int = [](const std::string& name, const std::string& text,
                     int* value) -> absl::Status {
    if (!absl::SimpleAtoi(text, value)) {
      return absl::InvalidArgumentError(absl::StrCat(name, " wants an integer, got '", text, "'"));
    }
    return absl::OkStatus();
  };
  for (size_t i = 1; i < args.size(); ++i) {
    std::string arg = args[i];
    std::string value;
    bool has_inline_value = false;
    if (arg.rfind("--", 0) == 0 && arg.find('=') != std::string::npos) {
      value = arg.substr(arg.find('=') + 1);
      arg = arg.substr(0, arg.find('='));
      has_inline_value = true;
    }
    auto take_value = [&]() -> absl::StatusOr<std::string> {
      if (has_inline_value) return value;
      if (i + 1 >= args.size()) return absl::InvalidArgumentError(arg + " needs a value");
      return args[++i];
    };
    if (arg == "--help" || arg == "-h") {
      parsed.command = MapCliArgs::Command::kHelp;
      return parsed;
    } else if (is_init && arg == "--origin") {
      GEOLOC_ASSIGN_OR_RETURN(std::string text, take_value());
      GEOLOC_ASSIGN_OR_RETURN(std::vector<double> origin, ParseOrigin(text));
      parsed.has_origin = true;
      parsed.origin_latitude_deg = origin[0];
      parsed.origin_longitude_deg = origin[1];
      parsed.origin_height_m = origin[2];
    } else if (is_import && arg == "--tile-px") {
      GEOLOC_ASSIGN_OR_RETURN(std::string text, take_value());
      GEOLOC_RETURN_IF_ERROR(take_int(arg, text, &parsed.tile_px));
    } else if (is_import && !is_dem && arg == "--overlap-px") {
      GEOLOC_ASSIGN_OR_RETURN(std::string text, take_value());
      GEOLOC_RETURN_IF_ERROR(take_int(arg, text, &parsed.overlap_px));
    } else if (is_import && !is_dem && arg == "--max-features") {
      GEOLOC_ASSIGN_OR_RETURN(std::string text, take_value());
      GEOLOC_RETURN_IF_ERROR(take_int(arg, text, &parsed.max_features));
    } else if (is_import && !is_dem && arg == "--detectors") {
      GEOLOC_ASSIGN_OR_RETURN(parsed.detectors, take_value());
    } else if (is_import && arg == "--name") {
      GEOLOC_ASSIGN_OR_RETURN(parsed.source_name, take_value());
      if (parsed.source_name.empty()) return absl::InvalidArgumentError("--name is empty");
    } else if (is_import && !is_dem && arg == "--jpeg" && !has_inline_value) {
      parsed.jpeg = true;
    } else if (parsed.command == MapCliArgs::Command::kImportXyz && arg == "--zoom") {
      GEOLOC_ASSIGN_OR_RETURN(std::string text, take_value());
      GEOLOC_RETURN_IF_ERROR(take_int(arg, text, &parsed.zoom));
    } else if (is_dem && arg == "--geoid-offset-m") {
      GEOLOC_ASSIGN_OR_RETURN(std::string text, take_value());
      if (!absl::SimpleAtod(text, &parsed.geoid_offset_m)) {
        return absl::InvalidArgumentError(absl::StrCat("--geoid-offset-m wants a number"));
      }
    } else if ((is_init || is_import) && arg == "--crs") {
      GEOLOC_ASSIGN_OR_RETURN(parsed.crs, take_value());
      if (parsed.crs.empty()) return absl::InvalidArgumentError("--crs must not be empty");
    } else if (parsed.command == MapCliArgs::Command::kInfo && arg == "--json" &&
               !has_inline_value) {
      parsed.json = true;
    } else if (arg.size() > 1 && arg[0] == '-') {
      return absl::InvalidArgumentError(
          absl::StrCat("unknown option '", args[i], "' for ", command));
    } else if (parsed.map_path.empty()) {
      parsed.map_path = arg;
    } else if (is_import) {
      parsed.inputs.push_back(arg);
    } else {
      return absl::InvalidArgumentError(absl::StrCat("unexpected argument '", arg, "'"));
    }
  }
  if (parsed.map_path.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(command, " needs a MAP.sqlite path"));
  }
  if (is_import && parsed.inputs.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(command, " needs at least one input after ",
                                                   parsed.map_path));
  }
  if (is_import && !parsed.source_name.empty() && parsed.inputs.size() > 1) {
    return absl::InvalidArgumentError("--name needs a single input");
  }
  if (parsed.command == MapCliArgs::Command::kImportXyz && parsed.inputs.size() > 1) {
    return absl::InvalidArgumentError("import-xyz takes one directory");
  }
  if (is_init && !parsed.has_origin) {
    return absl::InvalidArgumentError("init needs --origin LAT,LON,HEIGHT");
  }
  return parsed;
}

std::string DefaultUtmCrs(double latitude_deg, double longitude_deg) {
  if (latitude_deg > 84.0) return "EPSG:32661";
  if (latitude_deg < -80.0) return "EPSG:32761";
  int zone = static_cast<int>(std::floor((longitude_deg + 180.0) / 6.0)) + 1;
  if (zone > 60) zone = 60;  // longitude exactly 180
  if (zone < 1) zone = 1;
  if (latitude_deg >= 56.0 && latitude_deg < 64.0 && longitude_deg >= 3.0 &&
      longitude_deg < 12.0) {
    zone = 32;  // south-west Norway
  }
  if (latitude_deg >= 72.0 && longitude_deg >= 0.0 && longitude_deg < 42.0) {  // Svalbard
    zone = longitude_deg < 9.0 ? 31 : longitude_deg < 21.0 ? 33 : longitude_deg < 33.0 ? 35 : 37;
  }
  return absl::StrCat("EPSG:", latitude_deg >= 0 ? 32600 + zone : 32700 + zone);
}

int RunMapCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  if (args.empty()) {
    err << MapCliUsage();
    return kExitUsage;
  }
  absl::StatusOr<MapCliArgs> parsed = ParseMapCliArgs(args);
  if (!parsed.ok()) {
    err << "geoloc-map: " << parsed.status().message() << "\n" << MapCliUsage();
    return kExitUsage;
  }
  absl::Status status;
  switch (parsed->command) {
    case MapCliArgs::Command::kHelp:
      out << MapCliUsage();
      return kExitOk;
    case MapCliArgs::Command::kInit:
      status = RunInit(*parsed, out);
      break;
    case MapCliArgs::Command::kInfo:
      status = RunInfo(*parsed, out);
      break;
    case MapCliArgs::Command::kSessions:
      status = RunSessions(*parsed, out);
      break;
    case MapCliArgs::Command::kImportOrtho:
    case MapCliArgs::Command::kImportWorldFile:
    case MapCliArgs::Command::kImportXyz:
    case MapCliArgs::Command::kImportDem:
      status = RunMapImport(*parsed, out);
      break;
  }
  if (!status.ok()) {
    err << "geoloc-map " << CommandName(parsed->command) << ": " << status.message() << "\n";
    return kExitFailure;
  }
  return kExitOk;
}

}  // namespace geoloc
