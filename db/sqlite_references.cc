// SqliteDatabase, part 2: reference data (ortho tiles, street views, landmarks with GCPs,
// markers) and their precomputed features. Each insert writes the row and its footprint (both
// footprint tables) in one transaction.
#include <cmath>
#include <string>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "db/record_checks.h"
#include "db/sqlite_database.h"
#include "db/sqlite_statement.h"
#include <sqlite3.h>

namespace geoloc {
namespace {

constexpr size_t kKeypointBytes = 4 * sizeof(float);  // x, y, size, angle

absl::Status CheckNonEmpty(const std::string& value, const char* what) {
  if (value.empty()) return absl::InvalidArgumentError(absl::StrCat(what, " must not be empty"));
  return absl::OkStatus();
}

absl::Status NotFound(const char* what, int64_t id) {
  return absl::NotFoundError(absl::StrCat(what, " ", id, " not found"));
}

}  // namespace

absl::StatusOr<int64_t> SqliteDatabase::InsertOrthoTile(const OrthoTileRecord& tile) {
  std::lock_guard<std::mutex> lock(mutex_);
  return InsertOrthoTileLocked(tile);
}

absl::StatusOr<int64_t> SqliteDatabase::InsertOrthoTileLocked(const OrthoTileRecord& tile) {
  GEOLOC_RETURN_IF_ERROR(CheckNonEmpty(tile.name, "ortho tile name"));
  GEOLOC_RETURN_IF_ERROR(internal::CheckFinite(tile.geotransform, 6, "ortho tile geotransform"));
  GEOLOC_RETURN_IF_ERROR(internal::CheckEnuBox(tile.footprint, "ortho tile footprint"));
  GEOLOC_ASSIGN_OR_RETURN(Transaction transaction, Transaction::Begin(db_));
  GEOLOC_ASSIGN_OR_RETURN(Statement insert, Statement::Prepare(db_,
      "INSERT INTO ortho_tiles (name, crs, gt0, gt1, gt2, gt3, gt4, gt5, width_px, height_px,"
      " image) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)"));
  insert.BindText(1, tile.name).BindText(2, tile.crs);
  for (int i = 0; i < 6; ++i) insert.BindDouble(3 + i, tile.geotransform[i]);
  GEOLOC_RETURN_IF_ERROR(insert.BindInt64(9, tile.width_px)
                             .BindInt64(10, tile.height_px)
                             .BindBlob(11, tile.image_png)
                             .Run());
  int64_t id = sqlite3_last_insert_rowid(db_);
  GEOLOC_RETURN_IF_ERROR(InsertFootprintLocked(ReferenceKind::kOrthoTile, id, tile.footprint));
  GEOLOC_RETURN_IF_ERROR(transaction.Commit());
  return id;
}

absl::StatusOr<OrthoTileRecord> SqliteDatabase::GetOrthoTile(int64_t id) {
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Statement select, Statement::Prepare(db_,
      "SELECT name, crs, gt0, gt1, gt2, gt3, gt4, gt5, width_px, height_px, image"
      " FROM ortho_tiles WHERE id = ?1"));
  select.BindInt64(1, id);
  GEOLOC_ASSIGN_OR_RETURN(bool row, select.Step());
  if (!row) return NotFound("ortho tile", id);
  OrthoTileRecord tile;
  tile.id = id;
  tile.name = select.ColumnText(0);
  tile.crs = select.ColumnText(1);
  for (int i = 0; i < 6; ++i) tile.geotransform[i] = select.ColumnDouble(2 + i);
  tile.width_px = static_cast<int>(select.ColumnInt64(8));
  tile.height_px = static_cast<int>(select.ColumnInt64(9));
  tile.image_png = select.ColumnBlob(10);
  GEOLOC_ASSIGN_OR_RETURN(tile.footprint, GetFootprintLocked(ReferenceKind::kOrthoTile, id));
  return tile;
}

absl::StatusOr<int64_t> SqliteDatabase::InsertStreetView(const StreetViewRecord& view) {
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Transaction transaction, Transaction::Begin(db_));
  GEOLOC_ASSIGN_OR_RETURN(const int64_t id, InsertStreetViewLocked(view));
  GEOLOC_RETURN_IF_ERROR(transaction.Commit());
  return id;
}

