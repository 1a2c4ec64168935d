// PostgresResultsLog (db/postgres_results_log.h): schema migrations, the pool, the results
// statements and the advisory-lock writer claim.
#include "db/postgres_results_log.h"

#include <chrono>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "db/fusion_inputs_codec.h"
#include "db/record_checks.h"
#include "db/token_hash.h"

namespace geoloc {
namespace {

struct PgMigration {
  int version;
  const char* name;
  const char* sql;
};

// The results tables of db/schema/0001_initial.sql in PostgreSQL types (ids BIGSERIAL, REAL ->
// DOUBLE PRECISION, BLOB -> BYTEA, has_gnss BOOLEAN). Append new versions; never edit one.
const PgMigration kPgMigrations[] = {
    {1, "0001_results_log", R"sql(
CREATE TABLE sessions (
  id BIGSERIAL PRIMARY KEY,
  public_id TEXT NOT NULL UNIQUE CHECK (length(public_id) > 0),
  drone_id TEXT NOT NULL,
  resume_token TEXT NOT NULL UNIQUE CHECK (length(resume_token) > 0),
  camera BYTEA NOT NULL,
  started_unix_s DOUBLE PRECISION NOT NULL,
  ended_unix_s DOUBLE PRECISION NOT NULL DEFAULT 0,
  last_seq BIGINT NOT NULL DEFAULT 0 CHECK (last_seq >= 0)
);
CREATE TABLE keyframes (
  session_id BIGINT NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
  seq BIGINT NOT NULL CHECK (seq >= 1),
  timestamp_s DOUBLE PRECISION NOT NULL,
  received_unix_s DOUBLE PRECISION NOT NULL,
  q_w DOUBLE PRECISION NOT NULL, q_x DOUBLE PRECISION NOT NULL,
  q_y DOUBLE PRECISION NOT NULL, q_z DOUBLE PRECISION NOT NULL,
  t_x DOUBLE PRECISION NOT NULL, t_y DOUBLE PRECISION NOT NULL, t_z DOUBLE PRECISION NOT NULL,
  vo_segment BIGINT NOT NULL CHECK (vo_segment >= 0),
  has_gnss BOOLEAN NOT NULL,
  gnss_latitude_deg DOUBLE PRECISION NOT NULL,
  gnss_longitude_deg DOUBLE PRECISION NOT NULL,
  gnss_height_m DOUBLE PRECISION NOT NULL,
  gnss_horizontal_sigma_m DOUBLE PRECISION NOT NULL,
  gnss_vertical_sigma_m DOUBLE PRECISION NOT NULL,
  image_bytes BIGINT NOT NULL CHECK (image_bytes >= 0),
  detection_count BIGINT NOT NULL CHECK (detection_count >= 0),
  map_point_count BIGINT NOT NULL CHECK (map_point_count >= 0),
  jpeg BYTEA,
  PRIMARY KEY (session_id, seq)
);
CREATE TABLE poses (
  session_id BIGINT NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
  seq BIGINT NOT NULL CHECK (seq >= 0),
  status INTEGER NOT NULL,
  latitude_deg DOUBLE PRECISION NOT NULL,
  longitude_deg DOUBLE PRECISION NOT NULL,
  height_m DOUBLE PRECISION NOT NULL,
  q_w DOUBLE PRECISION NOT NULL, q_x DOUBLE PRECISION NOT NULL,
  q_y DOUBLE PRECISION NOT NULL, q_z DOUBLE PRECISION NOT NULL,
  cov_0 DOUBLE PRECISION NOT NULL, cov_1 DOUBLE PRECISION NOT NULL,
  cov_2 DOUBLE PRECISION NOT NULL, cov_3 DOUBLE PRECISION NOT NULL,
  cov_4 DOUBLE PRECISION NOT NULL, cov_5 DOUBLE PRECISION NOT NULL,
  cov_6 DOUBLE PRECISION NOT NULL, cov_7 DOUBLE PRECISION NOT NULL,
  cov_8 DOUBLE PRECISION NOT NULL,
  heading_sigma_deg DOUBLE PRECISION NOT NULL,
  metric_scale DOUBLE PRECISION NOT NULL,
  fix_source INTEGER NOT NULL,
  fix_count BIGINT NOT NULL CHECK (fix_count >= 0),
  reason TEXT NOT NULL,
  PRIMARY KEY (session_id, seq)
);
CREATE TABLE objects (
  session_id BIGINT NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
  track_id BIGINT NOT NULL CHECK (track_id >= 0),
  class_name TEXT NOT NULL,
  latitude_deg DOUBLE PRECISION NOT NULL,
  longitude_deg DOUBLE PRECISION NOT NULL,
  height_m DOUBLE PRECISION NOT NULL,
  sigma_m DOUBLE PRECISION NOT NULL,
  observation_count BIGINT NOT NULL CHECK (observation_count >= 0),
  PRIMARY KEY (session_id, track_id)
);
)sql"},
    // db/schema/0004_keyframe_fusion_inputs.sql: what fusion consumed per keyframe beyond the
    // keyframe row (db/fusion_inputs_codec.h), replayed on resume.
    {2, "0002_keyframe_fusion_inputs", R"sql(
CREATE TABLE keyframe_fusion_inputs (
  session_id BIGINT NOT NULL,
  seq BIGINT NOT NULL CHECK (seq >= 1),
  inputs TEXT NOT NULL,
  PRIMARY KEY (session_id, seq),
  FOREIGN KEY (session_id, seq) REFERENCES keyframes(session_id, seq) ON DELETE CASCADE
);
)sql"},
};

constexpr char kSessionColumns[] =
    "s.id, s.public_id, s.drone_id, s.resume_token, s.camera, s.started_unix_s,"
    " s.ended_unix_s, s.last_seq";

SessionRecord ReadSession(const PgResult& r, int row) {
  SessionRecord session;
  session.id = r.Int64(row, 0);
  session.public_id = r.Text(row, 1);
  session.drone_id = r.Text(row, 2);
  session.resume_token = r.Text(row, 3);
  session.camera = r.Bytea(row, 4);
  session.started_unix_s = r.Double(row, 5);
  session.ended_unix_s = r.Double(row, 6);
  session.last_seq = static_cast<uint64_t>(r.Int64(row, 7));
  return session;
}

absl::Status SessionNotFound(int64_t session_id) {
  return absl::NotFoundError(absl::StrCat("session ", session_id, " not found"));
}

// A foreign-key failure (23503 -> NOT_FOUND) on a results row means its session is missing;
// say so in SqliteDatabase's words.
absl::Status MapMissingSession(absl::Status status, int64_t session_id) {
  if (absl::IsNotFound(status)) return SessionNotFound(session_id);
  return status;
}

absl::Status Migrate(PgConnection& db) {
  GEOLOC_RETURN_IF_ERROR(db.ExecScript("BEGIN"));
  auto rollback = [&db](absl::Status s) {
    (void)db.ExecScript("ROLLBACK");
    return s;
  };
  // Serialises replicas opening a fresh database together (released at COMMIT / ROLLBACK).
  if (auto locked = db.Exec("SELECT pg_advisory_xact_lock($1::int, 0)", {PgInt(kAdvisoryLockClass)});
      !locked.ok()) {
    return rollback(locked.status());
  }
  if (absl::Status s = db.ExecScript(
          "CREATE TABLE IF NOT EXISTS geoloc_schema_version ("
          " version INTEGER PRIMARY KEY, name TEXT NOT NULL,"
          " applied_utc TIMESTAMPTZ NOT NULL DEFAULT now())");
      !s.ok()) {
    return rollback(s);
  }
  auto current = db.Exec("SELECT coalesce(max(version), 0) FROM geoloc_schema_version");
  if (!current.ok()) return rollback(current.status());
  const int version = static_cast<int>(current->Int64(0, 0));
  if (version > kPostgresResultsSchemaVersion) {
    return rollback(absl::FailedPreconditionError(absl::StrCat(
        "PostgreSQL results store has schema version ", version, "; this build reads up to ",
        kPostgresResultsSchemaVersion, " (upgrade geoloc)")));
  }
  for (const PgMigration& m : kPgMigrations) {
    if (m.version <= version) continue;
    if (absl::Status s = db.ExecScript(m.sql); !s.ok()) {
      return rollback(absl::Status(s.code(), absl::StrCat("migration ", m.name, ": ", s.message())));
    }
    if (auto s = db.Exec("INSERT INTO geoloc_schema_version (version, name) VALUES ($1, $2)",
                         {PgInt(m.version), PgText(m.name)});
        !s.ok()) {
      return rollback(s.status());
    }
  }
  return db.ExecScript("COMMIT");
}

std::vector<PgParam> KeyframeParams(const KeyframeRecord& k) {
  std::vector<PgParam> p = {PgInt(k.session_id), PgInt(static_cast<int64_t>(k.seq)),
                            PgDouble(k.timestamp_s), PgDouble(k.received_unix_s)};
  for (double v : k.vo_from_cam_q) p.push_back(PgDouble(v));
  for (double v : k.vo_from_cam_t) p.push_back(PgDouble(v));
  p.push_back(PgInt(k.vo_segment));
  p.push_back(PgBool(k.has_gnss));
  p.push_back(PgDouble(k.gnss_latitude_deg));
  p.push_back(PgDouble(k.gnss_longitude_deg));
  p.push_back(PgDouble(k.gnss_height_m));
  p.push_back(PgDouble(k.gnss_horizontal_sigma_m));
  p.push_back(PgDouble(k.gnss_vertical_sigma_m));
  p.push_back(PgInt(k.image_bytes));
  p.push_back(PgInt(k.detection_count));
  p.push_back(PgInt(k.map_point_count));
  p.push_back(k.jpeg.empty() ? PgNull() : PgBytes(k.jpeg));
  return p;  // $1 .. $22
}

}  // namespace

class PostgresResultsLog::Lease {
 public:
  Lease(PostgresResultsLog* owner, std::unique_ptr<PgConnection> connection)
      : owner_(owner), connection_(std::move(connection)) {}
  Lease(Lease&& other) noexcept = default;
  Lease& operator=(Lease&&) = delete;
  ~Lease() {
    if (connection_ != nullptr) owner_->GiveBack(std::move(connection_));
  }
  PgConnection* operator->() { return connection_.get(); }

