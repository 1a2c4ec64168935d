// SqliteDatabase, part 3: the results log (sessions, keyframes, fusion inputs, poses, objects). AppendKeyframe
// inserts the keyframe and advances sessions.last_seq in one transaction, committed (WAL,
// synchronous=FULL) before it returns.
#include <string>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "db/fusion_inputs_codec.h"
#include "db/record_checks.h"
#include "db/sqlite_database.h"
#include "db/sqlite_statement.h"
#include "db/token_hash.h"
#include <sqlite3.h>

namespace geoloc {
namespace {

constexpr char kSessionColumns[] =
    "s.id, s.public_id, s.drone_id, s.resume_token, s.camera, s.started_unix_s,"
    " s.ended_unix_s, s.last_seq";

SessionRecord ReadSession(const Statement& row) {
  SessionRecord session;
  session.id = row.ColumnInt64(0);
  session.public_id = row.ColumnText(1);
  session.drone_id = row.ColumnText(2);
  session.resume_token = row.ColumnText(3);
  session.camera = row.ColumnBlob(4);
  session.started_unix_s = row.ColumnDouble(5);
  session.ended_unix_s = row.ColumnDouble(6);
  session.last_seq = static_cast<uint64_t>(row.ColumnInt64(7));
  return session;
}

}  // namespace

absl::Status SqliteDatabase::CheckSessionExistsLocked(int64_t session_id) {
  GEOLOC_ASSIGN_OR_RETURN(Statement select,
                          Statement::Prepare(db_, "SELECT 1 FROM sessions WHERE id = ?1"));
  select.BindInt64(1, session_id);
  GEOLOC_ASSIGN_OR_RETURN(bool row, select.Step());
  if (!row) return absl::NotFoundError(absl::StrCat("session ", session_id, " not found"));
  return absl::OkStatus();
}

absl::StatusOr<SessionRecord> SqliteDatabase::CreateSession(const SessionRecord& session) {
  SessionRecord created = session;
  if (created.public_id.empty()) {
    GEOLOC_ASSIGN_OR_RETURN(created.public_id, RandomHex(16));
  }
  if (created.resume_token.empty()) {
    GEOLOC_ASSIGN_OR_RETURN(created.resume_token, RandomHex(16));
  }
  created.last_seq = 0;
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Statement insert, Statement::Prepare(db_,
      "INSERT INTO sessions (public_id, drone_id, resume_token, camera, started_unix_s,"
      " ended_unix_s, last_seq) VALUES (?1, ?2, ?3, ?4, ?5, ?6, 0)"));
  GEOLOC_RETURN_IF_ERROR(insert.BindText(1, created.public_id)
                             .BindText(2, created.drone_id)
                             .BindText(3, StoredTokenHash(created.resume_token))
                             .BindBlob(4, created.camera)
                             .BindDouble(5, created.started_unix_s)
                             .BindDouble(6, created.ended_unix_s)
                             .Run());
  created.id = sqlite3_last_insert_rowid(db_);
  return created;
}

absl::StatusOr<SessionRecord> SqliteDatabase::FindSessionByResumeToken(const std::string& token) {
  if (token.empty()) return absl::NotFoundError("no session with that resume token");
  const std::string hashed = StoredTokenHash(token);
  std::lock_guard<std::mutex> lock(mutex_);
  // ?2: sessions written before tokens were hashed hold them in plain text; the first resume
  // re-stores such a token hashed.
  GEOLOC_ASSIGN_OR_RETURN(Statement select, Statement::Prepare(db_, absl::StrCat(
      "SELECT ", kSessionColumns, " FROM sessions AS s WHERE s.resume_token IN (?1, ?2)")));
  select.BindText(1, hashed).BindText(2, token);
  GEOLOC_ASSIGN_OR_RETURN(bool row, select.Step());
  if (!row) return absl::NotFoundError("no session with that resume token");
  SessionRecord found = ReadSession(select);
  if (found.resume_token != hashed) {
    GEOLOC_ASSIGN_OR_RETURN(Statement update, Statement::Prepare(db_,
        "UPDATE sessions SET resume_token = ?1 WHERE id = ?2"));
    GEOLOC_RETURN_IF_ERROR(update.BindText(1, hashed).BindInt64(2, found.id).Run());
  }
  found.resume_token = token;  // the caller presented it; the store keeps only the hash
  return found;
}

