// The results log as its own store, and the split store the server opens when the results log
// lives apart from the map:
//   map     a SQLite file per region (reference data, footprint R*Tree, DEM), read at serve
//           time, copied onto every host / volume;
//   results sessions, keyframes (and their fusion inputs), poses, objects, in a store named by URL:
//             ""                      the map file itself (one host; today's default)
//             sqlite:///abs/path      a separate SQLite file (one host)
//             postgresql://user@host:port/db[?...]  (postgres:// too) a PostgreSQL database
//                                     shared by replicas on any host (db/postgres_results_log.h)
// Every ResultsLog keeps SqliteDatabase's contract (db/sqlite_database.h): the same input
// checks and status codes, tokens stored hashed (db/token_hash.h), AppendKeyframe atomic with
// last_seq and durable on return.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "db/database.h"
#include "db/sqlite_database.h"

namespace geoloc {

class ResultsLog {
 public:
  virtual ~ResultsLog() = default;
  // As the Database methods of the same names.
  virtual absl::StatusOr<SessionRecord> CreateSession(const SessionRecord& session) = 0;
  virtual absl::StatusOr<SessionRecord> FindSessionByResumeToken(const std::string& token) = 0;
  virtual absl::StatusOr<SessionRecord> GetSession(int64_t session_id) = 0;
  virtual absl::Status EndSession(int64_t session_id, double ended_unix_s) = 0;
  virtual absl::Status AppendKeyframe(const KeyframeRecord& keyframe) = 0;
  virtual absl::Status UpsertPose(const PoseRecord& pose) = 0;
  virtual absl::Status UpsertObject(const ObjectRecord& object) = 0;
  virtual absl::StatusOr<std::vector<KeyframeRecord>> ListKeyframes(int64_t session_id) = 0;
  virtual absl::StatusOr<std::vector<PoseRecord>> ListPoses(int64_t session_id) = 0;
  virtual absl::StatusOr<std::vector<ObjectRecord>> ListObjects(int64_t session_id) = 0;
  virtual absl::Status UpsertFusionInputs(const FusionInputsRecord& inputs) = 0;
  virtual absl::Status UpsertFusionInputsAndPose(const FusionInputsRecord& inputs,
                                                 const PoseRecord& pose) = 0;
  virtual absl::StatusOr<std::vector<FusionInputsRecord>> ListFusionInputs(
      int64_t session_id) = 0;
  // As SqliteDatabase's extras (geoloc-map sessions / info).
  virtual absl::StatusOr<std::vector<SessionSummary>> ListSessions() = 0;
  virtual absl::StatusOr<ResultsCounts> CountResults() = 0;
  // As Database::ClaimSessionWriter / ReleaseSessionWriter.
  virtual absl::Status ClaimSessionWriter(int64_t session_id, double wait_s) = 0;
  virtual void ReleaseSessionWriter(int64_t session_id) = 0;
  // Where the log lives, without credentials (logs, geoloc-map).
  virtual std::string Describe() const = 0;
};

// The results log of a SqliteDatabase (a map file or a results-only file). The claim is
// process-local (always granted): one process serves a SQLite file.
class SqliteResultsLog : public ResultsLog {
 public:
  explicit SqliteResultsLog(std::unique_ptr<SqliteDatabase> db) : db_(std::move(db)) {}
  absl::StatusOr<SessionRecord> CreateSession(const SessionRecord& s) override {
    return db_->CreateSession(s);
  }
  absl::StatusOr<SessionRecord> FindSessionByResumeToken(const std::string& token) override {
    return db_->FindSessionByResumeToken(token);
  }
  absl::StatusOr<SessionRecord> GetSession(int64_t id) override { return db_->GetSession(id); }
  absl::Status EndSession(int64_t id, double t) override { return db_->EndSession(id, t); }
  absl::Status AppendKeyframe(const KeyframeRecord& k) override { return db_->AppendKeyframe(k); }
  absl::Status UpsertPose(const PoseRecord& p) override { return db_->UpsertPose(p); }
  absl::Status UpsertObject(const ObjectRecord& o) override { return db_->UpsertObject(o); }
  absl::StatusOr<std::vector<KeyframeRecord>> ListKeyframes(int64_t id) override {
    return db_->ListKeyframes(id);
  }
  absl::StatusOr<std::vector<PoseRecord>> ListPoses(int64_t id) override {
    return db_->ListPoses(id);
  }
  absl::StatusOr<std::vector<ObjectRecord>> ListObjects(int64_t id) override {
    return db_->ListObjects(id);
  }
  absl::Status UpsertFusionInputs(const FusionInputsRecord& f) override {
    return db_->UpsertFusionInputs(f);
  }
  absl::Status UpsertFusionInputsAndPose(const FusionInputsRecord& f, const PoseRecord& p) override {
    return db_->UpsertFusionInputsAndPose(f, p);
  }
  absl::StatusOr<std::vector<FusionInputsRecord>> ListFusionInputs(int64_t id) override {
    return db_->ListFusionInputs(id);
  }
  absl::StatusOr<std::vector<SessionSummary>> ListSessions() override {
    return db_->ListSessions();
  }
  absl::StatusOr<ResultsCounts> CountResults() override { return db_->CountResults(); }
  absl::Status ClaimSessionWriter(int64_t, double) override { return absl::OkStatus(); }
  void ReleaseSessionWriter(int64_t) override {}
  std::string Describe() const override { return "sqlite://" + db_->path(); }
  SqliteDatabase& db() { return *db_; }

 private:
  std::unique_ptr<SqliteDatabase> db_;
};

// Database over a map store (reference reads and writes, Checkpoint) and a separate results
// log (sessions, keyframes, poses, objects, the writer claim). Thread-safe when both are.
class SplitDatabase : public Database {
 public:
  SplitDatabase(std::unique_ptr<Database> map, std::unique_ptr<ResultsLog> results)
      : map_(std::move(map)), results_(std::move(results)) {}

