// Thin RAII helpers over libpq for the PostgreSQL results log (db/postgres_results_log.h):
// one connection, parameterised statements (text parameters, bytea sent binary), text results,
// and libpq / SQLSTATE errors mapped to absl::Status. Internal to db/.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

struct pg_conn;
struct pg_result;

namespace geoloc {

// One statement parameter: text (numbers, strings) or binary (bytea), or SQL NULL.
struct PgParam {
  std::string value;
  bool is_null = false;
  bool binary = false;
};
PgParam PgInt(int64_t value);
PgParam PgDouble(double value);  // exact round trip (17 significant digits, NaN / Infinity)
PgParam PgBool(bool value);
PgParam PgText(std::string value);
PgParam PgBytes(std::string value);  // bytea, sent in binary format
PgParam PgNull();

// A result's rows (text format). Column accessors take the row and column index.
class PgResult {
 public:
  explicit PgResult(pg_result* result) : result_(result) {}
  PgResult(PgResult&& other) noexcept : result_(other.result_) { other.result_ = nullptr; }
  PgResult& operator=(PgResult&& other) noexcept;
  PgResult(const PgResult&) = delete;
  PgResult& operator=(const PgResult&) = delete;
  ~PgResult();

  int rows() const;
  // Number of rows the command touched (UPDATE / INSERT / DELETE), 0 when not reported.
  uint64_t affected() const;
  bool IsNull(int row, int col) const;
  std::string Text(int row, int col) const;
  int64_t Int64(int row, int col) const;
  double Double(int row, int col) const;
  bool Bool(int row, int col) const;
  std::string Bytea(int row, int col) const;  // decoded from the hex output format

 private:
  pg_result* result_;
};

class PgConnection {
 public:
  // Connects to `url` (a libpq URI "postgresql://user@host:port/db?..." or key=value string).
  // Adds defaults the URL may override: connect_timeout=5, application_name=geoloc, TCP
  // keepalives (idle 10 s, interval 5 s, count 3) so a dead peer is noticed. UNAVAILABLE when
  // the server cannot be reached, PERMISSION_DENIED for rejected credentials, NOT_FOUND for a
  // missing database, INVALID_ARGUMENT for a malformed URL.
  static absl::StatusOr<std::unique_ptr<PgConnection>> Connect(const std::string& url);
  ~PgConnection();
  PgConnection(const PgConnection&) = delete;
  PgConnection& operator=(const PgConnection&) = delete;

  // Runs one statement ($1, $2, ... placeholders). Errors mapped from SQLSTATE:
  // 23505 unique -> ALREADY_EXISTS, 23503 foreign key -> NOT_FOUND, 22xxx / 23514 / 23502 ->
  // INVALID_ARGUMENT, 40001 / 40P01 -> ABORTED, 53xxx -> RESOURCE_EXHAUSTED, 28xxx ->
  // PERMISSION_DENIED, connection failures (08xxx, 57Pxx, broken socket) -> UNAVAILABLE.
  absl::StatusOr<PgResult> Exec(std::string_view sql, const std::vector<PgParam>& params = {});
  // Runs one or more statements without parameters (schema scripts).
  absl::Status ExecScript(std::string_view sql);

  // False once the connection broke (the server went away); such a connection is discarded.
  bool healthy() const;
  int backend_pid() const;
  // "host:port/dbname" (no credentials), for logs.
  std::string Describe() const;

 private:
  explicit PgConnection(pg_conn* conn) : conn_(conn) {}
  absl::Status ResultStatus(pg_result* result, std::string_view sql) const;
  pg_conn* conn_;
};

}  // namespace geoloc
