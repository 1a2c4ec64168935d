// Tests of opening SqliteDatabase files (create, reopen, WAL, read-only, refusing newer,
// foreign and non-SQLite files) and of map metadata.
#include "db/sqlite_database.h"

#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

#include "db/database.h"
#include "gtest/gtest.h"
#include <sqlite3.h>

namespace geoloc {
namespace {

namespace fs = std::filesystem;

class SqliteDatabaseTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("geoloc_db_" + std::string(
                ::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string PathOf(const std::string& name) const { return (dir_ / name).string(); }

  // Runs one SQL statement on a separate raw connection, returns the first column as text.
  static std::string RawQuery(const std::string& path, const std::string& sql) {
    sqlite3* db = nullptr;
    EXPECT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
    sqlite3_stmt* stmt = nullptr;
    EXPECT_EQ(sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt, nullptr), SQLITE_OK)
        << sqlite3_errmsg(db);
    std::string result;
    if (sqlite3_step(stmt) == SQLITE_ROW && sqlite3_column_text(stmt, 0) != nullptr) {
      result = reinterpret_cast<const char*>(sqlite3_column_text(stmt, 0));
    }
    sqlite3_finalize(stmt);
    sqlite3_close(db);
    return result;
  }

  static MapMeta TurinMeta() {
    MapMeta meta;
    meta.origin_latitude_deg = 45.0703;
    meta.origin_longitude_deg = 7.6869;
    meta.origin_height_m = 287.5;
    meta.crs = "EPSG:32632";
    return meta;
  }

  fs::path dir_;
};

TEST_F(SqliteDatabaseTest, MissingFileIsNotFoundUnlessCreating) {
  auto db = OpenDatabase(PathOf("absent.sqlite"));
  EXPECT_EQ(db.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(db.status().message().find("does not exist"), std::string::npos);
  EXPECT_FALSE(fs::exists(PathOf("absent.sqlite")));
  DatabaseOptions read_only;
  read_only.read_only = true;
  EXPECT_EQ(OpenDatabase(PathOf("absent.sqlite"), read_only).status().code(),
            absl::StatusCode::kNotFound);
}

TEST_F(SqliteDatabaseTest, CreatesMigratedFileInWalMode) {
  DatabaseOptions options;
  options.create_if_missing = true;
  auto db = SqliteDatabase::Open(PathOf("map.sqlite"), options);
  ASSERT_TRUE(db.ok()) << db.status();
  EXPECT_EQ(*(*db)->SchemaVersion(), kSchemaVersion);
  EXPECT_EQ(RawQuery(PathOf("map.sqlite"), "PRAGMA journal_mode"), "wal");
  EXPECT_EQ(RawQuery(PathOf("map.sqlite"), "PRAGMA user_version"),
            std::to_string(kSchemaVersion));
  EXPECT_TRUE((*db)->Checkpoint().ok());
}

TEST_F(SqliteDatabaseTest, InMemoryDatabaseWorks) {
  auto db = OpenDatabase(":memory:");
  ASSERT_TRUE(db.ok()) << db.status();
  EXPECT_TRUE((*db)->InitMap(TurinMeta()).ok());
  EXPECT_TRUE((*db)->GetMapMeta().ok());
  EXPECT_TRUE((*db)->Checkpoint().ok());
}

TEST_F(SqliteDatabaseTest, MapMetaRoundTripsAndSurvivesReopen) {
  DatabaseOptions options;
  options.create_if_missing = true;
  std::string path = PathOf("map.sqlite");
  MapMeta written;
  {
    auto db = OpenDatabase(path, options);
    ASSERT_TRUE(db.ok()) << db.status();
    absl::StatusOr<MapMeta> empty = (*db)->GetMapMeta();
    EXPECT_EQ(empty.status().code(), absl::StatusCode::kFailedPrecondition);
    EXPECT_EQ(empty.status().message(), "map not initialised: run geoloc-map init");
    ASSERT_TRUE((*db)->InitMap(TurinMeta()).ok());
    written = *(*db)->GetMapMeta();
    absl::Status again = (*db)->InitMap(TurinMeta());
    EXPECT_EQ(again.code(), absl::StatusCode::kAlreadyExists) << again;
    EXPECT_NE(again.message().find(written.map_id), std::string::npos);
  }
  EXPECT_EQ(written.map_id.size(), 32u);
  EXPECT_EQ(written.map_id.find_first_not_of("0123456789abcdef"), std::string::npos);
  EXPECT_EQ(written.created_utc.size(), 20u);  // 2024-05-01T12:00:00Z
  EXPECT_EQ(written.created_utc.back(), 'Z');
  EXPECT_EQ(written.schema_version, kSchemaVersion);

  // Reopening is a no-op for the schema and keeps the data.
  std::string schema_before = RawQuery(path, "SELECT group_concat(sql) FROM sqlite_master");
  auto reopened = OpenDatabase(path);
  ASSERT_TRUE(reopened.ok()) << reopened.status();
  MapMeta read = *(*reopened)->GetMapMeta();
  EXPECT_EQ(read.map_id, written.map_id);
  EXPECT_EQ(read.origin_latitude_deg, 45.0703);
  EXPECT_EQ(read.origin_longitude_deg, 7.6869);
  EXPECT_EQ(read.origin_height_m, 287.5);
  EXPECT_EQ(read.crs, "EPSG:32632");
  EXPECT_EQ(read.created_utc, written.created_utc);
  EXPECT_EQ(RawQuery(path, "SELECT group_concat(sql) FROM sqlite_master"), schema_before);
}

TEST_F(SqliteDatabaseTest, InitMapValidatesOrigin) {
  auto db = OpenDatabase(":memory:");
  ASSERT_TRUE(db.ok());
  MapMeta meta = TurinMeta();
  meta.origin_latitude_deg = 91;
  EXPECT_EQ((*db)->InitMap(meta).code(), absl::StatusCode::kInvalidArgument);
  meta = TurinMeta();
  meta.origin_longitude_deg = -180.5;
  EXPECT_EQ((*db)->InitMap(meta).code(), absl::StatusCode::kInvalidArgument);
  meta = TurinMeta();
  meta.origin_height_m = std::numeric_limits<double>::infinity();
  EXPECT_EQ((*db)->InitMap(meta).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ((*db)->GetMapMeta().status().code(), absl::StatusCode::kFailedPrecondition);
  meta = TurinMeta();
  meta.map_id = "fixed-id";
  meta.created_utc = "2020-01-02T03:04:05Z";
  ASSERT_TRUE((*db)->InitMap(meta).ok());
  EXPECT_EQ((*db)->GetMapMeta()->map_id, "fixed-id");
  EXPECT_EQ((*db)->GetMapMeta()->created_utc, "2020-01-02T03:04:05Z");
}

TEST_F(SqliteDatabaseTest, RefusesFileWithNewerSchema) {
  std::string path = PathOf("future.sqlite");
  RawQuery(path, "PRAGMA user_version = " + std::to_string(kSchemaVersion + 1));
  auto db = OpenDatabase(path);
  EXPECT_EQ(db.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(db.status().message().find("newer than this build supports"), std::string::npos)
      << db.status();
}

TEST_F(SqliteDatabaseTest, RefusesTextFileAndForeignDatabase) {
  std::string text = PathOf("notes.txt");
  std::ofstream(text) << "this is not a database, just some text that is long enough\n";
  auto db = OpenDatabase(text);
  EXPECT_EQ(db.status().code(), absl::StatusCode::kFailedPrecondition) << db.status();
  EXPECT_NE(db.status().message().find("file is not a database"), std::string::npos)
      << db.status();

  std::string foreign = PathOf("foreign.sqlite");
  RawQuery(foreign, "CREATE TABLE photos (id INTEGER PRIMARY KEY)");
  auto other = OpenDatabase(foreign);
  EXPECT_EQ(other.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(other.status().message().find("not a geoloc map"), std::string::npos);
  EXPECT_EQ(RawQuery(foreign, "SELECT count(*) FROM sqlite_master"), "1");  // untouched

  EXPECT_EQ(OpenDatabase(dir_.string()).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(SqliteDatabaseTest, ReadOnlyOpenReadsButRefusesWrites) {
  std::string path = PathOf("map.sqlite");
  {
    DatabaseOptions options;
    options.create_if_missing = true;
    auto db = OpenDatabase(path, options);
    ASSERT_TRUE(db.ok());
    ASSERT_TRUE((*db)->InitMap(TurinMeta()).ok());
  }
  DatabaseOptions read_only;
  read_only.read_only = true;
  auto db = OpenDatabase(path, read_only);
  ASSERT_TRUE(db.ok()) << db.status();
  EXPECT_TRUE((*db)->GetMapMeta().ok());
  SessionRecord session;
  session.drone_id = "d1";
  auto created = (*db)->CreateSession(session);
  EXPECT_EQ(created.status().code(), absl::StatusCode::kFailedPrecondition) << created.status();
  EXPECT_TRUE((*db)->Checkpoint().ok());

  // A read-only open does not migrate: an empty SQLite file is refused, not changed.
  std::string empty = PathOf("empty.sqlite");
  std::ofstream(empty).close();
  EXPECT_EQ(OpenDatabase(empty, read_only).status().code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(fs::file_size(empty), 0u);
}

TEST_F(SqliteDatabaseTest, CheckpointEmptiesWal) {
  std::string path = PathOf("map.sqlite");
  DatabaseOptions options;
  options.create_if_missing = true;
  auto db = OpenDatabase(path, options);
  ASSERT_TRUE(db.ok());
  ASSERT_TRUE((*db)->InitMap(TurinMeta()).ok());
  ASSERT_TRUE(fs::exists(path + "-wal"));
  EXPECT_GT(fs::file_size(path + "-wal"), 0u);
  ASSERT_TRUE((*db)->Checkpoint().ok());
  EXPECT_EQ(fs::file_size(path + "-wal"), 0u);
}

TEST(RandomHexTest, LengthAndAlphabet) {
  auto a = RandomHex(8), b = RandomHex(8);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->size(), 16u);
  EXPECT_EQ(a->find_first_not_of("0123456789abcdef"), std::string::npos);
  EXPECT_NE(*a, *b);
}

}  // namespace
}  // namespace geoloc