  absl::StatusOr<MapMeta> GetMapMeta() override { return map_->GetMapMeta(); }
  absl::StatusOr<std::vector<ReferenceFootprint>> QueryFootprints(const EnuBox& box,
                                                                  ReferenceKind kind,
                                                                  size_t limit) override {
    return map_->QueryFootprints(box, kind, limit);
  }
  absl::StatusOr<OrthoTileRecord> GetOrthoTile(int64_t id) override {
    return map_->GetOrthoTile(id);
  }
  absl::StatusOr<StreetViewRecord> GetStreetView(int64_t id) override {
    return map_->GetStreetView(id);
  }
  absl::StatusOr<LandmarkRecord> GetLandmark(int64_t id) override { return map_->GetLandmark(id); }
  absl::StatusOr<MarkerRecord> GetMarker(int64_t id) override { return map_->GetMarker(id); }
  absl::StatusOr<FeatureRecord> GetFeatures(ReferenceKind kind, int64_t reference_id,
                                            const std::string& detector) override {
    return map_->GetFeatures(kind, reference_id, detector);
  }
  absl::StatusOr<std::vector<DemTileRecord>> QueryDemTiles(const EnuBox& box,
                                                           size_t limit) override {
    return map_->QueryDemTiles(box, limit);
  }

  absl::Status InitMap(const MapMeta& meta) override { return map_->InitMap(meta); }
  absl::StatusOr<ReferenceCounts> CountReferences() override { return map_->CountReferences(); }
  absl::StatusOr<std::vector<ReferenceFootprint>> CoveragePerKind() override {
    return map_->CoveragePerKind();
  }
  absl::StatusOr<int64_t> InsertOrthoTile(const OrthoTileRecord& r) override {
    return map_->InsertOrthoTile(r);
  }
  absl::StatusOr<int64_t> InsertStreetView(const StreetViewRecord& r) override {
    return map_->InsertStreetView(r);
  }
  absl::StatusOr<int64_t> InsertLandmark(const LandmarkRecord& r) override {
    return map_->InsertLandmark(r);
  }
  absl::StatusOr<int64_t> InsertMarker(const MarkerRecord& r) override {
    return map_->InsertMarker(r);
  }
  absl::Status InsertFeatures(const FeatureRecord& r) override { return map_->InsertFeatures(r); }
  absl::StatusOr<std::unique_ptr<ReferenceBatch>> BeginReferenceBatch() override {
    return map_->BeginReferenceBatch();
  }

  absl::StatusOr<SessionRecord> CreateSession(const SessionRecord& s) override {
    return results_->CreateSession(s);
  }
  absl::StatusOr<SessionRecord> FindSessionByResumeToken(const std::string& token) override {
    return results_->FindSessionByResumeToken(token);
  }
  absl::StatusOr<SessionRecord> GetSession(int64_t id) override {
    return results_->GetSession(id);
  }
  absl::Status EndSession(int64_t id, double t) override { return results_->EndSession(id, t); }
  absl::Status AppendKeyframe(const KeyframeRecord& k) override {
    return results_->AppendKeyframe(k);
  }
  absl::Status UpsertPose(const PoseRecord& p) override { return results_->UpsertPose(p); }
  absl::Status UpsertObject(const ObjectRecord& o) override { return results_->UpsertObject(o); }
  absl::StatusOr<std::vector<KeyframeRecord>> ListKeyframes(int64_t id) override {
    return results_->ListKeyframes(id);
  }
  absl::StatusOr<std::vector<PoseRecord>> ListPoses(int64_t id) override {
    return results_->ListPoses(id);
  }
  absl::StatusOr<std::vector<ObjectRecord>> ListObjects(int64_t id) override {
    return results_->ListObjects(id);
  }
  absl::Status UpsertFusionInputs(const FusionInputsRecord& f) override {
    return results_->UpsertFusionInputs(f);
  }
  absl::Status UpsertFusionInputsAndPose(const FusionInputsRecord& f, const PoseRecord& p) override {
    return results_->UpsertFusionInputsAndPose(f, p);
  }
  absl::StatusOr<std::vector<FusionInputsRecord>> ListFusionInputs(int64_t id) override {
    return results_->ListFusionInputs(id);
  }
  absl::Status Checkpoint() override { return map_->Checkpoint(); }
  absl::Status ClaimSessionWriter(int64_t id, double wait_s) override {
    return results_->ClaimSessionWriter(id, wait_s);
  }
  void ReleaseSessionWriter(int64_t id) override { results_->ReleaseSessionWriter(id); }

  Database& map() { return *map_; }
  ResultsLog& results() { return *results_; }

 private:
  std::unique_ptr<Database> map_;
  std::unique_ptr<ResultsLog> results_;
};

// Opens the results log named by `url` (see the file comment; "" is not accepted here).
// sqlite:/// files are created when missing; postgresql:// databases are migrated on first
// open. INVALID_ARGUMENT for another scheme or a relative sqlite path.
absl::StatusOr<std::unique_ptr<ResultsLog>> OpenResultsLog(const std::string& url);

// The server's store: OpenDatabase(map_path, options) when `results_url` is empty, else a
// SplitDatabase of that map, opened read-only (it is never written while serving, so it may sit
// on a read-only volume; a map older than this build is FAILED_PRECONDITION: migrate it with
// geoloc-map first), and OpenResultsLog(results_url).
absl::StatusOr<std::unique_ptr<Database>> OpenStore(const std::string& map_path,
                                                   const std::string& results_url,
                                                   const DatabaseOptions& options = {});

}  // namespace geoloc