 private:
  PostgresResultsLog* owner_;
  std::unique_ptr<PgConnection> connection_;
};

absl::StatusOr<std::unique_ptr<PostgresResultsLog>> PostgresResultsLog::Open(
    const std::string& url, const PostgresResultsLogOptions& options) {
  if (options.pool_size < 1 || options.pool_size > 64) {
    return absl::InvalidArgumentError("PostgreSQL results store pool_size must be in [1, 64]");
  }
  std::unique_ptr<PostgresResultsLog> log(new PostgresResultsLog(url, options));
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<PgConnection> first, PgConnection::Connect(url));
  GEOLOC_RETURN_IF_ERROR(Migrate(*first));
  log->describe_ = "postgresql://" + first->Describe();
  log->open_ = 1;
  log->idle_.push_back(std::move(first));
  return log;
}

PostgresResultsLog::~PostgresResultsLog() = default;  // closing the claims' connections frees their locks

absl::StatusOr<PostgresResultsLog::Lease> PostgresResultsLog::Acquire() {
  {
    std::unique_lock<std::mutex> lock(pool_mutex_);
    pool_freed_.wait(lock, [this] { return !idle_.empty() || open_ < options_.pool_size; });
    if (!idle_.empty()) {
      std::unique_ptr<PgConnection> connection = std::move(idle_.back());
      idle_.pop_back();
      return Lease(this, std::move(connection));
    }
    ++open_;  // reserve the slot, connect outside the lock
  }
  auto connection = PgConnection::Connect(url_);
  if (!connection.ok()) {
    std::lock_guard<std::mutex> lock(pool_mutex_);
    --open_;
    pool_freed_.notify_one();
    return connection.status();
  }
  return Lease(this, std::move(*connection));
}

