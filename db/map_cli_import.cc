// geoloc-map import-ortho / import-worldfile / import-xyz / import-dem (db/map_cli.h): maps the
// command-line options onto the importers (db/importers/ortho_importer.h) and prints one line
// per imported source.
#include <memory>
#include <ostream>

#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/geo/geodetic.h"
#include "common/util/status_macros.h"
#include "db/importers/ortho_importer.h"
#include "db/map_cli.h"
#include "db/sqlite_database.h"

namespace geoloc {
namespace {

absl::StatusOr<OrthoImportOptions> OrthoOptions(const MapCliArgs& args) {
  OrthoImportOptions options;
  if (args.tile_px > 0) options.tile_px = args.tile_px;
  if (args.overlap_px >= 0) options.overlap_px = args.overlap_px;
  if (args.max_features >= 0) options.features.max_features = args.max_features;
  if (!args.detectors.empty()) {
    options.detectors.clear();
    if (args.detectors != "none") {
      const std::vector<std::string> names = absl::StrSplit(args.detectors, ',');
      for (const std::string& name : names) {
        GEOLOC_ASSIGN_OR_RETURN(FeatureDetector detector, ParseFeatureDetector(name));
        options.detectors.push_back(detector);
      }
    }
  }
  options.source_name = args.source_name;
  options.crs_override = args.crs;
  options.jpeg = args.jpeg;
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  return options;
}

void PrintReport(const std::string& input, const ImportReport& r, const char* what,
                 std::ostream& out) {
  out << absl::StrFormat(
      "imported %s as %s: %d %s (%d replaced, %d skipped), %d features, %.3f m/px, %s, "
      "ENU [%.1f, %.1f] x [%.1f, %.1f]\n",
      input, r.source_name, r.tiles, what, r.replaced, r.skipped_tiles, r.features, r.gsd_m,
      r.crs.size() > 40 ? "custom CRS" : r.crs, r.coverage.min_east_m, r.coverage.max_east_m,
      r.coverage.min_north_m, r.coverage.max_north_m);
}

}  // namespace

absl::Status RunMapImport(const MapCliArgs& args, std::ostream& out) {
  if (args.command == MapCliArgs::Command::kImportWorldFile && args.crs.empty()) {
    return absl::InvalidArgumentError("import-worldfile needs --crs (world files hold no CRS)");
  }
  DatabaseOptions db_options;  // must exist: created by init
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<SqliteDatabase> db,
                          SqliteDatabase::Open(args.map_path, db_options));
  GEOLOC_ASSIGN_OR_RETURN(MapMeta meta, db->GetMapMeta());
  const LocalFrame frame(
      GeodeticPoint{meta.origin_latitude_deg, meta.origin_longitude_deg, meta.origin_height_m});
  for (const std::string& input : args.inputs) {
    absl::StatusOr<ImportReport> report;
    if (args.command == MapCliArgs::Command::kImportDem) {
      DemImportOptions options;
      if (args.tile_px > 0) options.tile_px = args.tile_px;
      options.geoid_offset_m = args.geoid_offset_m;
      options.source_name = args.source_name;
      options.crs_override = args.crs;
      report = ImportDemFile(db.get(), frame, input, options);
    } else {
      GEOLOC_ASSIGN_OR_RETURN(OrthoImportOptions options, OrthoOptions(args));
      report = args.command == MapCliArgs::Command::kImportXyz
                   ? ImportXyzDirectory(db.get(), frame, input, args.zoom, options)
                   : ImportOrthoFile(db.get(), frame, input, options);
    }
    if (!report.ok()) {
      return absl::Status(report.status().code(),
                          absl::StrFormat("%s: %s (map unchanged by this input)", input,
                                          report.status().message()));
    }
    PrintReport(input, *report,
                args.command == MapCliArgs::Command::kImportDem ? "DEM tiles" : "tiles", out);
  }
  return db->Checkpoint();
}

}  // namespace geoloc
