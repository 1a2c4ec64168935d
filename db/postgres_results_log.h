// PostgresResultsLog: the results log (sessions, keyframes, poses, objects) in a PostgreSQL
// database shared by server replicas on any host (libpq). Same contract as SqliteDatabase's
// results log (db/sqlite_database.h): same input checks and status codes, tokens stored
// hashed, AppendKeyframe one statement (keyframe row + last_seq advance, one implicit
// transaction) committed before it returns (synchronous_commit as the server configures it;
// PostgreSQL's default `on` waits for the WAL flush).
//
// Schema: geoloc_schema_version (version, name, applied_utc) plus the results tables,
// created / migrated forward on first open under a transaction-scoped advisory lock, so
// replicas starting together migrate once. A database newer than this build is
// FAILED_PRECONDITION.
//
// Writer claim: ClaimSessionWriter opens a connection dedicated to the session and takes the
// session-level advisory lock (kAdvisoryLockClass, low 32 bits of the session id) on it; the
// session's writes (AppendKeyframe, UpsertPose, UpsertFusionInputs, UpsertObject, EndSession) then run on that
// connection. ReleaseSessionWriter closes it. When the process dies, PostgreSQL finishes (or
// rolls back) the statement in flight on that connection, then sees the socket closed (the
// kernel closes it on SIGKILL; TCP keepalives cover a vanished host) and drops the lock: so a
// resume on another replica takes over exactly when the previous owner is gone, and after its
// last write. If the connection breaks while the process lives, the next write reconnects and
// re-takes the lock without waiting; if another replica holds it by then, the write is ABORTED
// (the claim is lost: the stream must end and the client resume).
// Connections: each live session holds one, plus the pool; PostgreSQL's max_connections must
// cover replicas x (max_sessions + pool_size).
//
// Other statements run on a small pool of connections (up to `pool_size`), so concurrent
// calls overlap. A broken connection is dropped and replaced on the next call; a call that
// failed on it returns UNAVAILABLE (the server then acks persisted = false and the client
// resends the keyframe).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <map>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "db/postgres_connection.h"
#include "db/results_store.h"

namespace geoloc {

// Schema version of the PostgreSQL results log this build writes and reads.
inline constexpr int kPostgresResultsSchemaVersion = 2;
// Advisory lock class ("GEOL") of the session writer claims.
inline constexpr int32_t kAdvisoryLockClass = 0x47454f4c;

struct PostgresResultsLogOptions {
  int pool_size = 4;  // statement connections, [1, 64]
};

class PostgresResultsLog : public ResultsLog {
 public:
  static absl::StatusOr<std::unique_ptr<PostgresResultsLog>> Open(
      const std::string& url, const PostgresResultsLogOptions& options = {});
  ~PostgresResultsLog() override;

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
  absl::StatusOr<std::vector<SessionSummary>> ListSessions() override;
  absl::StatusOr<ResultsCounts> CountResults() override;
  absl::Status ClaimSessionWriter(int64_t session_id, double wait_s) override;
  void ReleaseSessionWriter(int64_t session_id) override;
  std::string Describe() const override { return describe_; }

  // Schema version recorded in the database (max of geoloc_schema_version).
  absl::StatusOr<int> SchemaVersion();

 private:
  PostgresResultsLog(std::string url, PostgresResultsLogOptions options)
      : url_(std::move(url)), options_(options) {}

  // A pool connection for one call; handed back (or dropped when broken) on destruction.
  class Lease;
  absl::StatusOr<Lease> Acquire();
  void GiveBack(std::unique_ptr<PgConnection> connection);
  // Runs one statement on a pool connection.
  absl::StatusOr<PgResult> Exec(const std::string& sql, const std::vector<PgParam>& params = {});

  const std::string url_;
  const PostgresResultsLogOptions options_;
  std::string describe_;

  std::mutex pool_mutex_;
  std::condition_variable pool_freed_;
  std::vector<std::unique_ptr<PgConnection>> idle_;
  int open_ = 0;  // connections handed out or idle

  // A live session's writer claim: its connection holds the advisory lock.
  struct Claim {
    std::mutex mutex;  // one statement at a time on the connection
    std::unique_ptr<PgConnection> connection;
  };
  // Runs a write of `session_id`: on its claim's connection when this store holds the claim,
  // else on the pool.
  absl::StatusOr<PgResult> ExecForSession(int64_t session_id, const std::string& sql,
                                          const std::vector<PgParam>& params);

  std::mutex claims_mutex_;
  std::map<int64_t, std::shared_ptr<Claim>> claims_;
};

}  // namespace geoloc