void PostgresResultsLog::GiveBack(std::unique_ptr<PgConnection> connection) {
  std::lock_guard<std::mutex> lock(pool_mutex_);
  if (connection->healthy()) {
    idle_.push_back(std::move(connection));
  } else {
    --open_;  // dropped; the next Acquire reconnects
  }
  pool_freed_.notify_one();
}

absl::StatusOr<PgResult> PostgresResultsLog::Exec(const std::string& sql,
                                                  const std::vector<PgParam>& params) {
  GEOLOC_ASSIGN_OR_RETURN(Lease connection, Acquire());
  return connection->Exec(sql, params);
}

absl::StatusOr<int> PostgresResultsLog::SchemaVersion() {
  GEOLOC_ASSIGN_OR_RETURN(PgResult r,
                          Exec("SELECT coalesce(max(version), 0) FROM geoloc_schema_version"));
  return static_cast<int>(r.Int64(0, 0));
}

absl::StatusOr<SessionRecord> PostgresResultsLog::CreateSession(const SessionRecord& session) {
  SessionRecord created = session;
  if (created.public_id.empty()) {
    GEOLOC_ASSIGN_OR_RETURN(created.public_id, RandomHex(16));
  }
  if (created.resume_token.empty()) {
    GEOLOC_ASSIGN_OR_RETURN(created.resume_token, RandomHex(16));
  }
  created.last_seq = 0;
  GEOLOC_ASSIGN_OR_RETURN(
      PgResult r,
      Exec("INSERT INTO sessions (public_id, drone_id, resume_token, camera, started_unix_s,"
           " ended_unix_s, last_seq) VALUES ($1, $2, $3, $4, $5, $6, 0) RETURNING id",
           {PgText(created.public_id), PgText(created.drone_id),
            PgText(StoredTokenHash(created.resume_token)), PgBytes(created.camera),
            PgDouble(created.started_unix_s), PgDouble(created.ended_unix_s)}));
  created.id = r.Int64(0, 0);
  return created;
}