absl::StatusOr<SessionRecord> SqliteDatabase::GetSession(int64_t session_id) {
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Statement select, Statement::Prepare(db_, absl::StrCat(
      "SELECT ", kSessionColumns, " FROM sessions AS s WHERE s.id = ?1")));
  select.BindInt64(1, session_id);
  GEOLOC_ASSIGN_OR_RETURN(bool row, select.Step());
  if (!row) return absl::NotFoundError(absl::StrCat("session ", session_id, " not found"));
  return ReadSession(select);
}

absl::Status SqliteDatabase::EndSession(int64_t session_id, double ended_unix_s) {
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Statement update, Statement::Prepare(db_,
      "UPDATE sessions SET ended_unix_s = ?2 WHERE id = ?1"));
  GEOLOC_RETURN_IF_ERROR(update.BindInt64(1, session_id).BindDouble(2, ended_unix_s).Run());
  if (sqlite3_changes(db_) == 0) {
    return absl::NotFoundError(absl::StrCat("session ", session_id, " not found"));
  }
  return absl::OkStatus();
}

absl::Status SqliteDatabase::AppendKeyframe(const KeyframeRecord& keyframe) {
  if (keyframe.seq == 0) {
    return absl::InvalidArgumentError("keyframe seq must be >= 1 (0 means none)");
  }
  GEOLOC_RETURN_IF_ERROR(internal::CheckFitsInt64(keyframe.seq, "keyframe seq"));
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Transaction transaction, Transaction::Begin(db_));
  GEOLOC_RETURN_IF_ERROR(CheckSessionExistsLocked(keyframe.session_id));
  GEOLOC_ASSIGN_OR_RETURN(Statement insert, Statement::Prepare(db_,
      "INSERT INTO keyframes (session_id, seq, timestamp_s, received_unix_s, q_w, q_x, q_y, q_z,"
      " t_x, t_y, t_z, vo_segment, has_gnss, gnss_latitude_deg, gnss_longitude_deg,"
      " gnss_height_m, gnss_horizontal_sigma_m, gnss_vertical_sigma_m, image_bytes,"
      " detection_count, map_point_count, jpeg) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9,"
      " ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19, ?20, ?21, ?22)"));
  insert.BindInt64(1, keyframe.session_id)
      .BindInt64(2, static_cast<int64_t>(keyframe.seq))
      .BindDouble(3, keyframe.timestamp_s)
      .BindDouble(4, keyframe.received_unix_s);
  for (int i = 0; i < 4; ++i) insert.BindDouble(5 + i, keyframe.vo_from_cam_q[i]);
  for (int i = 0; i < 3; ++i) insert.BindDouble(9 + i, keyframe.vo_from_cam_t[i]);
  insert.BindInt64(12, keyframe.vo_segment)
      .BindInt64(13, keyframe.has_gnss ? 1 : 0)
      .BindDouble(14, keyframe.gnss_latitude_deg)
      .BindDouble(15, keyframe.gnss_longitude_deg)
      .BindDouble(16, keyframe.gnss_height_m)
      .BindDouble(17, keyframe.gnss_horizontal_sigma_m)
      .BindDouble(18, keyframe.gnss_vertical_sigma_m)
      .BindInt64(19, keyframe.image_bytes)
      .BindInt64(20, keyframe.detection_count)
      .BindInt64(21, keyframe.map_point_count);
  if (keyframe.jpeg.empty()) {
    insert.BindNull(22);
  } else {
    insert.BindBlob(22, keyframe.jpeg);
  }
  absl::Status inserted = insert.Run();
  if (absl::IsAlreadyExists(inserted)) {
    return absl::AlreadyExistsError(absl::StrCat("keyframe seq ", keyframe.seq,
                                                 " of session ", keyframe.session_id,
                                                 " is already persisted"));
  }
  GEOLOC_RETURN_IF_ERROR(inserted);
  GEOLOC_ASSIGN_OR_RETURN(Statement advance, Statement::Prepare(db_,
      "UPDATE sessions SET last_seq = max(last_seq, ?2) WHERE id = ?1"));
  GEOLOC_RETURN_IF_ERROR(advance.BindInt64(1, keyframe.session_id)
                             .BindInt64(2, static_cast<int64_t>(keyframe.seq))
                             .Run());
  return transaction.Commit();
}

