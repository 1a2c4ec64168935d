// Implementation of the SQLite RAII helpers (db/sqlite_statement.h).
#include "db/sqlite_statement.h"

#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"

namespace geoloc {

absl::Status SqliteStatus(sqlite3* db, int rc, std::string_view context) {
  // sqlite3_errmsg describes the most recent failure on `db`; fall back to the code's text when
  // there is no connection or the connection's last error is a different one.
  std::string message = sqlite3_errstr(rc);
  if (db != nullptr && sqlite3_extended_errcode(db) == rc) message = sqlite3_errmsg(db);
  std::string text = absl::StrCat(std::string(context), ": ", message, " (sqlite code ", rc, ")");
  switch (rc) {
    case SQLITE_CONSTRAINT_UNIQUE:
    case SQLITE_CONSTRAINT_PRIMARYKEY:
    case SQLITE_CONSTRAINT_ROWID:
      return absl::AlreadyExistsError(text);
    case SQLITE_CONSTRAINT_CHECK:
    case SQLITE_CONSTRAINT_NOTNULL:
    case SQLITE_CONSTRAINT_DATATYPE:
      return absl::InvalidArgumentError(text);
    case SQLITE_CONSTRAINT_FOREIGNKEY:
      return absl::FailedPreconditionError(text);
    default:
      break;
  }
  switch (rc & 0xff) {
    case SQLITE_CONSTRAINT:
    case SQLITE_RANGE:
    case SQLITE_TOOBIG:
    case SQLITE_MISMATCH:
      return absl::InvalidArgumentError(text);
    case SQLITE_READONLY:
    case SQLITE_NOTADB:
    case SQLITE_CORRUPT:
    case SQLITE_SCHEMA:
      return absl::FailedPreconditionError(text);
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
      return absl::UnavailableError(text);
    case SQLITE_FULL:
    case SQLITE_NOMEM:
      return absl::ResourceExhaustedError(text);
    case SQLITE_CANTOPEN:
      return absl::NotFoundError(text);
    case SQLITE_PERM:
    case SQLITE_AUTH:
      return absl::PermissionDeniedError(text);
    default:
      return absl::InternalError(text);
  }
}

absl::Status ExecSql(sqlite3* db, const std::string& sql) {
  char* error = nullptr;
  int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &error);
  if (rc == SQLITE_OK) return absl::OkStatus();
  int extended = sqlite3_extended_errcode(db);
  std::string message = error != nullptr ? error : sqlite3_errstr(rc);
  sqlite3_free(error);
  std::string first_line = sql.substr(0, sql.find('\n'));
  absl::Status status = SqliteStatus(nullptr, extended, "");
  return absl::Status(status.code(), absl::StrCat("SQL '", first_line.substr(0, 60), "': ",
                                                  message, " (sqlite code ", extended, ")"));
}

absl::StatusOr<Statement> Statement::Prepare(sqlite3* db, std::string_view sql) {
  if (sql.size() > static_cast<size_t>(std::numeric_limits<int>::max())) {
    return absl::InvalidArgumentError("SQL statement too long");
  }
  sqlite3_stmt* stmt = nullptr;
  const char* tail = nullptr;
  int rc = sqlite3_prepare_v2(db, sql.data(), static_cast<int>(sql.size()), &stmt, &tail);
  if (rc != SQLITE_OK) {
    sqlite3_finalize(stmt);
    return SqliteStatus(db, sqlite3_extended_errcode(db),
                        absl::StrCat("prepare '", std::string(sql.substr(0, 60)), "'"));
  }
  if (stmt == nullptr) return absl::InvalidArgumentError("empty SQL statement");
  Statement statement(db, stmt);
  std::string_view rest(tail, sql.data() + sql.size() - tail);
  if (rest.find_first_not_of(" \t\r\n;") != std::string_view::npos) {
    return absl::InvalidArgumentError(
        absl::StrCat("Statement::Prepare takes one statement; trailing text '", std::string(rest), "'"));
  }
  return statement;
}

Statement::Statement(Statement&& other) noexcept
    : db_(other.db_), stmt_(other.stmt_), bind_status_(std::move(other.bind_status_)) {
  other.stmt_ = nullptr;
}

Statement& Statement::operator=(Statement&& other) noexcept {
  if (this != &other) {
    sqlite3_finalize(stmt_);
    db_ = other.db_;
    stmt_ = other.stmt_;
    bind_status_ = std::move(other.bind_status_);
    other.stmt_ = nullptr;
  }
  return *this;
}

