// The map store and results log interface. One SQLite file holds the indexed map (reference
// images of every kind, their features, markers, an R*Tree of footprints in the map's local
// ENU frame) and the results log (sessions, keyframes, poses, objects). Engines and the server
// talk to this interface only; SqliteDatabase (db/sqlite_database.h) implements it.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/map/reference_store.h"

namespace geoloc {

// Schema version this build writes and reads (PRAGMA user_version).
inline constexpr int kSchemaVersion = 4;

struct ReferenceCounts {
  uint64_t ortho_tiles = 0, street_views = 0, landmarks = 0, markers = 0;
  uint64_t dem_tiles = 0;         // terrain tiles (not a reference kind; no footprint index)
};

// Reference writes applied atomically (geoloc-map import): every call joins one transaction;
// Commit() makes all of them durable; destroying the batch without a successful Commit() rolls
// all of them back. The batch holds the store's lock for its whole life, so other threads'
// calls wait; calling the Database itself from the batch's thread would deadlock (a bug).
class ReferenceBatch {
 public:
  virtual ~ReferenceBatch() = default;
  // As Database::InsertOrthoTile / InsertFeatures, inside the batch.
  virtual absl::StatusOr<int64_t> InsertOrthoTile(const OrthoTileRecord& tile) = 0;
  virtual absl::Status InsertFeatures(const FeatureRecord& features) = 0;
  // INVALID_ARGUMENT unless heights holds width * height float32 and the footprint is valid;
  // ALREADY_EXISTS for a duplicate name.
  virtual absl::StatusOr<int64_t> InsertDemTile(const DemTileRecord& tile) = 0;
  // Deletes every ortho tile (with its footprint and features) / DEM tile whose name starts
  // with `prefix` (non-empty, compared byte for byte); returns how many were deleted.
  virtual absl::StatusOr<int> DeleteOrthoTilesByPrefix(const std::string& prefix) = 0;
  virtual absl::StatusOr<int> DeleteDemTilesByPrefix(const std::string& prefix) = 0;
  // As Database::InsertStreetView, inside the batch; and the deletion of every street view
  // (with its footprint and features) whose name starts with `prefix` (idempotent re-import).
  virtual absl::StatusOr<int64_t> InsertStreetView(const StreetViewRecord& view) = 0;
  virtual absl::StatusOr<int> DeleteStreetViewsByPrefix(const std::string& prefix) = 0;
  virtual absl::Status Commit() = 0;
};

struct SessionRecord {
  int64_t id = 0;                 // set by the store
  std::string public_id;          // opaque session id sent to clients
  std::string drone_id;
  std::string resume_token;
  std::string camera;             // serialized geoloc.v1.CameraIntrinsics
  double started_unix_s = 0;
  double ended_unix_s = 0;        // 0 while open
  uint64_t last_seq = 0;          // highest keyframe seq persisted, 0 if none
};

struct KeyframeRecord {
  int64_t session_id = 0;
  uint64_t seq = 0;
  double timestamp_s = 0;
  double received_unix_s = 0;
  double vo_from_cam_q[4] = {1, 0, 0, 0};  // w, x, y, z
  double vo_from_cam_t[3] = {0, 0, 0};
  uint32_t vo_segment = 0;
  bool has_gnss = false;
  double gnss_latitude_deg = 0, gnss_longitude_deg = 0, gnss_height_m = 0;
  double gnss_horizontal_sigma_m = 0, gnss_vertical_sigma_m = 0;
  uint32_t image_bytes = 0;       // size of the JPEG received (0 for feature keyframes)
  uint32_t detection_count = 0;
  uint32_t map_point_count = 0;
  std::string jpeg;               // stored only when the server keeps images
};

struct PoseRecord {
  int64_t session_id = 0;
  uint64_t seq = 0;
  int status = 0;                 // geoloc.v1.PoseStatus value
  double latitude_deg = 0, longitude_deg = 0, height_m = 0;
  double enu_from_cam_q[4] = {1, 0, 0, 0};
  double covariance_enu[9] = {0};
  double heading_sigma_deg = 0;
  double metric_scale = 0;
  int fix_source = 0;             // geoloc.v1.FixSource value
  uint64_t fix_count = 0;
  std::string reason;
};

struct ObjectRecord {
  int64_t session_id = 0;
  uint64_t track_id = 0;
  std::string class_name;
  double latitude_deg = 0, longitude_deg = 0, height_m = 0;
  double sigma_m = 0;
  uint32_t observation_count = 0;
};

// One absolute fix the session fusion took for a keyframe (engine/fusion's Fix, in the map's
// local ENU frame), as persisted for a resume.
struct FusionFixRecord {
  int source = 0;                           // geoloc::FixSource value (engine/fusion)
  double position_enu[3] = {0, 0, 0};       // camera centre, m
  double covariance_enu[9] = {0};           // 3x3 row-major, m^2
  bool has_rotation = false;                // enu_from_cam measured
  double enu_from_cam_q[4] = {1, 0, 0, 0};  // w, x, y, z
  double rotation_sigma_rad = 0;
};

// What the session fusion consumed for one keyframe beyond its KeyframeRecord (whose VO pose,
// segment and timestamp it also took), exactly as fusion took it, so that a resumed session
// (server restart, client reconnect) rebuilds the fusion state it had without re-earning its
// fixes: the GNSS, attitude and height observations in the map's ENU frame (the last two are
// not in the keyframe record: they come from the gimbal / body attitude through the camera
// mount and from the barometer / AGL over the DEM), the engines' fixes in the order fusion
// accepted them (a window re-solve followed them when there was at least one), and the
// answered position (the session's "latest place", where the next keyframe's attitude is
// referenced). Stored as one row per (session, seq) of table keyframe_fusion_inputs.
struct FusionInputsRecord {
  int64_t session_id = 0;
  uint64_t seq = 0;  // of a persisted keyframe
  bool has_gnss = false;
  double gnss_position_enu[3] = {0, 0, 0};
  double gnss_horizontal_sigma_m = 0, gnss_vertical_sigma_m = 0;
  bool has_attitude = false;
  double attitude_enu_from_cam_q[4] = {1, 0, 0, 0};  // w, x, y, z
  double attitude_tilt_sigma_rad = 0, attitude_yaw_sigma_rad = 0;
  bool has_height = false;
  double height_up_m = 0, height_sigma_m = 0;
  std::vector<FusionFixRecord> fixes;
  bool has_answer_position = false;  // WGS84, ellipsoidal height
  double answer_latitude_deg = 0, answer_longitude_deg = 0, answer_height_m = 0;
};

// The store. Implementations are thread-safe: every method may be called from any thread.
// The store: the ReferenceStore lookups (common/map) plus writes and the results log.
class Database : public ReferenceStore {
 public:
  ~Database() override = default;

