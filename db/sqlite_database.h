// SqliteDatabase: the Database (db/database.h) over one SQLite file. One connection guarded by
// a mutex (every method is thread-safe); WAL journal with synchronous=FULL so a returned OK is
// committed and durable; foreign keys on; every write that touches several rows runs in one
// transaction. Methods are implemented in sqlite_database.cc (open, map metadata, footprints),
// sqlite_references.cc (reference data, features) and sqlite_results_log.cc (sessions, ...).
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "db/database.h"

struct sqlite3;

namespace geoloc {

// A session with the sizes of its logs (geoloc-map sessions).
struct SessionSummary {
  SessionRecord session;
  uint64_t keyframes = 0, poses = 0, objects = 0;
};

struct ResultsCounts {
  uint64_t sessions = 0, keyframes = 0, poses = 0, objects = 0;
};

// Input checks beyond the schema (all INVALID_ARGUMENT with the offending field named):
// footprints finite with min <= max; latitudes in [-90, 90], longitudes in [-180, 180]; names,
// dictionaries and detectors non-empty; marker size_m > 0; feature blobs sized count * 16 bytes
// (keypoints) and count * descriptor_bytes (descriptors); keyframe seq >= 1 and every uint64
// at most INT64_MAX. Inserting features for a reference that does not exist, or any results row
// for a session that does not exist, is NOT_FOUND; a duplicate (session, seq), marker
// (dictionary, marker_id), ortho tile name or (kind, reference, detector) is ALREADY_EXISTS.
// DEM tile heights must hold width * height float32 (INVALID_ARGUMENT otherwise).
// CreateSession generates a random public_id / resume_token when they are empty and always
// starts last_seq at 0. InitMap generates map_id and created_utc when empty. QueryFootprints
// treats boxes as closed (touching counts) and returns no rows for limit 0.
class SqliteDatabase : public Database {
 public:
  // As OpenDatabase (db/database.h), but typed so callers can use the extras below.
  static absl::StatusOr<std::unique_ptr<SqliteDatabase>> Open(const std::string& path,
                                                             const DatabaseOptions& options);
  ~SqliteDatabase() override;
  SqliteDatabase(const SqliteDatabase&) = delete;
  SqliteDatabase& operator=(const SqliteDatabase&) = delete;

  absl::StatusOr<MapMeta> GetMapMeta() override;
  absl::Status InitMap(const MapMeta& meta) override;
  absl::StatusOr<ReferenceCounts> CountReferences() override;
  absl::StatusOr<std::vector<ReferenceFootprint>> CoveragePerKind() override;
  absl::StatusOr<std::vector<ReferenceFootprint>> QueryFootprints(const EnuBox& box,
                                                                  ReferenceKind kind,
                                                                  size_t limit) override;

  absl::StatusOr<int64_t> InsertOrthoTile(const OrthoTileRecord& tile) override;
  absl::StatusOr<int64_t> InsertStreetView(const StreetViewRecord& view) override;
  absl::StatusOr<int64_t> InsertLandmark(const LandmarkRecord& landmark) override;
  absl::StatusOr<int64_t> InsertMarker(const MarkerRecord& marker) override;
  absl::Status InsertFeatures(const FeatureRecord& features) override;
  absl::StatusOr<OrthoTileRecord> GetOrthoTile(int64_t id) override;
  absl::StatusOr<StreetViewRecord> GetStreetView(int64_t id) override;
  absl::StatusOr<LandmarkRecord> GetLandmark(int64_t id) override;
  absl::StatusOr<MarkerRecord> GetMarker(int64_t id) override;
  absl::StatusOr<FeatureRecord> GetFeatures(ReferenceKind kind, int64_t reference_id,
                                            const std::string& detector) override;
  absl::StatusOr<std::unique_ptr<ReferenceBatch>> BeginReferenceBatch() override;
  absl::StatusOr<std::vector<DemTileRecord>> QueryDemTiles(const EnuBox& box,
                                                           size_t limit) override;

  absl::StatusOr<SessionRecord> CreateSession(const SessionRecord& session) override;
  absl::StatusOr<SessionRecord> FindSessionByResumeToken(const std::string& token) override;
  absl::StatusOr<SessionRecord> GetSession(int64_t session_id) override;
  absl::Status EndSession(int64_t session_id, double ended_unix_s) override;
  absl::Status AppendKeyframe(const KeyframeRecord& keyframe) override;
  absl::Status UpsertPose(const PoseRecord& pose) override;
  absl::Status UpsertObject(const ObjectRecord& object) override;
  absl::StatusOr<std::vector<KeyframeRecord>> ListKeyframes(int64_t session_id) override;
  absl::StatusOr<std::vector<PoseRecord>> ListPoses(int64_t session_id) override;
  absl::StatusOr<std::vector<ObjectRecord>> ListObjects(int64_t session_id) override;
  absl::Status UpsertFusionInputs(const FusionInputsRecord& inputs) override;
  absl::Status UpsertFusionInputsAndPose(const FusionInputsRecord& inputs,
                                         const PoseRecord& pose) override;
  absl::StatusOr<std::vector<FusionInputsRecord>> ListFusionInputs(int64_t session_id) override;

  absl::Status Checkpoint() override;

  // Extras (not in Database): schema version of the open file (PRAGMA user_version).
  absl::StatusOr<int> SchemaVersion();
  // Every session ordered by id, with keyframe / pose / object counts.
  absl::StatusOr<std::vector<SessionSummary>> ListSessions();
  absl::StatusOr<ResultsCounts> CountResults();
  const std::string& path() const { return path_; }

 private:
  SqliteDatabase(sqlite3* db, std::string path, bool read_only)
      : db_(db), path_(std::move(path)), read_only_(read_only) {}

  friend class SqliteReferenceBatch;  // sqlite_reference_batch.cc

  // Helpers called with mutex_ held (the batch calls the Locked inserts inside its transaction;
  // their own Transaction nests as a SAVEPOINT there).
  absl::StatusOr<int64_t> InsertOrthoTileLocked(const OrthoTileRecord& tile);
  absl::StatusOr<int64_t> InsertStreetViewLocked(const StreetViewRecord& view);
  absl::Status InsertFeaturesLocked(const FeatureRecord& features);
  absl::StatusOr<int64_t> InsertDemTileLocked(const DemTileRecord& tile);
  absl::Status InsertFootprintLocked(ReferenceKind kind, int64_t reference_id,
                                     const EnuBox& box);
  absl::StatusOr<EnuBox> GetFootprintLocked(ReferenceKind kind, int64_t reference_id);
  absl::Status CheckSessionExistsLocked(int64_t session_id);
  // The results-log writes inside a transaction the caller holds.
  absl::Status UpsertPoseLocked(const PoseRecord& pose);
  absl::Status UpsertFusionInputsLocked(const FusionInputsRecord& inputs, const std::string& encoded);

  std::mutex mutex_;
  sqlite3* db_;  // owned; closed in the destructor
  const std::string path_;
  const bool read_only_;
};

// Random lowercase hex string of 2 * `bytes` characters from std::random_device; INTERNAL
// when the device is unavailable.
absl::StatusOr<std::string> RandomHex(int bytes);

}  // namespace geoloc