absl::StatusOr<int64_t> SqliteDatabase::InsertStreetViewLocked(const StreetViewRecord& view) {
  GEOLOC_RETURN_IF_ERROR(CheckNonEmpty(view.name, "street view name"));
  GEOLOC_RETURN_IF_ERROR(
      internal::CheckGeodetic(view.latitude_deg, view.longitude_deg, view.height_m,
                              "street view"));
  GEOLOC_RETURN_IF_ERROR(internal::CheckFinite(view.enu_from_cam_q, 4, "street view q"));
  const double intrinsics[4] = {view.fx_px, view.fy_px, view.cx_px, view.cy_px};
  GEOLOC_RETURN_IF_ERROR(internal::CheckFinite(intrinsics, 4, "street view intrinsics"));
  GEOLOC_RETURN_IF_ERROR(internal::CheckEnuBox(view.footprint, "street view footprint"));
  GEOLOC_ASSIGN_OR_RETURN(Statement insert, Statement::Prepare(db_,
      "INSERT INTO street_views (name, latitude_deg, longitude_deg, height_m, q_w, q_x, q_y, q_z,"
      " fx_px, fy_px, cx_px, cy_px, width_px, height_px, image)"
      " VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15)"));
  insert.BindText(1, view.name)
      .BindDouble(2, view.latitude_deg)
      .BindDouble(3, view.longitude_deg)
      .BindDouble(4, view.height_m);
  for (int i = 0; i < 4; ++i) insert.BindDouble(5 + i, view.enu_from_cam_q[i]);
  for (int i = 0; i < 4; ++i) insert.BindDouble(9 + i, intrinsics[i]);
  GEOLOC_RETURN_IF_ERROR(insert.BindInt64(13, view.width_px)
                             .BindInt64(14, view.height_px)
                             .BindBlob(15, view.image_jpeg)
                             .Run());
  int64_t id = sqlite3_last_insert_rowid(db_);
  GEOLOC_RETURN_IF_ERROR(InsertFootprintLocked(ReferenceKind::kStreetView, id, view.footprint));
  return id;
}

absl::StatusOr<StreetViewRecord> SqliteDatabase::GetStreetView(int64_t id) {
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Statement select, Statement::Prepare(db_,
      "SELECT name, latitude_deg, longitude_deg, height_m, q_w, q_x, q_y, q_z,"
      " fx_px, fy_px, cx_px, cy_px, width_px, height_px, image FROM street_views WHERE id = ?1"));
  select.BindInt64(1, id);
  GEOLOC_ASSIGN_OR_RETURN(bool row, select.Step());
  if (!row) return NotFound("street view", id);
  StreetViewRecord view;
  view.id = id;
  view.name = select.ColumnText(0);
  view.latitude_deg = select.ColumnDouble(1);
  view.longitude_deg = select.ColumnDouble(2);
  view.height_m = select.ColumnDouble(3);
  for (int i = 0; i < 4; ++i) view.enu_from_cam_q[i] = select.ColumnDouble(4 + i);
  view.fx_px = select.ColumnDouble(8);
  view.fy_px = select.ColumnDouble(9);
  view.cx_px = select.ColumnDouble(10);
  view.cy_px = select.ColumnDouble(11);
  view.width_px = static_cast<int>(select.ColumnInt64(12));
  view.height_px = static_cast<int>(select.ColumnInt64(13));
  view.image_jpeg = select.ColumnBlob(14);
  GEOLOC_ASSIGN_OR_RETURN(view.footprint, GetFootprintLocked(ReferenceKind::kStreetView, id));
  return view;
}

absl::StatusOr<int64_t> SqliteDatabase::InsertLandmark(const LandmarkRecord& landmark) {
  GEOLOC_RETURN_IF_ERROR(CheckNonEmpty(landmark.name, "landmark name"));
  for (const GroundControlPoint& gcp : landmark.gcps) {
    GEOLOC_RETURN_IF_ERROR(
        internal::CheckGeodetic(gcp.latitude_deg, gcp.longitude_deg, gcp.height_m,
                                "landmark GCP"));
    const double pixel[2] = {gcp.u_px, gcp.v_px};
    GEOLOC_RETURN_IF_ERROR(internal::CheckFinite(pixel, 2, "landmark GCP pixel"));
  }
  GEOLOC_RETURN_IF_ERROR(internal::CheckEnuBox(landmark.footprint, "landmark footprint"));
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Transaction transaction, Transaction::Begin(db_));
  GEOLOC_ASSIGN_OR_RETURN(Statement insert, Statement::Prepare(db_,
      "INSERT INTO landmarks (name, image) VALUES (?1, ?2)"));
  GEOLOC_RETURN_IF_ERROR(
      insert.BindText(1, landmark.name).BindBlob(2, landmark.image_png).Run());
  int64_t id = sqlite3_last_insert_rowid(db_);
  GEOLOC_ASSIGN_OR_RETURN(Statement insert_gcp, Statement::Prepare(db_,
      "INSERT INTO landmark_gcps (landmark_id, idx, u_px, v_px, latitude_deg, longitude_deg,"
      " height_m) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)"));
  for (size_t i = 0; i < landmark.gcps.size(); ++i) {
    const GroundControlPoint& gcp = landmark.gcps[i];
    insert_gcp.Reset();
    GEOLOC_RETURN_IF_ERROR(insert_gcp.BindInt64(1, id)
                               .BindInt64(2, static_cast<int64_t>(i))
                               .BindDouble(3, gcp.u_px)
                               .BindDouble(4, gcp.v_px)
                               .BindDouble(5, gcp.latitude_deg)
                               .BindDouble(6, gcp.longitude_deg)
                               .BindDouble(7, gcp.height_m)
                               .Run());
  }
  GEOLOC_RETURN_IF_ERROR(InsertFootprintLocked(ReferenceKind::kLandmark, id, landmark.footprint));
  GEOLOC_RETURN_IF_ERROR(transaction.Commit());
  return id;
}

