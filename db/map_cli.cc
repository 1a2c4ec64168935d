// geoloc-map commands (db/map_cli.h): init writes map metadata into a new or empty file; info
// and sessions open the file read-only and print what it holds.
#include "db/map_cli.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <ctime>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>
#include <variant>

#include <nlohmann/json.hpp>
#include <unistd.h>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/match.h"
#include "absl/strings/str_split.h"
#include "common/util/status_macros.h"
#include "db/results_store.h"
#include "db/sqlite_database.h"

namespace geoloc {
namespace {

constexpr char kProgram[] = "geoloc-map";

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
    case MapCliArgs::Command::kImportLandmarks: return "import-landmarks";
    case MapCliArgs::Command::kImportMarkers: return "import-markers";
    case MapCliArgs::Command::kImportStreetView: return "import-streetview";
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

// DEM tiles are outside the footprint index, so their coverage (and height range) comes from
// the tiles themselves.
struct DemSummary {
  uint64_t tiles = 0;
  EnuBox coverage;
  double min_height_m = std::numeric_limits<double>::infinity();
  double max_height_m = -std::numeric_limits<double>::infinity();
};

absl::StatusOr<DemSummary> SummarizeDem(SqliteDatabase& db, uint64_t dem_tiles) {
  DemSummary summary;
  if (dem_tiles == 0) return summary;
  constexpr double kEverywhere = 1e9;  // metres; any ENU box of a real map lies inside
  GEOLOC_ASSIGN_OR_RETURN(
      std::vector<DemTileRecord> tiles,
      db.QueryDemTiles({-kEverywhere, -kEverywhere, kEverywhere, kEverywhere}, dem_tiles));
  for (const DemTileRecord& t : tiles) {
    const EnuBox& f = t.footprint;
    if (summary.tiles++ == 0) {
      summary.coverage = f;
    } else {
      summary.coverage = {std::min(summary.coverage.min_east_m, f.min_east_m),
                          std::min(summary.coverage.min_north_m, f.min_north_m),
                          std::max(summary.coverage.max_east_m, f.max_east_m),
                          std::max(summary.coverage.max_north_m, f.max_north_m)};
    }
    const size_t n = t.heights.size() / sizeof(float);
    for (size_t i = 0; i < n; ++i) {
      float h;
      std::memcpy(&h, t.heights.data() + i * sizeof(float), sizeof(float));
      if (!std::isfinite(h)) continue;  // no data
      summary.min_height_m = std::min<double>(summary.min_height_m, h);
      summary.max_height_m = std::max<double>(summary.max_height_m, h);
    }
  }
  return summary;
}

nlohmann::ordered_json BoxJson(const EnuBox& box) {
  return {{"min_east_m", box.min_east_m},
          {"min_north_m", box.min_north_m},
          {"max_east_m", box.max_east_m},
          {"max_north_m", box.max_north_m}};
}

absl::Status RunInfo(const MapCliArgs& args, std::ostream& out) {
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<SqliteDatabase> db, OpenForReading(args.map_path));
  GEOLOC_ASSIGN_OR_RETURN(MapMeta meta, db->GetMapMeta());
  GEOLOC_ASSIGN_OR_RETURN(ReferenceCounts counts, db->CountReferences());
  GEOLOC_ASSIGN_OR_RETURN(std::vector<ReferenceFootprint> coverage, db->CoveragePerKind());
  GEOLOC_ASSIGN_OR_RETURN(ResultsCounts results, db->CountResults());
  GEOLOC_ASSIGN_OR_RETURN(DemSummary dem, SummarizeDem(*db, counts.dem_tiles));
  const bool dem_heights = dem.min_height_m <= dem.max_height_m;
  if (args.json) {
    nlohmann::ordered_json j;
    j["path"] = args.map_path;
    j["schema_version"] = meta.schema_version;
    j["map_id"] = meta.map_id;
    j["created_utc"] = meta.created_utc;
    j["origin"] = {{"latitude_deg", meta.origin_latitude_deg},
                   {"longitude_deg", meta.origin_longitude_deg},
                   {"height_m", meta.origin_height_m}};
    j["crs"] = meta.crs;
    j["counts"] = {{"ortho_tiles", counts.ortho_tiles},
                   {"street_views", counts.street_views},
                   {"landmarks", counts.landmarks},
                   {"markers", counts.markers},
                   {"dem_tiles", counts.dem_tiles}};
    j["coverage"] = nlohmann::ordered_json::array();
    for (const ReferenceFootprint& c : coverage) {
      nlohmann::ordered_json entry = {{"kind", c.name}};
      entry.update(BoxJson(c.footprint));
      j["coverage"].push_back(entry);
    }
    j["dem"] = {{"tiles", dem.tiles},
                {"coverage", dem.tiles > 0 ? BoxJson(dem.coverage) : nullptr},
                {"min_height_m", dem_heights ? nlohmann::ordered_json(dem.min_height_m) : nullptr},
                {"max_height_m", dem_heights ? nlohmann::ordered_json(dem.max_height_m) : nullptr}};
    j["sessions"] = results.sessions;
    j["keyframes"] = results.keyframes;
    j["poses"] = results.poses;
    j["objects"] = results.objects;
    out << j.dump(2) << "\n";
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
  out << absl::StrFormat("terrain (DEM):  dem_tiles %d", dem.tiles);
  if (dem.tiles > 0) {
    out << absl::StrFormat(", ENU [%.1f, %.1f] x [%.1f, %.1f]", dem.coverage.min_east_m,
                           dem.coverage.max_east_m, dem.coverage.min_north_m,
                           dem.coverage.max_north_m);
  }
  if (dem_heights) {
    out << absl::StrFormat(", heights %.2f to %.2f m (WGS84 ellipsoidal)", dem.min_height_m,
                           dem.max_height_m);
  }
  out << "\n";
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

// Ids come from clients: control bytes (terminal escapes, newlines) are shown as \xNN so a
// hostile drone id cannot rewrite the operator's terminal or forge table rows. (The server
// refuses such ids now; maps written before that may hold them.)
std::string Printable(const std::string& text) {
  std::string out;
  for (unsigned char c : text) {
    if (c < 0x20 || c == 0x7F || c == '\\') {
      absl::StrAppendFormat(&out, "\\x%02x", c);
    } else {
      out.push_back(static_cast<char>(c));
    }
  }
  return out;
}

absl::Status RunSessions(const MapCliArgs& args, std::ostream& out) {
  std::vector<SessionSummary> sessions;
  if (!args.results_store.empty()) {  // the servers' shared results log, not the map file
    if (absl::StartsWith(args.results_store, "sqlite://") &&
        access(args.results_store.substr(9).c_str(), F_OK) != 0) {
      return absl::NotFoundError(absl::StrCat("results store ", args.results_store,
                                              ": no such file"));
    }
    GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<ResultsLog> log, OpenResultsLog(args.results_store));
    GEOLOC_ASSIGN_OR_RETURN(sessions, log->ListSessions());
  } else {
    GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<SqliteDatabase> db, OpenForReading(args.map_path));
    GEOLOC_ASSIGN_OR_RETURN(sessions, db->ListSessions());
  }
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
                           Printable(s.session.public_id), Printable(s.session.drone_id),
                           FormatUnixUtc(s.session.started_unix_s), ended, s.session.last_seq,
                           s.keyframes, s.poses, s.objects);
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::vector<double>> ParseOrigin(absl::string_view text) {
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

namespace {

// The command line, bound to `parsed`. Post-parse checks (the origin's syntax, --name with one
// input) are in ParseOrExit.
struct MapCliApp {
  explicit MapCliApp(MapCliArgs* parsed);
  CLI::App app{"Create, inspect and fill geoloc map files (SQLite).", kProgram};
  std::vector<std::pair<CLI::App*, MapCliArgs::Command>> commands;
  std::string origin;
};

MapCliApp::MapCliApp(MapCliArgs* p) {
  app.require_subcommand(1);
  auto add = [&](const char* name, const char* what, MapCliArgs::Command command) {
    CLI::App* sub = app.add_subcommand(name, what);
    commands.emplace_back(sub, command);
    sub->add_option("MAP", p->map_path, "Map file (MAP.sqlite)")->required();
    return sub;
  };
  CLI::App* init = add("init",
                       "Create a map file with its ENU origin (WGS84 degrees, ellipsoidal metres)",
                       MapCliArgs::Command::kInit);
  init->add_option("--origin", origin, "ENU origin LAT,LON,HEIGHT (WGS84, ellipsoidal height)")
      ->required();
  init->add_option("--crs", p->crs, "Projected CRS of the map (default: the origin's UTM zone)");

  CLI::App* info = add("info",
                       "Print schema version, map id, origin, crs, reference counts, coverage, "
                       "DEM tiles and results",
                       MapCliArgs::Command::kInfo);
  info->add_flag("--json", p->json, "Machine-readable output (one JSON object)");
  CLI::App* sessions = add("sessions", "List sessions with their keyframe, pose and object counts",
                           MapCliArgs::Command::kSessions);
  sessions->add_option("--results-store", p->results_store,
                       "Read the sessions from this results log (the servers' --results-store: "
                       "sqlite:///abs/path or postgresql://user@host:port/db) instead of MAP");

  auto tiling = [&](CLI::App* sub, const char* inputs_name, const char* inputs_what) {
    sub->add_option(inputs_name, p->inputs, inputs_what)->required();
    sub->add_option("--tile-px", p->tile_px, "Tile size, pixels (default 512)")
        ->check(CLI::PositiveNumber);
    sub->add_option("--overlap-px", p->overlap_px, "Tile overlap, pixels (default 64)")
        ->check(CLI::NonNegativeNumber);
    sub->add_option("--detectors", p->detectors,
                    "Features stored per tile: SIFT[,AKAZE,ORB] or none (default SIFT)");
    sub->add_option("--max-features", p->max_features, "Features per tile (default 4000)")
        ->check(CLI::NonNegativeNumber);
    sub->add_option("--name", p->source_name, "Tile name prefix (one input only)")
        ->check([](const std::string& v) { return v.empty() ? "--name is empty" : ""; });
    sub->add_flag("--jpeg", p->jpeg, "Store tiles as JPEG instead of PNG");
  };
  auto crs_check = [](const std::string& v) { return v.empty() ? "--crs must not be empty" : ""; };
  CLI::App* ortho = add("import-ortho",
                        "Georeferenced rasters in any CRS -> overlapping tiles with footprints and "
                        "features; one transaction per file; re-importing a name replaces its "
                        "tiles",
                        MapCliArgs::Command::kImportOrtho);
  tiling(ortho, "FILES", "GeoTIFF (or any GDAL raster) files");
  ortho->add_option("--crs", p->crs, "CRS override of the inputs")->check(crs_check);

  CLI::App* worldfile = add("import-worldfile",
                            "Images with a world file (.pgw/.jgw/.wld) beside them",
                            MapCliArgs::Command::kImportWorldFile);
  tiling(worldfile, "IMAGES", "PNG or JPEG images");
  worldfile->add_option("--crs", p->crs, "CRS of the world files (they hold none)")
      ->required()
      ->check(crs_check);

  CLI::App* xyz = add("import-xyz", "A web-mercator tile directory DIR/z/x/y.png",
                      MapCliArgs::Command::kImportXyz);
  tiling(xyz, "DIR", "Tile directory");
  xyz->get_option("DIR")->expected(1);
  xyz->add_option("--zoom", p->zoom, "Zoom level to import (default: the highest present)")
      ->check(CLI::NonNegativeNumber);

  CLI::App* dem = add("import-dem",
                      "Elevation rasters (metres; WGS84 ellipsoidal after adding "
                      "--geoid-offset-m)",
                      MapCliArgs::Command::kImportDem);
  dem->add_option("FILES", p->inputs, "Elevation rasters")->required();
  dem->add_option("--tile-px", p->tile_px, "Tile size, pixels (default 256)")
      ->check(CLI::PositiveNumber);
  dem->add_option("--geoid-offset-m", p->geoid_offset_m,
                  "Added to every height (orthometric -> ellipsoidal), metres");
  dem->add_option("--name", p->source_name, "Tile name prefix (one input only)")
      ->check([](const std::string& v) { return v.empty() ? "--name is empty" : ""; });
  dem->add_option("--crs", p->crs, "CRS override of the inputs")->check(crs_check);

  CLI::App* landmarks = add("import-landmarks",
                            "Landmark templates (seed 003) with ground control points: images + "
                            "GCP files (CSV pixel_x,pixel_y,lat,lon[,h] or GeoJSON), or "
                            "georeferenced GeoTIFF crops; AKAZE features stored",
                            MapCliArgs::Command::kImportLandmarks);
  landmarks->add_option("FILES", p->inputs, "Template images or GeoTIFF crops")->required();
  landmarks->add_option("--gcps", p->gcp_files,
                        "GCP file per template image, in the same order (none: GeoTIFF crops)");
  landmarks->add_option("--name", p->source_name, "Landmark name (one input only)")
      ->check([](const std::string& v) { return v.empty() ? "--name is empty" : ""; });
  landmarks->add_option("--max-residual-px", p->max_residual_px,
                        "Largest GCP residual of the affine fit, template pixels (default 3)")
      ->check(CLI::PositiveNumber);
  landmarks->add_option("--height-m", p->gcp_height_m,
                        "GeoTIFF GCP height, WGS84 ellipsoidal (default: the map origin's)");
  landmarks->add_option("--crs", p->crs, "CRS override of GeoTIFF inputs")->check(crs_check);

  CLI::App* markers = add("import-markers",
                          "Surveyed ArUco markers (seed 002) from CSV: dictionary, marker_id, "
                          "size_m, lat, lon, h (WGS84 ellipsoidal) and optionally qw, qx, qy, qz "
                          "= enu_from_marker (marker x right, y up, z out of its face; default: "
                          "flat on the ground, x east, y north)",
                          MapCliArgs::Command::kImportMarkers);
  markers->add_option("FILES", p->inputs, "Marker CSV files")->required();

  CLI::App* streetview = add(
      "import-streetview",
      "Geotagged street-level images (seed 000) from CSV: image (or name), lat, lon, h (WGS84 "
      "ellipsoidal), qw,qx,qy,qz (enu_from_cam) or heading_deg [pitch_deg roll_deg], optional "
      "fx,fy,cx,cy; the simulator's streetview.csv works as is. SIFT features and footprints "
      "stored; re-importing a source replaces it",
      MapCliArgs::Command::kImportStreetView);
  streetview->add_option("FILES", p->inputs, "Street-view CSV files")->required();
  streetview->add_option("--name", p->source_name,
                         "Source name, the prefix of the views' names (default: the CSV's stem; "
                         "one input only)")
      ->check([](const std::string& v) { return v.empty() ? "--name is empty" : ""; });
  streetview->add_option("--max-features", p->max_features,
                         "SIFT features per image (default 3000)")
      ->check(CLI::PositiveNumber);
  streetview->add_option("--view-range-m", p->view_range_m,
                         "Footprint depth along the view, metres (default 60)")
      ->check(CLI::PositiveNumber);
  streetview->add_option("--hfov-deg", p->hfov_deg,
                         "Horizontal field of view of rows without fx (default 60)")
      ->check(CLI::Range(1.0, 179.0));
  cli::AddVersionFlags(app);
}

// Parses `args`: the arguments, or the exit code to return at once (help / version printed on
// `out`, usage errors on `err`).
std::variant<int, MapCliArgs> ParseOrExit(const std::vector<std::string>& args,
                                          std::ostream& out, std::ostream& err) {
  MapCliArgs parsed;
  MapCliApp cli_app(&parsed);
  if (std::optional<int> code = cli::Parse(cli_app.app, args, out, err)) return *code;
  for (const auto& [sub, command] : cli_app.commands) {
    if (sub->parsed()) parsed.command = command;
  }
  if (parsed.command == MapCliArgs::Command::kInit) {
    absl::StatusOr<std::vector<double>> origin = ParseOrigin(cli_app.origin);
    if (!origin.ok()) return cli::UsageError(err, kProgram, origin.status().message());
    parsed.has_origin = true;
    parsed.origin_latitude_deg = (*origin)[0];
    parsed.origin_longitude_deg = (*origin)[1];
    parsed.origin_height_m = (*origin)[2];
  }
  if (!parsed.source_name.empty() && parsed.inputs.size() > 1) {
    return cli::UsageError(err, kProgram, "--name needs a single input");
  }
  return parsed;
}

}  // namespace

absl::StatusOr<MapCliArgs> ParseMapCliArgs(const std::vector<std::string>& args) {
  std::ostringstream out, err;
  std::variant<int, MapCliArgs> result = ParseOrExit(args, out, err);
  if (const int* code = std::get_if<int>(&result)) {
    if (*code == kExitOk) return MapCliArgs{};  // help or version: command kHelp
    std::string message = err.str();
    message = message.substr(0, message.find('\n'));
    const std::string prefix = absl::StrCat(kProgram, ": ");
    if (absl::StartsWith(message, prefix)) message.erase(0, prefix.size());
    return absl::InvalidArgumentError(message);
  }
  return std::get<MapCliArgs>(std::move(result));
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
  std::variant<int, MapCliArgs> result = ParseOrExit(args, out, err);
  if (const int* code = std::get_if<int>(&result)) return *code;
  const MapCliArgs& parsed = std::get<MapCliArgs>(result);
  absl::Status status;
  switch (parsed.command) {
    case MapCliArgs::Command::kHelp:
      return kExitOk;
    case MapCliArgs::Command::kInit:
      status = RunInit(parsed, out);
      break;
    case MapCliArgs::Command::kInfo:
      status = RunInfo(parsed, out);
      break;
    case MapCliArgs::Command::kSessions:
      status = RunSessions(parsed, out);
      break;
    case MapCliArgs::Command::kImportOrtho:
    case MapCliArgs::Command::kImportWorldFile:
    case MapCliArgs::Command::kImportXyz:
    case MapCliArgs::Command::kImportDem:
    case MapCliArgs::Command::kImportLandmarks:
    case MapCliArgs::Command::kImportMarkers:
    case MapCliArgs::Command::kImportStreetView:
      status = RunMapImport(parsed, out);
      break;
  }
  if (!status.ok()) {
    return cli::Fail(err, kProgram, absl::StrCat(CommandName(parsed.command), ": ",
                                                 status.message()));
  }
  return kExitOk;
}

}  // namespace geoloc