absl::Status SqliteDatabase::UpsertPose(const PoseRecord& pose) {
  GEOLOC_RETURN_IF_ERROR(internal::CheckFitsInt64(pose.seq, "pose seq"));
  GEOLOC_RETURN_IF_ERROR(internal::CheckFitsInt64(pose.fix_count, "pose fix_count"));
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Transaction transaction, Transaction::Begin(db_));
  GEOLOC_RETURN_IF_ERROR(UpsertPoseLocked(pose));
  return transaction.Commit();
}

absl::Status SqliteDatabase::UpsertPoseLocked(const PoseRecord& pose) {
  GEOLOC_RETURN_IF_ERROR(CheckSessionExistsLocked(pose.session_id));
  GEOLOC_ASSIGN_OR_RETURN(Statement upsert, Statement::Prepare(db_,
      "INSERT OR REPLACE INTO poses (session_id, seq, status, latitude_deg, longitude_deg,"
      " height_m, q_w, q_x, q_y, q_z, cov_0, cov_1, cov_2, cov_3, cov_4, cov_5, cov_6, cov_7,"
      " cov_8, heading_sigma_deg, metric_scale, fix_source, fix_count, reason) VALUES (?1, ?2,"
      " ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19, ?20, ?21,"
      " ?22, ?23, ?24)"));
  upsert.BindInt64(1, pose.session_id)
      .BindInt64(2, static_cast<int64_t>(pose.seq))
      .BindInt64(3, pose.status)
      .BindDouble(4, pose.latitude_deg)
      .BindDouble(5, pose.longitude_deg)
      .BindDouble(6, pose.height_m);
  for (int i = 0; i < 4; ++i) upsert.BindDouble(7 + i, pose.enu_from_cam_q[i]);
  for (int i = 0; i < 9; ++i) upsert.BindDouble(11 + i, pose.covariance_enu[i]);
  return upsert.BindDouble(20, pose.heading_sigma_deg)
      .BindDouble(21, pose.metric_scale)
      .BindInt64(22, pose.fix_source)
      .BindInt64(23, static_cast<int64_t>(pose.fix_count))
      .BindText(24, pose.reason)
      .Run();
}

absl::Status SqliteDatabase::UpsertObject(const ObjectRecord& object) {
  GEOLOC_RETURN_IF_ERROR(internal::CheckFitsInt64(object.track_id, "object track_id"));
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Transaction transaction, Transaction::Begin(db_));
  GEOLOC_RETURN_IF_ERROR(CheckSessionExistsLocked(object.session_id));
  GEOLOC_ASSIGN_OR_RETURN(Statement upsert, Statement::Prepare(db_,
      "INSERT OR REPLACE INTO objects (session_id, track_id, class_name, latitude_deg,"
      " longitude_deg, height_m, sigma_m, observation_count)"
      " VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)"));
  GEOLOC_RETURN_IF_ERROR(upsert.BindInt64(1, object.session_id)
                             .BindInt64(2, static_cast<int64_t>(object.track_id))
                             .BindText(3, object.class_name)
                             .BindDouble(4, object.latitude_deg)
                             .BindDouble(5, object.longitude_deg)
                             .BindDouble(6, object.height_m)
                             .BindDouble(7, object.sigma_m)
                             .BindInt64(8, object.observation_count)
                             .Run());
  return transaction.Commit();
}

