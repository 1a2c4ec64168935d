// SQLite-only tests of the results log: the token digest and legacy plain-text tokens. The
// store contract itself (sessions, keyframes, poses, objects, listing, concurrent appends) is
// tested against every backend in db/results_log_test.cc.
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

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

}  // namespace
}  // namespace geoloc
