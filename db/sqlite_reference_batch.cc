// SqliteDatabase, part 4: the ReferenceBatch (one write transaction holding the store's lock,
// used by geoloc-map imports so a whole file lands or nothing does), DEM tiles (insert, range
// query) and deletion of tiles by name prefix (idempotent re-import).
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "db/record_checks.h"
#include "db/sqlite_database.h"
#include "db/sqlite_statement.h"
#include <sqlite3.h>

namespace geoloc {

class SqliteReferenceBatch : public ReferenceBatch {
 public:
  SqliteReferenceBatch(SqliteDatabase* db, std::unique_lock<std::mutex> lock,
                       Transaction transaction)
      : db_(db), lock_(std::move(lock)), transaction_(std::move(transaction)) {}

  absl::StatusOr<int64_t> InsertOrthoTile(const OrthoTileRecord& tile) override {
    GEOLOC_RETURN_IF_ERROR(CheckOpen());
    return db_->InsertOrthoTileLocked(tile);
  }
  absl::Status InsertFeatures(const FeatureRecord& features) override {
    GEOLOC_RETURN_IF_ERROR(CheckOpen());
    return db_->InsertFeaturesLocked(features);
  }
  absl::StatusOr<int64_t> InsertDemTile(const DemTileRecord& tile) override {
    GEOLOC_RETURN_IF_ERROR(CheckOpen());
    return db_->InsertDemTileLocked(tile);
  }
  absl::StatusOr<int> DeleteOrthoTilesByPrefix(const std::string& prefix) override {
    return DeleteByPrefix("ortho_tiles", prefix);
  }
  absl::StatusOr<int> DeleteDemTilesByPrefix(const std::string& prefix) override {
    return DeleteByPrefix("dem_tiles", prefix);
  }
  absl::StatusOr<int64_t> InsertStreetView(const StreetViewRecord& view) override {
    GEOLOC_RETURN_IF_ERROR(CheckOpen());
    return db_->InsertStreetViewLocked(view);
  }
  absl::StatusOr<int> DeleteStreetViewsByPrefix(const std::string& prefix) override {
    return DeleteByPrefix("street_views", prefix);
  }
  absl::Status Commit() override {
    GEOLOC_RETURN_IF_ERROR(CheckOpen());
    GEOLOC_RETURN_IF_ERROR(transaction_.Commit());
    committed_ = true;
    lock_.unlock();
    return absl::OkStatus();
  }

 private:
  absl::Status CheckOpen() const {
    if (committed_) return absl::FailedPreconditionError("reference batch already committed");
    return absl::OkStatus();
  }
  absl::StatusOr<int> DeleteByPrefix(const char* table, const std::string& prefix) {
    GEOLOC_RETURN_IF_ERROR(CheckOpen());
    if (prefix.empty()) return absl::InvalidArgumentError("delete prefix must not be empty");
    // substr() compares bytes exactly (LIKE would treat % and _ as wildcards).
    GEOLOC_ASSIGN_OR_RETURN(
        Statement remove,
        Statement::Prepare(db_->db_, absl::StrCat("DELETE FROM ", table,
                                                  " WHERE substr(name, 1, length(?1)) = ?1")));
    GEOLOC_RETURN_IF_ERROR(remove.BindText(1, prefix).Run());
    return sqlite3_changes(db_->db_);
  }