absl::StatusOr<SessionRecord> PostgresResultsLog::FindSessionByResumeToken(
    const std::string& token) {
  if (token.empty()) return absl::NotFoundError("no session with that resume token");
  const std::string hashed = StoredTokenHash(token);
  // $2: a session copied from a store written before tokens were hashed holds it in plain
  // text; the first resume re-stores it hashed (as SqliteDatabase does).
  GEOLOC_ASSIGN_OR_RETURN(
      PgResult r, Exec(absl::StrCat("SELECT ", kSessionColumns,
                                    " FROM sessions AS s WHERE s.resume_token IN ($1, $2)"
                                    " ORDER BY (s.resume_token = $1) DESC LIMIT 1"),
                       {PgText(hashed), PgText(token)}));
  if (r.rows() == 0) return absl::NotFoundError("no session with that resume token");
  SessionRecord found = ReadSession(r, 0);
  if (found.resume_token != hashed) {
    GEOLOC_RETURN_IF_ERROR(Exec("UPDATE sessions SET resume_token = $1 WHERE id = $2",
                                {PgText(hashed), PgInt(found.id)})
                               .status());
  }
  found.resume_token = token;
  return found;
}

absl::StatusOr<SessionRecord> PostgresResultsLog::GetSession(int64_t session_id) {
  GEOLOC_ASSIGN_OR_RETURN(PgResult r,
                          Exec(absl::StrCat("SELECT ", kSessionColumns,
                                            " FROM sessions AS s WHERE s.id = $1"),
                               {PgInt(session_id)}));
  if (r.rows() == 0) return SessionNotFound(session_id);
  return ReadSession(r, 0);
}

absl::Status PostgresResultsLog::EndSession(int64_t session_id, double ended_unix_s) {
  GEOLOC_ASSIGN_OR_RETURN(PgResult r,
                          ExecForSession(session_id,
                                         "UPDATE sessions SET ended_unix_s = $2 WHERE id = $1",
                                         {PgInt(session_id), PgDouble(ended_unix_s)}));
  if (r.affected() == 0) return SessionNotFound(session_id);
  return absl::OkStatus();
}

absl::Status PostgresResultsLog::AppendKeyframe(const KeyframeRecord& keyframe) {
  if (keyframe.seq == 0) {
    return absl::InvalidArgumentError("keyframe seq must be >= 1 (0 means none)");
  }
  GEOLOC_RETURN_IF_ERROR(internal::CheckFitsInt64(keyframe.seq, "keyframe seq"));
  // One statement, so one transaction and one round trip: the insert (its foreign key makes a
  // missing session NOT_FOUND, its primary key a duplicate ALREADY_EXISTS) and the last_seq
  // advance (under the session row's lock, so concurrent appends keep the maximum).
  auto appended = ExecForSession(keyframe.session_id,
      "WITH k AS (INSERT INTO keyframes (session_id, seq, timestamp_s, received_unix_s, q_w, q_x,"
      " q_y, q_z, t_x, t_y, t_z, vo_segment, has_gnss, gnss_latitude_deg, gnss_longitude_deg,"
      " gnss_height_m, gnss_horizontal_sigma_m, gnss_vertical_sigma_m, image_bytes,"
      " detection_count, map_point_count, jpeg) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9,"
      " $10, $11, $12, $13, $14, $15, $16, $17, $18, $19, $20, $21, $22)"
      " RETURNING session_id, seq)"
      " UPDATE sessions AS s SET last_seq = greatest(s.last_seq, k.seq) FROM k"
      " WHERE s.id = k.session_id",
      KeyframeParams(keyframe));
  if (absl::IsAlreadyExists(appended.status())) {
    return absl::AlreadyExistsError(absl::StrCat("keyframe seq ", keyframe.seq, " of session ",
                                                 keyframe.session_id, " is already persisted"));
  }
  return MapMissingSession(appended.status(), keyframe.session_id);
}