absl::StatusOr<LandmarkRecord> SqliteDatabase::GetLandmark(int64_t id) {
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Statement select, Statement::Prepare(db_,
      "SELECT name, image FROM landmarks WHERE id = ?1"));
  select.BindInt64(1, id);
  GEOLOC_ASSIGN_OR_RETURN(bool row, select.Step());
  if (!row) return NotFound("landmark", id);
  LandmarkRecord landmark;
  landmark.id = id;
  landmark.name = select.ColumnText(0);
  landmark.image_png = select.ColumnBlob(1);
  GEOLOC_ASSIGN_OR_RETURN(Statement gcps, Statement::Prepare(db_,
      "SELECT u_px, v_px, latitude_deg, longitude_deg, height_m FROM landmark_gcps"
      " WHERE landmark_id = ?1 ORDER BY idx"));
  gcps.BindInt64(1, id);
  while (true) {
    GEOLOC_ASSIGN_OR_RETURN(bool gcp_row, gcps.Step());
    if (!gcp_row) break;
    landmark.gcps.push_back({gcps.ColumnDouble(0), gcps.ColumnDouble(1), gcps.ColumnDouble(2),
                             gcps.ColumnDouble(3), gcps.ColumnDouble(4)});
  }
  GEOLOC_ASSIGN_OR_RETURN(landmark.footprint, GetFootprintLocked(ReferenceKind::kLandmark, id));
  return landmark;
}

absl::StatusOr<int64_t> SqliteDatabase::InsertMarker(const MarkerRecord& marker) {
  GEOLOC_RETURN_IF_ERROR(CheckNonEmpty(marker.dictionary, "marker dictionary"));
  if (marker.marker_id < 0) {
    return absl::InvalidArgumentError(absl::StrCat("marker_id ", marker.marker_id, " < 0"));
  }
  if (!(marker.size_m > 0) || !std::isfinite(marker.size_m)) {
    return absl::InvalidArgumentError(
        absl::StrCat("marker size_m must be positive, got ", marker.size_m));
  }
  GEOLOC_RETURN_IF_ERROR(internal::CheckGeodetic(marker.latitude_deg, marker.longitude_deg,
                                                 marker.height_m, "marker"));
  GEOLOC_RETURN_IF_ERROR(internal::CheckFinite(marker.enu_from_marker_q, 4, "marker q"));
  GEOLOC_RETURN_IF_ERROR(internal::CheckEnuBox(marker.footprint, "marker footprint"));
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Transaction transaction, Transaction::Begin(db_));
  GEOLOC_ASSIGN_OR_RETURN(Statement insert, Statement::Prepare(db_,
      "INSERT INTO markers (dictionary, marker_id, size_m, latitude_deg, longitude_deg, height_m,"
      " q_w, q_x, q_y, q_z) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)"));
  insert.BindText(1, marker.dictionary)
      .BindInt64(2, marker.marker_id)
      .BindDouble(3, marker.size_m)
      .BindDouble(4, marker.latitude_deg)
      .BindDouble(5, marker.longitude_deg)
      .BindDouble(6, marker.height_m);
  for (int i = 0; i < 4; ++i) insert.BindDouble(7 + i, marker.enu_from_marker_q[i]);
  GEOLOC_RETURN_IF_ERROR(insert.Run());
  int64_t id = sqlite3_last_insert_rowid(db_);
  GEOLOC_RETURN_IF_ERROR(InsertFootprintLocked(ReferenceKind::kMarker, id, marker.footprint));
  GEOLOC_RETURN_IF_ERROR(transaction.Commit());
  return id;
}

