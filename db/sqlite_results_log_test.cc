// SQLite-only tests of the results log: the token digest, legacy plain-text tokens and the
// migration of a version-3 results file. The
// store contract itself (sessions, keyframes, poses, objects, listing, concurrent appends) is
// tested against every backend in db/results_log_test.cc.
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "db/migrations.h"
#include "db/sqlite_database.h"
#include "db/token_hash.h"
#include "gtest/gtest.h"
#include <sqlite3.h>
#include <unistd.h>

namespace geoloc {
namespace {

// Known-answer test of the digest (FIPS 180-2 appendix B.1) and the stored form.
TEST(TokenHash, Sha256KnownAnswer) {
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(StoredTokenHash("abc"), "sha256:" + Sha256Hex("abc"));
}

// A session written before tokens were hashed (plain text in the column) still resumes, and
// the first lookup re-stores its token hashed.
TEST(ResultsLogFile, LegacyPlainTokenIsRehashedOnFirstLookup) {
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("geoloc_legacy_token_" + std::to_string(::getpid()) + ".sqlite");
  std::filesystem::remove(path);
  DatabaseOptions create;
  create.create_if_missing = true;
  auto opened = SqliteDatabase::Open(path.string(), create);
  ASSERT_TRUE(opened.ok()) << opened.status();
  std::unique_ptr<SqliteDatabase> db = std::move(*opened);
  SessionRecord legacy;
  legacy.drone_id = "drone-legacy";
  legacy.resume_token = "token-legacy";
  auto created = db->CreateSession(legacy);
  ASSERT_TRUE(created.ok());
  {  // what an older build wrote: the token in plain text
    sqlite3* raw = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &raw), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(raw, "UPDATE sessions SET resume_token = 'token-legacy'", nullptr,
                           nullptr, nullptr),
              SQLITE_OK);
    sqlite3_close(raw);
  }
  ASSERT_EQ(db->GetSession(created->id)->resume_token, "token-legacy");
  auto found = db->FindSessionByResumeToken("token-legacy");
  ASSERT_TRUE(found.ok()) << found.status();
  EXPECT_EQ(found->id, created->id);
  EXPECT_EQ(found->resume_token, "token-legacy");
  EXPECT_EQ(db->GetSession(created->id)->resume_token, StoredTokenHash("token-legacy"));
  EXPECT_EQ(db->FindSessionByResumeToken("token-legacy")->id, created->id);
  db.reset();
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(path.string() + suffix);
}

// A results log written by the previous schema (version 3: no keyframe_fusion_inputs) keeps its
// sessions and keyframes when it is opened by this build (migrated to 4), and its keyframes take
// fusion inputs; deleting a keyframe deletes its inputs (foreign key, cascade).
TEST(ResultsLogFile, Version3FileMigratesAndItsKeyframesTakeFusionInputs) {
  const std::filesystem::path path = std::filesystem::temp_directory_path() /
                                     ("geoloc_v3_results_" + std::to_string(::getpid()) + ".sqlite");
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(path.string() + suffix);
  {
    sqlite3* raw = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &raw), SQLITE_OK);
    const std::vector<Migration>& all = EmbeddedMigrations();
    ASSERT_GE(all.size(), 4u);
    const std::vector<Migration> up_to_3(all.begin(), all.begin() + 3);
    auto migrated = MigrateSchema(raw, up_to_3, 3);
    ASSERT_TRUE(migrated.ok()) << migrated.status();
    ASSERT_EQ(sqlite3_exec(raw,
                           "INSERT INTO sessions (public_id, drone_id, resume_token, camera,"
                           " started_unix_s, ended_unix_s, last_seq) VALUES ('p', 'd', 't', x'00',"
                           " 1, 0, 1);"
                           "INSERT INTO keyframes (session_id, seq, timestamp_s, received_unix_s,"
                           " q_w, q_x, q_y, q_z, t_x, t_y, t_z, vo_segment, has_gnss,"
                           " gnss_latitude_deg, gnss_longitude_deg, gnss_height_m,"
                           " gnss_horizontal_sigma_m, gnss_vertical_sigma_m, image_bytes,"
                           " detection_count, map_point_count) VALUES (1, 1, 0.5, 2, 1, 0, 0, 0,"
                           " 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)",
                           nullptr, nullptr, nullptr),
              SQLITE_OK);
    sqlite3_close(raw);
  }
  auto opened = SqliteDatabase::Open(path.string(), DatabaseOptions{});
  ASSERT_TRUE(opened.ok()) << opened.status();
  std::unique_ptr<SqliteDatabase> db = std::move(*opened);
  EXPECT_EQ(*db->SchemaVersion(), 4);
  auto keyframes = db->ListKeyframes(1);
  ASSERT_TRUE(keyframes.ok()) << keyframes.status();
  ASSERT_EQ(keyframes->size(), 1u);
  EXPECT_EQ(keyframes->front().timestamp_s, 0.5);
  auto none = db->ListFusionInputs(1);
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_TRUE(none->empty());  // answered by the old build: replayed from the record alone
  FusionInputsRecord inputs;
  inputs.session_id = 1;
  inputs.seq = 1;
  inputs.has_height = true;
  inputs.height_up_m = 3.25;
  inputs.height_sigma_m = 0.5;
  ASSERT_TRUE(db->UpsertFusionInputs(inputs).ok());
  ASSERT_EQ(db->ListFusionInputs(1)->size(), 1u);
  EXPECT_EQ(db->ListFusionInputs(1)->front().height_up_m, 3.25);
  db.reset();
  {
    sqlite3* raw = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &raw), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(raw, "PRAGMA foreign_keys = ON; DELETE FROM keyframes", nullptr,
                           nullptr, nullptr),
              SQLITE_OK);
    sqlite3_stmt* count = nullptr;
    ASSERT_EQ(sqlite3_prepare_v2(raw, "SELECT count(*) FROM keyframe_fusion_inputs", -1, &count,
                                 nullptr),
              SQLITE_OK);
    ASSERT_EQ(sqlite3_step(count), SQLITE_ROW);
    EXPECT_EQ(sqlite3_column_int64(count, 0), 0);
    sqlite3_finalize(count);
    sqlite3_close(raw);
  }
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(path.string() + suffix);
}

}  // namespace
}  // namespace geoloc