absl::StatusOr<std::vector<KeyframeRecord>> SqliteDatabase::ListKeyframes(int64_t session_id) {
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Statement select, Statement::Prepare(db_,
      "SELECT seq, timestamp_s, received_unix_s, q_w, q_x, q_y, q_z, t_x, t_y, t_z, vo_segment,"
      " has_gnss, gnss_latitude_deg, gnss_longitude_deg, gnss_height_m,"
      " gnss_horizontal_sigma_m, gnss_vertical_sigma_m, image_bytes, detection_count,"
      " map_point_count, jpeg FROM keyframes WHERE session_id = ?1 ORDER BY seq"));
  select.BindInt64(1, session_id);
  std::vector<KeyframeRecord> keyframes;
  while (true) {
    GEOLOC_ASSIGN_OR_RETURN(bool row, select.Step());
    if (!row) break;
    KeyframeRecord& k = keyframes.emplace_back();
    k.session_id = session_id;
    k.seq = static_cast<uint64_t>(select.ColumnInt64(0));
    k.timestamp_s = select.ColumnDouble(1);
    k.received_unix_s = select.ColumnDouble(2);
    for (int i = 0; i < 4; ++i) k.vo_from_cam_q[i] = select.ColumnDouble(3 + i);
    for (int i = 0; i < 3; ++i) k.vo_from_cam_t[i] = select.ColumnDouble(7 + i);
    k.vo_segment = static_cast<uint32_t>(select.ColumnInt64(10));
    k.has_gnss = select.ColumnInt64(11) != 0;
    k.gnss_latitude_deg = select.ColumnDouble(12);
    k.gnss_longitude_deg = select.ColumnDouble(13);
    k.gnss_height_m = select.ColumnDouble(14);
    k.gnss_horizontal_sigma_m = select.ColumnDouble(15);
    k.gnss_vertical_sigma_m = select.ColumnDouble(16);
    k.image_bytes = static_cast<uint32_t>(select.ColumnInt64(17));
    k.detection_count = static_cast<uint32_t>(select.ColumnInt64(18));
    k.map_point_count = static_cast<uint32_t>(select.ColumnInt64(19));
    k.jpeg = select.ColumnBlob(20);
  }
  return keyframes;
}

absl::StatusOr<std::vector<PoseRecord>> SqliteDatabase::ListPoses(int64_t session_id) {
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Statement select, Statement::Prepare(db_,
      "SELECT seq, status, latitude_deg, longitude_deg, height_m, q_w, q_x, q_y, q_z, cov_0,"
      " cov_1, cov_2, cov_3, cov_4, cov_5, cov_6, cov_7, cov_8, heading_sigma_deg,"
      " metric_scale, fix_source, fix_count, reason FROM poses WHERE session_id = ?1"
      " ORDER BY seq"));
  select.BindInt64(1, session_id);
  std::vector<PoseRecord> poses;
  while (true) {
    GEOLOC_ASSIGN_OR_RETURN(bool row, select.Step());
    if (!row) break;
    PoseRecord& p = poses.emplace_back();
    p.session_id = session_id;
    p.seq = static_cast<uint64_t>(select.ColumnInt64(0));
    p.status = static_cast<int>(select.ColumnInt64(1));
    p.latitude_deg = select.ColumnDouble(2);
    p.longitude_deg = select.ColumnDouble(3);
    p.height_m = select.ColumnDouble(4);
    for (int i = 0; i < 4; ++i) p.enu_from_cam_q[i] = select.ColumnDouble(5 + i);
    for (int i = 0; i < 9; ++i) p.covariance_enu[i] = select.ColumnDouble(9 + i);
    p.heading_sigma_deg = select.ColumnDouble(18);
    p.metric_scale = select.ColumnDouble(19);
    p.fix_source = static_cast<int>(select.ColumnInt64(20));
    p.fix_count = static_cast<uint64_t>(select.ColumnInt64(21));
    p.reason = select.ColumnText(22);
  }
  return poses;
}

absl::StatusOr<std::vector<ObjectRecord>> SqliteDatabase::ListObjects(int64_t session_id) {
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Statement select, Statement::Prepare(db_,
      "SELECT track_id, class_name, latitude_deg, longitude_deg, height_m, sigma_m,"
      " observation_count FROM objects WHERE session_id = ?1 ORDER BY track_id"));
  select.BindInt64(1, session_id);
  std::vector<ObjectRecord> objects;
  while (true) {
    GEOLOC_ASSIGN_OR_RETURN(bool row, select.Step());
    if (!row) break;
    ObjectRecord& o = objects.emplace_back();
    o.session_id = session_id;
    o.track_id = static_cast<uint64_t>(select.ColumnInt64(0));
    o.class_name = select.ColumnText(1);
    o.latitude_deg = select.ColumnDouble(2);
    o.longitude_deg = select.ColumnDouble(3);
    o.height_m = select.ColumnDouble(4);
    o.sigma_m = select.ColumnDouble(5);
    o.observation_count = static_cast<uint32_t>(select.ColumnInt64(6));
  }
  return objects;
}

absl::Status SqliteDatabase::UpsertFusionInputs(const FusionInputsRecord& inputs) {
  GEOLOC_RETURN_IF_ERROR(internal::CheckFusionInputs(inputs));
  const std::string encoded = internal::EncodeFusionInputs(inputs);
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Transaction transaction, Transaction::Begin(db_));
  GEOLOC_RETURN_IF_ERROR(UpsertFusionInputsLocked(inputs, encoded));
  return transaction.Commit();
}