absl::StatusOr<MarkerRecord> SqliteDatabase::GetMarker(int64_t id) {
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Statement select, Statement::Prepare(db_,
      "SELECT dictionary, marker_id, size_m, latitude_deg, longitude_deg, height_m,"
      " q_w, q_x, q_y, q_z FROM markers WHERE id = ?1"));
  select.BindInt64(1, id);
  GEOLOC_ASSIGN_OR_RETURN(bool row, select.Step());
  if (!row) return NotFound("marker", id);
  MarkerRecord marker;
  marker.id = id;
  marker.dictionary = select.ColumnText(0);
  marker.marker_id = static_cast<int>(select.ColumnInt64(1));
  marker.size_m = select.ColumnDouble(2);
  marker.latitude_deg = select.ColumnDouble(3);
  marker.longitude_deg = select.ColumnDouble(4);
  marker.height_m = select.ColumnDouble(5);
  for (int i = 0; i < 4; ++i) marker.enu_from_marker_q[i] = select.ColumnDouble(6 + i);
  GEOLOC_ASSIGN_OR_RETURN(marker.footprint, GetFootprintLocked(ReferenceKind::kMarker, id));
  return marker;
}

absl::Status SqliteDatabase::InsertFeatures(const FeatureRecord& features) {
  std::lock_guard<std::mutex> lock(mutex_);
  return InsertFeaturesLocked(features);
}

absl::Status SqliteDatabase::InsertFeaturesLocked(const FeatureRecord& features) {
  GEOLOC_RETURN_IF_ERROR(internal::CheckReferenceKind(features.kind));
  GEOLOC_RETURN_IF_ERROR(CheckNonEmpty(features.detector, "feature detector"));
  if (features.count < 0 || features.descriptor_bytes < 0) {
    return absl::InvalidArgumentError("feature count and descriptor_bytes must be >= 0");
  }
  size_t count = static_cast<size_t>(features.count);
  if (features.keypoints.size() != count * kKeypointBytes) {
    return absl::InvalidArgumentError(absl::StrCat(
        "keypoints blob has ", features.keypoints.size(), " bytes, expected count ", count,
        " * ", kKeypointBytes));
  }
  if (features.descriptors.size() != count * static_cast<size_t>(features.descriptor_bytes)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "descriptors blob has ", features.descriptors.size(), " bytes, expected count ", count,
        " * descriptor_bytes ", features.descriptor_bytes));
  }
  GEOLOC_ASSIGN_OR_RETURN(Transaction transaction, Transaction::Begin(db_));
  GEOLOC_ASSIGN_OR_RETURN(Statement exists, Statement::Prepare(db_, absl::StrCat(
      "SELECT 1 FROM ", internal::ReferenceTable(features.kind), " WHERE id = ?1")));
  exists.BindInt64(1, features.reference_id);
  GEOLOC_ASSIGN_OR_RETURN(bool found, exists.Step());
  if (!found) return NotFound(internal::ReferenceTable(features.kind), features.reference_id);
  GEOLOC_ASSIGN_OR_RETURN(Statement insert, Statement::Prepare(db_,
      "INSERT INTO features (kind, reference_id, detector, params, count, keypoints, descriptors,"
      " descriptor_bytes) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)"));
  GEOLOC_RETURN_IF_ERROR(insert.BindInt64(1, static_cast<int>(features.kind))
                             .BindInt64(2, features.reference_id)
                             .BindText(3, features.detector)
                             .BindText(4, features.params)
                             .BindInt64(5, features.count)
                             .BindBlob(6, features.keypoints)
                             .BindBlob(7, features.descriptors)
                             .BindInt64(8, features.descriptor_bytes)
                             .Run());
  return transaction.Commit();
}

absl::StatusOr<FeatureRecord> SqliteDatabase::GetFeatures(ReferenceKind kind,
                                                          int64_t reference_id,
                                                          const std::string& detector) {
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Statement select, Statement::Prepare(db_,
      "SELECT params, count, keypoints, descriptors, descriptor_bytes FROM features"
      " WHERE kind = ?1 AND reference_id = ?2 AND detector = ?3"));
  select.BindInt64(1, static_cast<int>(kind)).BindInt64(2, reference_id).BindText(3, detector);
  GEOLOC_ASSIGN_OR_RETURN(bool row, select.Step());
  if (!row) {
    return absl::NotFoundError(absl::StrCat("no ", detector, " features for kind ",
                                            static_cast<int>(kind), " reference ",
                                            reference_id));
  }
  FeatureRecord features;
  features.kind = kind;
  features.reference_id = reference_id;
  features.detector = detector;
  features.params = select.ColumnText(0);
  features.count = static_cast<int>(select.ColumnInt64(1));
  features.keypoints = select.ColumnBlob(2);
  features.descriptors = select.ColumnBlob(3);
  features.descriptor_bytes = static_cast<int>(select.ColumnInt64(4));
  return features;
}

}  // namespace geoloc
