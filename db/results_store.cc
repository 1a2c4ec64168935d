// Results-log URLs and the split store (db/results_store.h).
#include "db/results_store.h"

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "db/postgres_results_log.h"

namespace geoloc {

absl::StatusOr<std::unique_ptr<ResultsLog>> OpenResultsLog(const std::string& url) {
  if (absl::StartsWith(url, "postgresql://") || absl::StartsWith(url, "postgres://")) {
    GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<PostgresResultsLog> log, PostgresResultsLog::Open(url));
    return std::unique_ptr<ResultsLog>(std::move(log));
  }
  if (absl::StartsWith(url, "sqlite://")) {
    const std::string path = url.substr(std::string("sqlite://").size());
    if (path.empty() || path[0] != '/') {
      return absl::InvalidArgumentError(absl::StrCat(
          "results store URL \"", url, "\": a sqlite URL names an absolute path, "
          "sqlite:///abs/path/results.sqlite"));
    }
    DatabaseOptions options;
    options.create_if_missing = true;
    GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<SqliteDatabase> db, SqliteDatabase::Open(path, options));
    return std::unique_ptr<ResultsLog>(std::make_unique<SqliteResultsLog>(std::move(db)));
  }
  return absl::InvalidArgumentError(absl::StrCat(
      "results store URL \"", url, "\" is neither sqlite:///path nor postgresql://..."));
}

absl::StatusOr<std::unique_ptr<Database>> OpenStore(const std::string& map_path,
                                                   const std::string& results_url,
                                                   const DatabaseOptions& options) {
  if (results_url.empty()) return OpenDatabase(map_path, options);
  // Nothing writes the map while it serves beside a separate results log: open it read-only,
  // so it may sit on a read-only volume / image layer (an older schema is then refused, not
  // migrated: run geoloc-map on it first).
  DatabaseOptions map_options = options;
  map_options.read_only = true;
  map_options.create_if_missing = false;
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<Database> map, OpenDatabase(map_path, map_options));
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<ResultsLog> results, OpenResultsLog(results_url));
  return std::unique_ptr<Database>(
      std::make_unique<SplitDatabase>(std::move(map), std::move(results)));
}

}  // namespace geoloc