namespace {

// $1 .. $24 of kUpsertPoseSql.
std::vector<PgParam> PoseParams(const PoseRecord& pose) {
  std::vector<PgParam> p = {PgInt(pose.session_id), PgInt(static_cast<int64_t>(pose.seq)),
                            PgInt(pose.status), PgDouble(pose.latitude_deg),
                            PgDouble(pose.longitude_deg), PgDouble(pose.height_m)};
  for (double v : pose.enu_from_cam_q) p.push_back(PgDouble(v));
  for (double v : pose.covariance_enu) p.push_back(PgDouble(v));
  p.push_back(PgDouble(pose.heading_sigma_deg));
  p.push_back(PgDouble(pose.metric_scale));
  p.push_back(PgInt(pose.fix_source));
  p.push_back(PgInt(static_cast<int64_t>(pose.fix_count)));
  p.push_back(PgText(pose.reason));
  return p;
}

constexpr char kUpsertPoseSql[] =
    "INSERT INTO poses (session_id, seq, status, latitude_deg, longitude_deg, height_m, q_w,"
    " q_x, q_y, q_z, cov_0, cov_1, cov_2, cov_3, cov_4, cov_5, cov_6, cov_7, cov_8,"
    " heading_sigma_deg, metric_scale, fix_source, fix_count, reason) VALUES ($1, $2, $3,"
    " $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16, $17, $18, $19, $20, $21,"
    " $22, $23, $24) ON CONFLICT (session_id, seq) DO UPDATE SET status = excluded.status,"
    " latitude_deg = excluded.latitude_deg, longitude_deg = excluded.longitude_deg,"
    " height_m = excluded.height_m, q_w = excluded.q_w, q_x = excluded.q_x,"
    " q_y = excluded.q_y, q_z = excluded.q_z, cov_0 = excluded.cov_0,"
    " cov_1 = excluded.cov_1, cov_2 = excluded.cov_2, cov_3 = excluded.cov_3,"
    " cov_4 = excluded.cov_4, cov_5 = excluded.cov_5, cov_6 = excluded.cov_6,"
    " cov_7 = excluded.cov_7, cov_8 = excluded.cov_8,"
    " heading_sigma_deg = excluded.heading_sigma_deg, metric_scale = excluded.metric_scale,"
    " fix_source = excluded.fix_source, fix_count = excluded.fix_count,"
    " reason = excluded.reason";

}  // namespace

absl::Status PostgresResultsLog::UpsertPose(const PoseRecord& pose) {
  GEOLOC_RETURN_IF_ERROR(internal::CheckFitsInt64(pose.seq, "pose seq"));
  GEOLOC_RETURN_IF_ERROR(internal::CheckFitsInt64(pose.fix_count, "pose fix_count"));
  auto upserted = ExecForSession(pose.session_id, kUpsertPoseSql, PoseParams(pose));
  return MapMissingSession(upserted.status(), pose.session_id);
}

absl::Status PostgresResultsLog::UpsertObject(const ObjectRecord& object) {
  GEOLOC_RETURN_IF_ERROR(internal::CheckFitsInt64(object.track_id, "object track_id"));
  auto upserted = ExecForSession(object.session_id,
      "INSERT INTO objects (session_id, track_id, class_name, latitude_deg, longitude_deg,"
      " height_m, sigma_m, observation_count) VALUES ($1, $2, $3, $4, $5, $6, $7, $8)"
      " ON CONFLICT (session_id, track_id) DO UPDATE SET class_name = excluded.class_name,"
      " latitude_deg = excluded.latitude_deg, longitude_deg = excluded.longitude_deg,"
      " height_m = excluded.height_m, sigma_m = excluded.sigma_m,"
      " observation_count = excluded.observation_count",
      {PgInt(object.session_id), PgInt(static_cast<int64_t>(object.track_id)),
       PgText(object.class_name), PgDouble(object.latitude_deg), PgDouble(object.longitude_deg),
       PgDouble(object.height_m), PgDouble(object.sigma_m), PgInt(object.observation_count)});
  return MapMissingSession(upserted.status(), object.session_id);
}