Statement::~Statement() { sqlite3_finalize(stmt_); }

void Statement::RecordBind(int rc, int index) {
  if (rc != SQLITE_OK && bind_status_.ok()) {
    bind_status_ = SqliteStatus(db_, rc, absl::StrCat("bind parameter ", index));
  }
}

Statement& Statement::BindInt64(int index, int64_t value) {
  RecordBind(sqlite3_bind_int64(stmt_, index, value), index);
  return *this;
}

Statement& Statement::BindDouble(int index, double value) {
  RecordBind(sqlite3_bind_double(stmt_, index, value), index);
  return *this;
}

Statement& Statement::BindText(int index, std::string_view value) {
  // A non-null pointer is required even for "" so SQLite binds an empty text, not NULL.
  RecordBind(sqlite3_bind_text64(stmt_, index, value.empty() ? "" : value.data(), value.size(),
                                 SQLITE_TRANSIENT, SQLITE_UTF8),
             index);
  return *this;
}

Statement& Statement::BindBlob(int index, std::string_view value) {
  if (value.empty()) {
    RecordBind(sqlite3_bind_zeroblob(stmt_, index, 0), index);
  } else {
    RecordBind(sqlite3_bind_blob64(stmt_, index, value.data(), value.size(), SQLITE_TRANSIENT),
               index);
  }
  return *this;
}

Statement& Statement::BindNull(int index) {
  RecordBind(sqlite3_bind_null(stmt_, index), index);
  return *this;
}

absl::StatusOr<bool> Statement::Step() {
  if (!bind_status_.ok()) return bind_status_;
  int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  const char* sql = sqlite3_sql(stmt_);
  std::string context = absl::StrCat("step '", std::string(std::string_view(sql).substr(0, 60)), "'");
  return SqliteStatus(db_, sqlite3_extended_errcode(db_), context);
}

absl::Status Statement::Run() {
  absl::StatusOr<bool> row = Step();
  if (!row.ok()) return row.status();
  if (*row) return absl::InternalError("Statement::Run: statement returned a row");
  return absl::OkStatus();
}

void Statement::Reset() {
  sqlite3_reset(stmt_);  // NOLINT: the result repeats the last Step() error, already reported
  bind_status_ = absl::OkStatus();
}

int64_t Statement::ColumnInt64(int column) const { return sqlite3_column_int64(stmt_, column); }

double Statement::ColumnDouble(int column) const { return sqlite3_column_double(stmt_, column); }

std::string Statement::ColumnText(int column) const {
  const unsigned char* text = sqlite3_column_text(stmt_, column);
  if (text == nullptr) return "";
  return std::string(reinterpret_cast<const char*>(text), sqlite3_column_bytes(stmt_, column));
}

std::string Statement::ColumnBlob(int column) const {
  const void* blob = sqlite3_column_blob(stmt_, column);
  if (blob == nullptr) return "";
  return std::string(static_cast<const char*>(blob), sqlite3_column_bytes(stmt_, column));
}

bool Statement::ColumnIsNull(int column) const {
  return sqlite3_column_type(stmt_, column) == SQLITE_NULL;
}

absl::StatusOr<Transaction> Transaction::Begin(sqlite3* db) {
  if (!sqlite3_get_autocommit(db)) {  // an outer transaction is open: nest
    absl::Status status = ExecSql(db, "SAVEPOINT geoloc_nested");
    if (!status.ok()) return status;
    return Transaction(db, /*savepoint=*/true);
  }
  absl::Status status = ExecSql(db, "BEGIN IMMEDIATE");
  if (!status.ok()) return status;
  return Transaction(db, /*savepoint=*/false);
}

Transaction::~Transaction() {
  // Rollback failures cannot be reported from a destructor; SQLite rolls back on its own when
  // an error already ended the transaction, which makes this a harmless no-op then.
  if (db_ != nullptr && !sqlite3_get_autocommit(db_)) {
    sqlite3_exec(db_, savepoint_ ? "ROLLBACK TO geoloc_nested; RELEASE geoloc_nested"
                                 : "ROLLBACK",
                 nullptr, nullptr, nullptr);
  }
}

absl::Status Transaction::Commit() {
  if (db_ == nullptr) return absl::FailedPreconditionError("transaction already finished");
  absl::Status status = ExecSql(db_, savepoint_ ? "RELEASE geoloc_nested" : "COMMIT");
  if (status.ok()) db_ = nullptr;  // on failure the destructor rolls back
  return status;
}

}  // namespace geoloc
