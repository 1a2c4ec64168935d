// Forward-only schema migrations keyed by PRAGMA user_version. The SQL lives in
// db/schema/NNNN_name.sql and is embedded into the binary at configure time (see
// db/CMakeLists.txt); migration N takes a file from user_version N-1 to N in one transaction.
#pragma once

#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include <sqlite3.h>

namespace geoloc {

struct Migration {
  int version = 0;         // user_version after this migration
  std::string_view name;   // source file name, e.g. "0001_initial.sql"
  std::string_view sql;    // script of one or more statements
};

// The migrations compiled into this build, ordered by version: 1, 2, ..., kSchemaVersion.
const std::vector<Migration>& EmbeddedMigrations();

// PRAGMA user_version of the open database; FAILED_PRECONDITION (sqlite's "file is not a
// database") when the file is not SQLite.
absl::StatusOr<int> ReadUserVersion(sqlite3* db);

// Applies, each in its own transaction, every migration of `migrations` whose version is above
// the file's user_version, then sets user_version to it. `migrations` must be ordered and
// contiguous 1..target_version (INTERNAL otherwise). FAILED_PRECONDITION when the file's
// user_version is newer than `target_version`, or when user_version is 0 but the file already
// holds tables (not a geoloc map). A failing migration leaves the file at the previous version.
// Returns the user_version found before migrating.
absl::StatusOr<int> MigrateSchema(sqlite3* db, absl::Span<const Migration> migrations,
                                  int target_version);

// MigrateSchema with EmbeddedMigrations() and kSchemaVersion.
absl::StatusOr<int> MigrateToLatest(sqlite3* db);

// Checks, without writing, that the file is at exactly kSchemaVersion (read-only opens):
// FAILED_PRECONDITION naming the found version otherwise.
absl::Status CheckSchemaCurrent(sqlite3* db);

}  // namespace geoloc
