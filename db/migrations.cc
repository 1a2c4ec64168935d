// Migration runner (db/migrations.h): reads user_version, applies newer scripts in order.
#include "db/migrations.h"

#include <string>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "db/database.h"
#include "db/sqlite_statement.h"

namespace geoloc {
namespace {

absl::Status CheckMigrationList(absl::Span<const Migration> migrations, int target_version) {
  if (static_cast<int>(migrations.size()) != target_version) {
    return absl::InternalError(absl::StrCat("schema version ", target_version, " but ",
                                            migrations.size(), " migrations are embedded"));
  }
  for (size_t i = 0; i < migrations.size(); ++i) {
    if (migrations[i].version != static_cast<int>(i) + 1) {
      return absl::InternalError(absl::StrCat("migration ", std::string(migrations[i].name), " has version ",
                                              migrations[i].version, ", expected ", i + 1));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<int64_t> CountSchemaObjects(sqlite3* db) {
  GEOLOC_ASSIGN_OR_RETURN(Statement count,
                          Statement::Prepare(db, "SELECT count(*) FROM sqlite_master"));
  GEOLOC_ASSIGN_OR_RETURN(bool row, count.Step());
  if (!row) return absl::InternalError("count(*) returned no row");
  return count.ColumnInt64(0);
}

// Applies `migration` unless another connection got there first; the version is re-read
// under the write lock so two processes opening the same new file cannot both migrate it.
absl::Status ApplyMigration(sqlite3* db, const Migration& migration) {
  GEOLOC_ASSIGN_OR_RETURN(Transaction transaction, Transaction::Begin(db));
  GEOLOC_ASSIGN_OR_RETURN(int current, ReadUserVersion(db));
  if (current >= migration.version) return transaction.Commit();
  if (current != migration.version - 1) {
    return absl::InternalError(absl::StrCat("cannot apply ", std::string(migration.name), " to version ",
                                            current));
  }
  if (current == 0) {
    GEOLOC_ASSIGN_OR_RETURN(int64_t objects, CountSchemaObjects(db));
    if (objects > 0) {
      return absl::FailedPreconditionError(absl::StrCat(
          "not a geoloc map: the SQLite file has ", objects,
          " schema objects but no geoloc schema version (PRAGMA user_version = 0)"));
    }
  }
  absl::Status status = ExecSql(db, std::string(migration.sql));
  if (!status.ok()) {
    return absl::Status(status.code(), absl::StrCat("migration ", std::string(migration.name), " failed: ",
                                                    status.message()));
  }
  // PRAGMA takes no bound parameters; the version is an integer we control.
  GEOLOC_RETURN_IF_ERROR(
      ExecSql(db, absl::StrCat("PRAGMA user_version = ", migration.version)));
  return transaction.Commit();
}

}  // namespace

absl::StatusOr<int> ReadUserVersion(sqlite3* db) {
  GEOLOC_ASSIGN_OR_RETURN(Statement pragma, Statement::Prepare(db, "PRAGMA user_version"));
  GEOLOC_ASSIGN_OR_RETURN(bool row, pragma.Step());
  if (!row) return absl::InternalError("PRAGMA user_version returned no row");
  return static_cast<int>(pragma.ColumnInt64(0));
}

absl::StatusOr<int> MigrateSchema(sqlite3* db, absl::Span<const Migration> migrations,
                                  int target_version) {
  GEOLOC_RETURN_IF_ERROR(CheckMigrationList(migrations, target_version));
  GEOLOC_ASSIGN_OR_RETURN(int found, ReadUserVersion(db));
  if (found > target_version) {
    return absl::FailedPreconditionError(absl::StrCat(
        "map schema version ", found, " is newer than this build supports (", target_version,
        "); upgrade geoloc to open this file"));
  }
  if (found < 0) {
    return absl::FailedPreconditionError(
        absl::StrCat("invalid schema version ", found, " (PRAGMA user_version)"));
  }
  for (const Migration& migration : migrations) {
    if (migration.version <= found) continue;
    GEOLOC_RETURN_IF_ERROR(ApplyMigration(db, migration));
  }
  return found;
}

absl::StatusOr<int> MigrateToLatest(sqlite3* db) {
  return MigrateSchema(db, EmbeddedMigrations(), kSchemaVersion);
}

absl::Status CheckSchemaCurrent(sqlite3* db) {
  GEOLOC_ASSIGN_OR_RETURN(int found, ReadUserVersion(db));
  if (found == kSchemaVersion) return absl::OkStatus();
  if (found > kSchemaVersion) {
    return absl::FailedPreconditionError(absl::StrCat(
        "map schema version ", found, " is newer than this build supports (", kSchemaVersion,
        "); upgrade geoloc to open this file"));
  }
  if (found == 0) {
    return absl::FailedPreconditionError(
        "not a geoloc map (no schema version); create one with geoloc-map init");
  }
  return absl::FailedPreconditionError(absl::StrCat(
      "map schema version ", found, " is older than ", kSchemaVersion,
      "; open it read-write once to migrate it"));
}

}  // namespace geoloc