absl::StatusOr<std::vector<KeyframeRecord>> PostgresResultsLog::ListKeyframes(
    int64_t session_id) {
  GEOLOC_ASSIGN_OR_RETURN(
      PgResult r,
      Exec("SELECT seq, timestamp_s, received_unix_s, q_w, q_x, q_y, q_z, t_x, t_y, t_z,"
           " vo_segment, has_gnss, gnss_latitude_deg, gnss_longitude_deg, gnss_height_m,"
           " gnss_horizontal_sigma_m, gnss_vertical_sigma_m, image_bytes, detection_count,"
           " map_point_count, jpeg FROM keyframes WHERE session_id = $1 ORDER BY seq",
           {PgInt(session_id)}));
  std::vector<KeyframeRecord> keyframes(static_cast<size_t>(r.rows()));
  for (int row = 0; row < r.rows(); ++row) {
    KeyframeRecord& k = keyframes[static_cast<size_t>(row)];
    k.session_id = session_id;
    k.seq = static_cast<uint64_t>(r.Int64(row, 0));
    k.timestamp_s = r.Double(row, 1);
    k.received_unix_s = r.Double(row, 2);
    for (int i = 0; i < 4; ++i) k.vo_from_cam_q[i] = r.Double(row, 3 + i);
    for (int i = 0; i < 3; ++i) k.vo_from_cam_t[i] = r.Double(row, 7 + i);
    k.vo_segment = static_cast<uint32_t>(r.Int64(row, 10));
    k.has_gnss = r.Bool(row, 11);
    k.gnss_latitude_deg = r.Double(row, 12);
    k.gnss_longitude_deg = r.Double(row, 13);
    k.gnss_height_m = r.Double(row, 14);
    k.gnss_horizontal_sigma_m = r.Double(row, 15);
    k.gnss_vertical_sigma_m = r.Double(row, 16);
    k.image_bytes = static_cast<uint32_t>(r.Int64(row, 17));
    k.detection_count = static_cast<uint32_t>(r.Int64(row, 18));
    k.map_point_count = static_cast<uint32_t>(r.Int64(row, 19));
    k.jpeg = r.Bytea(row, 20);
  }
  return keyframes;
}

absl::StatusOr<std::vector<PoseRecord>> PostgresResultsLog::ListPoses(int64_t session_id) {
  GEOLOC_ASSIGN_OR_RETURN(
      PgResult r,
      Exec("SELECT seq, status, latitude_deg, longitude_deg, height_m, q_w, q_x, q_y, q_z,"
           " cov_0, cov_1, cov_2, cov_3, cov_4, cov_5, cov_6, cov_7, cov_8, heading_sigma_deg,"
           " metric_scale, fix_source, fix_count, reason FROM poses WHERE session_id = $1"
           " ORDER BY seq",
           {PgInt(session_id)}));
  std::vector<PoseRecord> poses(static_cast<size_t>(r.rows()));
  for (int row = 0; row < r.rows(); ++row) {
    PoseRecord& p = poses[static_cast<size_t>(row)];
    p.session_id = session_id;
    p.seq = static_cast<uint64_t>(r.Int64(row, 0));
    p.status = static_cast<int>(r.Int64(row, 1));
    p.latitude_deg = r.Double(row, 2);
    p.longitude_deg = r.Double(row, 3);
    p.height_m = r.Double(row, 4);
    for (int i = 0; i < 4; ++i) p.enu_from_cam_q[i] = r.Double(row, 5 + i);
    for (int i = 0; i < 9; ++i) p.covariance_enu[i] = r.Double(row, 9 + i);
    p.heading_sigma_deg = r.Double(row, 18);
    p.metric_scale = r.Double(row, 19);
    p.fix_source = static_cast<int>(r.Int64(row, 20));
    p.fix_count = static_cast<uint64_t>(r.Int64(row, 21));
    p.reason = r.Text(row, 22);
  }
  return poses;
}

absl::StatusOr<std::vector<ObjectRecord>> PostgresResultsLog::ListObjects(int64_t session_id) {
  GEOLOC_ASSIGN_OR_RETURN(
      PgResult r,
      Exec("SELECT track_id, class_name, latitude_deg, longitude_deg, height_m, sigma_m,"
           " observation_count FROM objects WHERE session_id = $1 ORDER BY track_id",
           {PgInt(session_id)}));
  std::vector<ObjectRecord> objects(static_cast<size_t>(r.rows()));
  for (int row = 0; row < r.rows(); ++row) {
    ObjectRecord& o = objects[static_cast<size_t>(row)];
    o.session_id = session_id;
    o.track_id = static_cast<uint64_t>(r.Int64(row, 0));
    o.class_name = r.Text(row, 1);
    o.latitude_deg = r.Double(row, 2);
    o.longitude_deg = r.Double(row, 3);
    o.height_m = r.Double(row, 4);
    o.sigma_m = r.Double(row, 5);
    o.observation_count = static_cast<uint32_t>(r.Int64(row, 6));
  }
  return objects;
}