absl::Status SqliteDatabase::UpsertFusionInputsAndPose(const FusionInputsRecord& inputs,
                                                       const PoseRecord& pose) {
  GEOLOC_RETURN_IF_ERROR(internal::CheckFusionInputs(inputs));
  GEOLOC_RETURN_IF_ERROR(internal::CheckFitsInt64(pose.seq, "pose seq"));
  GEOLOC_RETURN_IF_ERROR(internal::CheckFitsInt64(pose.fix_count, "pose fix_count"));
  const std::string encoded = internal::EncodeFusionInputs(inputs);
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Transaction transaction, Transaction::Begin(db_));
  GEOLOC_RETURN_IF_ERROR(UpsertFusionInputsLocked(inputs, encoded));
  GEOLOC_RETURN_IF_ERROR(UpsertPoseLocked(pose));
  return transaction.Commit();
}

absl::Status SqliteDatabase::UpsertFusionInputsLocked(const FusionInputsRecord& inputs,
                                                      const std::string& encoded) {
  GEOLOC_RETURN_IF_ERROR(CheckSessionExistsLocked(inputs.session_id));
  GEOLOC_ASSIGN_OR_RETURN(Statement keyframe, Statement::Prepare(db_,
      "SELECT 1 FROM keyframes WHERE session_id = ?1 AND seq = ?2"));
  keyframe.BindInt64(1, inputs.session_id).BindInt64(2, static_cast<int64_t>(inputs.seq));
  GEOLOC_ASSIGN_OR_RETURN(bool persisted, keyframe.Step());
  if (!persisted) {
    return absl::NotFoundError(absl::StrCat("keyframe seq ", inputs.seq, " of session ",
                                            inputs.session_id, " is not persisted"));
  }
  GEOLOC_ASSIGN_OR_RETURN(Statement upsert, Statement::Prepare(db_,
      "INSERT OR REPLACE INTO keyframe_fusion_inputs (session_id, seq, inputs)"
      " VALUES (?1, ?2, ?3)"));
  return upsert.BindInt64(1, inputs.session_id)
      .BindInt64(2, static_cast<int64_t>(inputs.seq))
      .BindText(3, encoded)
      .Run();
}

absl::StatusOr<std::vector<FusionInputsRecord>> SqliteDatabase::ListFusionInputs(
    int64_t session_id) {
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Statement select, Statement::Prepare(db_,
      "SELECT seq, inputs FROM keyframe_fusion_inputs WHERE session_id = ?1 ORDER BY seq"));
  select.BindInt64(1, session_id);
  std::vector<FusionInputsRecord> out;
  while (true) {
    GEOLOC_ASSIGN_OR_RETURN(bool row, select.Step());
    if (!row) break;
    GEOLOC_ASSIGN_OR_RETURN(FusionInputsRecord f,
                            internal::DecodeFusionInputs(
                                select.ColumnText(1), session_id,
                                static_cast<uint64_t>(select.ColumnInt64(0))));
    out.push_back(std::move(f));
  }
  return out;
}

absl::StatusOr<std::vector<SessionSummary>> SqliteDatabase::ListSessions() {
  std::lock_guard<std::mutex> lock(mutex_);
  GEOLOC_ASSIGN_OR_RETURN(Statement select, Statement::Prepare(db_, absl::StrCat(
      "SELECT ", kSessionColumns,
      ", (SELECT count(*) FROM keyframes WHERE session_id = s.id),"
      " (SELECT count(*) FROM poses WHERE session_id = s.id),"
      " (SELECT count(*) FROM objects WHERE session_id = s.id)"
      " FROM sessions AS s ORDER BY s.id")));
  std::vector<SessionSummary> sessions;
  while (true) {
    GEOLOC_ASSIGN_OR_RETURN(bool row, select.Step());
    if (!row) break;
    SessionSummary& summary = sessions.emplace_back();
    summary.session = ReadSession(select);
    summary.keyframes = static_cast<uint64_t>(select.ColumnInt64(8));
    summary.poses = static_cast<uint64_t>(select.ColumnInt64(9));
    summary.objects = static_cast<uint64_t>(select.ColumnInt64(10));
  }
  return sessions;
}

}  // namespace geoloc
