// Thin RAII helpers over the SQLite C API used by the store: a prepared Statement (bind, step,
// read columns), a Transaction guard that rolls back unless committed, and the mapping of SQLite
// result codes to absl::Status carrying sqlite's own message. Not thread-safe by themselves; the
// owner (SqliteDatabase) serialises access to the connection.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include <sqlite3.h>

namespace geoloc {

// Status for SQLite result `rc` (extended codes understood) on `db` (may be null), prefixed
// with `context`: constraint UNIQUE/PRIMARY KEY -> ALREADY_EXISTS, CHECK/NOT NULL ->
// INVALID_ARGUMENT, FOREIGN KEY / READONLY / NOTADB / CORRUPT -> FAILED_PRECONDITION,
// BUSY/LOCKED -> UNAVAILABLE, FULL -> RESOURCE_EXHAUSTED, CANTOPEN -> NOT_FOUND, else INTERNAL.
absl::Status SqliteStatus(sqlite3* db, int rc, std::string_view context);

// Runs a script of one or more SQL statements without parameters (DDL, PRAGMAs, BEGIN/COMMIT).
absl::Status ExecSql(sqlite3* db, const std::string& sql);

// A prepared statement. Bind* record the first failure, which Step() then returns, so a chain of
// binds needs one check. Parameter indices are 1-based, columns 0-based (as in SQLite).
class Statement {
 public:
  // Compiles exactly one SQL statement; INVALID_ARGUMENT-style status with sqlite's message on
  // a syntax error or unknown table.
  static absl::StatusOr<Statement> Prepare(sqlite3* db, std::string_view sql);

  Statement(Statement&& other) noexcept;
  Statement& operator=(Statement&& other) noexcept;
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  ~Statement();

  Statement& BindInt64(int index, int64_t value);
  Statement& BindDouble(int index, double value);
  Statement& BindText(int index, std::string_view value);
  // Binds a zero-length blob (not NULL) for empty `value`.
  Statement& BindBlob(int index, std::string_view value);
  Statement& BindNull(int index);

  // Advances: true when a row is available, false when the statement is done.
  absl::StatusOr<bool> Step();
  // Steps a statement that must produce no row (INSERT/UPDATE/DELETE).
  absl::Status Run();
  // Rewinds so the statement can run again (bindings are kept until rebound). sqlite3_reset's
  // result only repeats the error the last Step() already returned, so there is none here.
  void Reset();

  int64_t ColumnInt64(int column) const;
  double ColumnDouble(int column) const;
  std::string ColumnText(int column) const;   // "" for NULL
  std::string ColumnBlob(int column) const;   // "" for NULL or zero-length
  bool ColumnIsNull(int column) const;

 private:
  Statement(sqlite3* db, sqlite3_stmt* stmt) : db_(db), stmt_(stmt) {}
  void RecordBind(int rc, int index);

  sqlite3* db_ = nullptr;
  sqlite3_stmt* stmt_ = nullptr;
  absl::Status bind_status_;
};

// BEGIN IMMEDIATE on construction via Begin(); rolls back in the destructor unless Commit()
// succeeded. IMMEDIATE takes the write lock up front so a writer never deadlocks on upgrade.
// Inside an already open transaction (a ReferenceBatch) Begin() nests as a SAVEPOINT instead:
// Commit() releases it, the destructor rolls back to it, and the outer transaction decides.
class Transaction {
 public:
  static absl::StatusOr<Transaction> Begin(sqlite3* db);
  Transaction(Transaction&& other) noexcept : db_(other.db_), savepoint_(other.savepoint_) {
    other.db_ = nullptr;
  }
  Transaction& operator=(Transaction&&) = delete;
  Transaction(const Transaction&) = delete;
  ~Transaction();

  absl::Status Commit();

 private:
  Transaction(sqlite3* db, bool savepoint) : db_(db), savepoint_(savepoint) {}
  sqlite3* db_;  // null once committed or rolled back
  bool savepoint_ = false;
};

}  // namespace geoloc