  // Writes map metadata (geoloc-map init). Fails if already initialised.
  virtual absl::Status InitMap(const MapMeta& meta) = 0;
  virtual absl::StatusOr<ReferenceCounts> CountReferences() = 0;
  // Union of footprints per kind that has any reference (empty when the map is empty).
  virtual absl::StatusOr<std::vector<ReferenceFootprint>> CoveragePerKind() = 0;

  // Reference inserts: each writes the row, its footprint and returns the new id.
  virtual absl::StatusOr<int64_t> InsertOrthoTile(const OrthoTileRecord& tile) = 0;
  virtual absl::StatusOr<int64_t> InsertStreetView(const StreetViewRecord& view) = 0;
  virtual absl::StatusOr<int64_t> InsertLandmark(const LandmarkRecord& landmark) = 0;
  virtual absl::StatusOr<int64_t> InsertMarker(const MarkerRecord& marker) = 0;
  virtual absl::Status InsertFeatures(const FeatureRecord& features) = 0;
  // Opens a ReferenceBatch (one write transaction); UNAVAILABLE when the file is locked by
  // another writer beyond the busy timeout.
  virtual absl::StatusOr<std::unique_ptr<ReferenceBatch>> BeginReferenceBatch() = 0;

  // Results log.
  virtual absl::StatusOr<SessionRecord> CreateSession(const SessionRecord& session) = 0;
  // NOT_FOUND when no session has that token.
  virtual absl::StatusOr<SessionRecord> FindSessionByResumeToken(const std::string& token) = 0;
  virtual absl::StatusOr<SessionRecord> GetSession(int64_t session_id) = 0;
  virtual absl::Status EndSession(int64_t session_id, double ended_unix_s) = 0;
  // Appends a keyframe and advances the session's last_seq in one transaction; ALREADY_EXISTS
  // if (session, seq) is present. Durable (committed) when it returns OK.
  virtual absl::Status AppendKeyframe(const KeyframeRecord& keyframe) = 0;
  // Inserts or replaces the pose of (session, seq).
  virtual absl::Status UpsertPose(const PoseRecord& pose) = 0;
  // Inserts or replaces the object of (session, track_id).
  virtual absl::Status UpsertObject(const ObjectRecord& object) = 0;
  virtual absl::StatusOr<std::vector<KeyframeRecord>> ListKeyframes(int64_t session_id) = 0;
  virtual absl::StatusOr<std::vector<PoseRecord>> ListPoses(int64_t session_id) = 0;
  virtual absl::StatusOr<std::vector<ObjectRecord>> ListObjects(int64_t session_id) = 0;
  // Inserts or replaces the fusion inputs of (session, seq): NOT_FOUND unless that keyframe is
  // persisted, INVALID_ARGUMENT for a non-finite value. Durable when it returns OK.
  virtual absl::Status UpsertFusionInputs(const FusionInputsRecord& inputs) = 0;
  // UpsertFusionInputs(inputs) and UpsertPose(pose) in one transaction (one commit: a keyframe's
  // answer and what fusion consumed for it are logged together or not at all).
  virtual absl::Status UpsertFusionInputsAndPose(const FusionInputsRecord& inputs,
                                                 const PoseRecord& pose) = 0;
  // The session's fusion inputs in seq order (keyframes without a row are absent).
  virtual absl::StatusOr<std::vector<FusionInputsRecord>> ListFusionInputs(
      int64_t session_id) = 0;

