// geoloc-map import-ortho / import-worldfile / import-xyz / import-dem (db/map_cli.h): maps the
// command-line options onto the importers (db/importers/ortho_importer.h) and prints one line
// per imported source.
#include <cmath>
#include <memory>
#include <optional>
#include <ostream>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/geo/geodetic.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "db/importers/landmark_importer.h"
#include "db/importers/ortho_importer.h"
#include "db/importers/streetview_importer.h"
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

// Every row of a marker CSV as a MarkerRecord (validated: sizes, WGS84 range, rotation), or
// INVALID_ARGUMENT naming the file and line; nothing is written until all rows are good.
absl::StatusOr<std::vector<MarkerRecord>> ReadMarkerCsv(const std::string& path,
                                                        const LocalFrame& frame) {
  GEOLOC_ASSIGN_OR_RETURN(const CsvTable table, CsvTable::Read(path));
  // Short names (lat, lon, h) or the simulator's world/markers.csv ones (latitude_deg, ...).
  const bool long_names = !table.HasColumn("lat") && table.HasColumn("latitude_deg");
  const char* lat = long_names ? "latitude_deg" : "lat";
  const char* lon = long_names ? "longitude_deg" : "lon";
  const char* h = long_names ? "height_m" : "h";
  GEOLOC_RETURN_IF_ERROR(table.RequireColumns({"dictionary", "marker_id", "size_m", lat, lon, h}));
  std::vector<MarkerRecord> records;
  for (size_t row = 0; row < table.num_rows(); ++row) {
    MarkerRecord r;
    r.dictionary = table.Cell(row, "dictionary");
    if (!absl::StartsWith(r.dictionary, "DICT_")) {
      return absl::InvalidArgumentError(absl::StrCat(
          table.Where(row), "dictionary '", r.dictionary, "' is not an OpenCV DICT_* name"));
    }
    GEOLOC_ASSIGN_OR_RETURN(const int64_t id, table.Int64(row, "marker_id"));
    GEOLOC_ASSIGN_OR_RETURN(r.size_m, table.Double(row, "size_m"));
    GEOLOC_ASSIGN_OR_RETURN(r.latitude_deg, table.Double(row, lat));
    GEOLOC_ASSIGN_OR_RETURN(r.longitude_deg, table.Double(row, lon));
    GEOLOC_ASSIGN_OR_RETURN(r.height_m, table.Double(row, h));
    if (id < 0 || id > 100000 || !(r.size_m > 0 && r.size_m < 100) ||
        !(std::abs(r.latitude_deg) <= 90) || !(std::abs(r.longitude_deg) <= 180) ||
        !std::isfinite(r.height_m)) {
      return absl::InvalidArgumentError(absl::StrCat(
          table.Where(row), "marker_id, size_m (0, 100) m, lat, lon or h out of range"));
    }
    r.marker_id = static_cast<int>(id);
    double q[4] = {1, 0, 0, 0};
    const char* names[4] = {"qw", "qx", "qy", "qz"};
    int given = 0;
    for (int k = 0; k < 4; ++k) {
      GEOLOC_ASSIGN_OR_RETURN(const std::optional<double> v, table.OptionalDouble(row, names[k]));
      if (v) q[k] = *v, ++given;
    }
    const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if ((given != 0 && given != 4) || !(std::abs(norm - 1) < 1e-3)) {
      return absl::InvalidArgumentError(
          absl::StrCat(table.Where(row), "qw, qx, qy, qz must all be given and of unit norm"));
    }
    for (int k = 0; k < 4; ++k) r.enu_from_marker_q[k] = q[k] / norm;
    const Eigen::Vector3d c = frame.ToEnu({r.latitude_deg, r.longitude_deg, r.height_m});
    r.footprint = {c.x() - r.size_m, c.y() - r.size_m, c.x() + r.size_m, c.y() + r.size_m};
    records.push_back(r);
  }
  if (records.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": no markers"));
  return records;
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
  if (args.command == MapCliArgs::Command::kImportMarkers) {
    for (const std::string& input : args.inputs) {
      absl::StatusOr<std::vector<MarkerRecord>> records = ReadMarkerCsv(input, frame);
      if (!records.ok()) {
        return absl::Status(records.status().code(),
                            absl::StrFormat("%s: %s (map unchanged by this input)", input,
                                            records.status().message()));
      }
      for (const MarkerRecord& r : *records) {
        GEOLOC_ASSIGN_OR_RETURN(const int64_t id, db->InsertMarker(r));
        (void)id;
      }
      out << absl::StrFormat("imported %s: %d surveyed markers\n", input, records->size());
    }
    return db->Checkpoint();
  }
  if (args.command == MapCliArgs::Command::kImportStreetView) {
    if (!args.source_name.empty() && args.inputs.size() != 1) {
      return absl::InvalidArgumentError("import-streetview: --name needs exactly one input");
    }
    StreetViewImportOptions options;
    options.source = args.source_name;
    if (args.max_features > 0) options.features.max_features = args.max_features;
    if (args.view_range_m > 0) options.view_range_m = args.view_range_m;
    if (args.hfov_deg > 0) options.default_hfov_deg = args.hfov_deg;
    for (const std::string& input : args.inputs) {
      absl::StatusOr<StreetViewImportReport> r =
          ImportStreetViewCsv(db.get(), frame, input, options);
      if (!r.ok()) {
        return absl::Status(r.status().code(),
                            absl::StrFormat("%s: %s (map unchanged by this input)", input,
                                            r.status().message()));
      }
      out << absl::StrFormat(
          "imported %s as source \"%s\": %d street views (%d replaced), %d SIFT features, "
          "ENU [%.1f, %.1f] x [%.1f, %.1f]\n",
          input, r->source, r->imported, r->replaced, r->features, r->coverage.min_east_m,
          r->coverage.max_east_m, r->coverage.min_north_m, r->coverage.max_north_m);
    }
    return db->Checkpoint();
  }
  if (args.command == MapCliArgs::Command::kImportLandmarks) {
    if (!args.gcp_files.empty() && args.gcp_files.size() != args.inputs.size()) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "import-landmarks: %d images but %d --gcps files (one per image, in order)",
          args.inputs.size(), args.gcp_files.size()));
    }
    if (!args.source_name.empty() && args.inputs.size() != 1) {
      return absl::InvalidArgumentError("import-landmarks: --name needs exactly one input");
    }
    LandmarkImportOptions options;
    options.name = args.source_name;
    if (args.max_residual_px > 0) options.max_residual_px = args.max_residual_px;
    options.height_m = args.gcp_height_m;
    options.crs_override = args.crs;
    for (size_t i = 0; i < args.inputs.size(); ++i) {
      const std::string& input = args.inputs[i];
      absl::StatusOr<LandmarkImportReport> r =
          args.gcp_files.empty()
              ? ImportLandmarkGeoTiff(db.get(), frame, input, options)
              : ImportLandmarkFiles(db.get(), frame, input, args.gcp_files[i], options);
      if (!r.ok()) {
        return absl::Status(r.status().code(),
                            absl::StrFormat("%s: %s (map unchanged by this input)", input,
                                            r.status().message()));
      }
      out << absl::StrFormat(
          "imported %s as landmark %d \"%s\": %d GCPs (largest residual %.2f m, condition "
          "%.0f), %d AKAZE features, %.3f m/px, ENU [%.1f, %.1f] x [%.1f, %.1f]\n",
          input, r->landmark_id, r->name, r->gcps, r->max_residual_m, r->condition_number,
          r->features, r->gsd_m, r->footprint.min_east_m, r->footprint.max_east_m,
          r->footprint.min_north_m, r->footprint.max_north_m);
    }
    return db->Checkpoint();
  }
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