  SqliteDatabase* db_;
  std::unique_lock<std::mutex> lock_;
  Transaction transaction_;  // rolls back in its destructor unless committed
  bool committed_ = false;
};

absl::StatusOr<std::unique_ptr<ReferenceBatch>> SqliteDatabase::BeginReferenceBatch() {
  std::unique_lock<std::mutex> lock(mutex_);
  if (read_only_) return absl::FailedPreconditionError("map file is open read-only");
  GEOLOC_ASSIGN_OR_RETURN(Transaction transaction, Transaction::Begin(db_));
  return std::unique_ptr<ReferenceBatch>(
      new SqliteReferenceBatch(this, std::move(lock), std::move(transaction)));
}

absl::StatusOr<int64_t> SqliteDatabase::InsertDemTileLocked(const DemTileRecord& tile) {
  if (tile.name.empty()) return absl::InvalidArgumentError("DEM tile name must not be empty");
  GEOLOC_RETURN_IF_ERROR(internal::CheckFinite(tile.geotransform, 6, "DEM tile geotransform"));
  GEOLOC_RETURN_IF_ERROR(internal::CheckEnuBox(tile.footprint, "DEM tile footprint"));
  if (tile.width_px <= 0 || tile.height_px <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("DEM tile size ", tile.width_px, "x", tile.height_px, " must be positive"));
  }
  const size_t expected = 4 * static_cast<size_t>(tile.width_px) * tile.height_px;
  if (tile.heights.size() != expected) {
    return absl::InvalidArgumentError(
        absl::StrCat("DEM heights blob has ", tile.heights.size(), " bytes, expected ", expected));
  }
  GEOLOC_ASSIGN_OR_RETURN(
      Statement insert,
      Statement::Prepare(
          db_,
          "INSERT INTO dem_tiles (name, crs, gt0, gt1, gt2, gt3, gt4, gt5, width_px, height_px,"
          " heights, min_e, max_e, min_n, max_n)"
          " VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15)"));
  insert.BindText(1, tile.name).BindText(2, tile.crs);
  for (int i = 0; i < 6; ++i) insert.BindDouble(3 + i, tile.geotransform[i]);
  GEOLOC_RETURN_IF_ERROR(insert.BindInt64(9, tile.width_px)
                             .BindInt64(10, tile.height_px)
                             .BindBlob(11, tile.heights)
                             .BindDouble(12, tile.footprint.min_east_m)
                             .BindDouble(13, tile.footprint.max_east_m)
                             .BindDouble(14, tile.footprint.min_north_m)
                             .BindDouble(15, tile.footprint.max_north_m)
                             .Run());
  return sqlite3_last_insert_rowid(db_);
}

absl::StatusOr<std::vector<DemTileRecord>> SqliteDatabase::QueryDemTiles(const EnuBox& box,
                                                                         size_t limit) {
  GEOLOC_RETURN_IF_ERROR(internal::CheckEnuBox(box, "query box"));
  std::vector<DemTileRecord> result;
  if (limit == 0) return result;
  const int64_t sql_limit = static_cast<int64_t>(
      std::min<uint64_t>(limit, static_cast<uint64_t>(std::numeric_limits<int64_t>::max())));
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(
      Statement select,
      Statement::Prepare(
          db_,
          "SELECT id, name, crs, gt0, gt1, gt2, gt3, gt4, gt5, width_px, height_px, heights,"
          " min_e, max_e, min_n, max_n FROM dem_tiles"
          " WHERE max_e >= ?1 AND min_e <= ?2 AND max_n >= ?3 AND min_n <= ?4"
          " ORDER BY id LIMIT ?5"));
  select.BindDouble(1, box.min_east_m)
      .BindDouble(2, box.max_east_m)
      .BindDouble(3, box.min_north_m)
      .BindDouble(4, box.max_north_m)
      .BindInt64(5, sql_limit);
  while (true) {
    GEOLOC_ASSIGN_OR_RETURN(bool row, select.Step());
    if (!row) break;
    DemTileRecord& tile = result.emplace_back();
    tile.id = select.ColumnInt64(0);
    tile.name = select.ColumnText(1);
    tile.crs = select.ColumnText(2);
    for (int i = 0; i < 6; ++i) tile.geotransform[i] = select.ColumnDouble(3 + i);
    tile.width_px = static_cast<int>(select.ColumnInt64(9));
    tile.height_px = static_cast<int>(select.ColumnInt64(10));
    tile.heights = select.ColumnBlob(11);
    tile.footprint.min_east_m = select.ColumnDouble(12);
    tile.footprint.max_east_m = select.ColumnDouble(13);
    tile.footprint.min_north_m = select.ColumnDouble(14);
    tile.footprint.max_north_m = select.ColumnDouble(15);
  }
  return result;
}

}  // namespace geoloc