absl::Status PostgresResultsLog::UpsertFusionInputs(const FusionInputsRecord& inputs) {
  GEOLOC_RETURN_IF_ERROR(internal::CheckFusionInputs(inputs));
  // One statement (one implicit transaction); the foreign key to the keyframe row makes a
  // keyframe (or session) that is not persisted NOT_FOUND.
  auto upserted = ExecForSession(inputs.session_id,
      "INSERT INTO keyframe_fusion_inputs (session_id, seq, inputs) VALUES ($1, $2, $3)"
      " ON CONFLICT (session_id, seq) DO UPDATE SET inputs = excluded.inputs",
      {PgInt(inputs.session_id), PgInt(static_cast<int64_t>(inputs.seq)),
       PgText(internal::EncodeFusionInputs(inputs))});
  if (absl::IsNotFound(upserted.status())) {
    return absl::NotFoundError(absl::StrCat("keyframe seq ", inputs.seq, " of session ",
                                            inputs.session_id, " is not persisted"));
  }
  return upserted.status();
}

absl::Status PostgresResultsLog::UpsertFusionInputsAndPose(const FusionInputsRecord& inputs,
                                                           const PoseRecord& pose) {
  GEOLOC_RETURN_IF_ERROR(internal::CheckFusionInputs(inputs));
  GEOLOC_RETURN_IF_ERROR(internal::CheckFitsInt64(pose.seq, "pose seq"));
  GEOLOC_RETURN_IF_ERROR(internal::CheckFitsInt64(pose.fix_count, "pose fix_count"));
  // One statement, so one transaction and one commit: the inputs in a data-modifying WITH
  // (executed whether or not the pose insert reads it), then the pose.
  std::vector<PgParam> params = PoseParams(pose);
  params.push_back(PgInt(inputs.session_id));
  params.push_back(PgInt(static_cast<int64_t>(inputs.seq)));
  params.push_back(PgText(internal::EncodeFusionInputs(inputs)));
  auto upserted = ExecForSession(
      pose.session_id,
      absl::StrCat("WITH f AS (INSERT INTO keyframe_fusion_inputs (session_id, seq, inputs)"
                   " VALUES ($25, $26, $27) ON CONFLICT (session_id, seq) DO UPDATE SET"
                   " inputs = excluded.inputs RETURNING 1) ",
                   kUpsertPoseSql),
      params);
  if (absl::IsNotFound(upserted.status())) {
    return absl::NotFoundError(absl::StrCat("keyframe seq ", inputs.seq, " of session ",
                                            inputs.session_id, " is not persisted"));
  }
  return upserted.status();
}

absl::StatusOr<std::vector<FusionInputsRecord>> PostgresResultsLog::ListFusionInputs(
    int64_t session_id) {
  GEOLOC_ASSIGN_OR_RETURN(PgResult r, Exec("SELECT seq, inputs FROM keyframe_fusion_inputs"
                                           " WHERE session_id = $1 ORDER BY seq",
                                           {PgInt(session_id)}));
  std::vector<FusionInputsRecord> out;
  out.reserve(static_cast<size_t>(r.rows()));
  for (int row = 0; row < r.rows(); ++row) {
    GEOLOC_ASSIGN_OR_RETURN(FusionInputsRecord f,
                            internal::DecodeFusionInputs(r.Text(row, 1), session_id,
                                                         static_cast<uint64_t>(r.Int64(row, 0))));
    out.push_back(std::move(f));
  }
  return out;
}

absl::StatusOr<std::vector<SessionSummary>> PostgresResultsLog::ListSessions() {
  GEOLOC_ASSIGN_OR_RETURN(
      PgResult r, Exec(absl::StrCat("SELECT ", kSessionColumns,
                                    ", (SELECT count(*) FROM keyframes WHERE session_id = s.id),"
                                    " (SELECT count(*) FROM poses WHERE session_id = s.id),"
                                    " (SELECT count(*) FROM objects WHERE session_id = s.id)"
                                    " FROM sessions AS s ORDER BY s.id")));
  std::vector<SessionSummary> sessions(static_cast<size_t>(r.rows()));
  for (int row = 0; row < r.rows(); ++row) {
    SessionSummary& s = sessions[static_cast<size_t>(row)];
    s.session = ReadSession(r, row);
    s.keyframes = static_cast<uint64_t>(r.Int64(row, 8));
    s.poses = static_cast<uint64_t>(r.Int64(row, 9));
    s.objects = static_cast<uint64_t>(r.Int64(row, 10));
  }
  return sessions;
}