  // Flushes the WAL into the main file (used at shutdown).
  virtual absl::Status Checkpoint() = 0;

  // Cluster-wide one-writer claim of a session (the server calls it once its process-local
  // registry has claimed the session). A store shared by replicas on several hosts (the
  // PostgreSQL results log, db/postgres_results_log.h) holds the claim until
  // ReleaseSessionWriter or until this process's connection dies, and answers ABORTED while
  // another process holds it (after waiting up to `wait_s`). The default is for a store that
  // one process serves (SQLite): the process registry is the whole claim, so it always succeeds.
  virtual absl::Status ClaimSessionWriter(int64_t session_id, double wait_s) {
    (void)session_id;
    (void)wait_s;
    return absl::OkStatus();
  }
  virtual void ReleaseSessionWriter(int64_t session_id) { (void)session_id; }
};

struct DatabaseOptions {
  bool create_if_missing = false;  // create an empty, migrated file when absent
  bool read_only = false;
};

// Opens (and migrates forward to kSchemaVersion) the SQLite file at `path`; ":memory:" gives a
// private in-memory store. FAILED_PRECONDITION for a file newer than this build; NOT_FOUND for a
// missing file unless create_if_missing.
absl::StatusOr<std::unique_ptr<Database>> OpenDatabase(const std::string& path,
                                                      const DatabaseOptions& options = {});

}  // namespace geoloc