absl::StatusOr<ResultsCounts> PostgresResultsLog::CountResults() {
  GEOLOC_ASSIGN_OR_RETURN(PgResult r, Exec("SELECT (SELECT count(*) FROM sessions),"
                                           " (SELECT count(*) FROM keyframes),"
                                           " (SELECT count(*) FROM poses),"
                                           " (SELECT count(*) FROM objects)"));
  ResultsCounts counts;
  counts.sessions = static_cast<uint64_t>(r.Int64(0, 0));
  counts.keyframes = static_cast<uint64_t>(r.Int64(0, 1));
  counts.poses = static_cast<uint64_t>(r.Int64(0, 2));
  counts.objects = static_cast<uint64_t>(r.Int64(0, 3));
  return counts;
}

namespace {

int64_t LockKey(int64_t session_id) {
  // Session ids are BIGSERIAL; the key is the low 32 bits (ids 2^32 apart would contend, never
  // share a claim).
  return static_cast<int32_t>(static_cast<uint32_t>(session_id & 0xffffffff));
}

absl::StatusOr<bool> TryLock(PgConnection& connection, int64_t session_id) {
  GEOLOC_ASSIGN_OR_RETURN(PgResult r,
                          connection.Exec("SELECT pg_try_advisory_lock($1::int, $2::int)",
                                          {PgInt(kAdvisoryLockClass), PgInt(LockKey(session_id))}));
  return r.Bool(0, 0);
}

}  // namespace

absl::Status PostgresResultsLog::ClaimSessionWriter(int64_t session_id, double wait_s) {
  {
    std::lock_guard<std::mutex> lock(claims_mutex_);
    if (claims_.count(session_id) != 0) {
      return absl::AbortedError(
          absl::StrCat("session ", session_id, " is already claimed by this process"));
    }
  }
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration<double>(wait_s > 0 ? wait_s : 0);
  auto claim = std::make_shared<Claim>();
  GEOLOC_ASSIGN_OR_RETURN(claim->connection, PgConnection::Connect(url_));
  while (true) {
    GEOLOC_ASSIGN_OR_RETURN(bool locked, TryLock(*claim->connection, session_id));
    if (locked) break;
    if (std::chrono::steady_clock::now() >= deadline) {
      return absl::AbortedError(absl::StrCat(
          "session ", session_id, " is being written by another server replica (it holds the "
          "session's writer lock in the results store); a resume takes over once that replica's "
          "stream or process is gone"));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::lock_guard<std::mutex> lock(claims_mutex_);
  if (!claims_.emplace(session_id, std::move(claim)).second) {
    return absl::AbortedError(  // a second thread of this process claimed it meanwhile
        absl::StrCat("session ", session_id, " is already claimed by this process"));
  }
  return absl::OkStatus();
}

void PostgresResultsLog::ReleaseSessionWriter(int64_t session_id) {
  std::shared_ptr<Claim> claim;
  {
    std::lock_guard<std::mutex> lock(claims_mutex_);
    auto it = claims_.find(session_id);
    if (it == claims_.end()) return;
    claim = std::move(it->second);
    claims_.erase(it);
  }
  // Closing the connection (when the last write in flight on it is done) drops the lock.
  std::lock_guard<std::mutex> lock(claim->mutex);
  claim->connection.reset();
}

absl::StatusOr<PgResult> PostgresResultsLog::ExecForSession(int64_t session_id,
                                                            const std::string& sql,
                                                            const std::vector<PgParam>& params) {
  std::shared_ptr<Claim> claim;
  {
    std::lock_guard<std::mutex> lock(claims_mutex_);
    auto it = claims_.find(session_id);
    if (it != claims_.end()) claim = it->second;
  }
  if (claim == nullptr) return Exec(sql, params);
  std::lock_guard<std::mutex> lock(claim->mutex);
  if (claim->connection == nullptr) return Exec(sql, params);  // released meanwhile
  if (!claim->connection->healthy()) {
    // The lock went with the broken connection: take it again, unless someone else has.
    GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<PgConnection> fresh, PgConnection::Connect(url_));
    GEOLOC_ASSIGN_OR_RETURN(bool locked, TryLock(*fresh, session_id));
    if (!locked) {
      return absl::AbortedError(absl::StrCat(
          "lost the writer claim of session ", session_id, " (the connection to the results "
          "store broke and another replica took the session over); end this stream"));
    }
    claim->connection = std::move(fresh);
  }
  return claim->connection->Exec(sql, params);
}

}  // namespace geoloc
