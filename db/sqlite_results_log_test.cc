// SQLite-only tests of the results log: the token digest, legacy plain-text tokens, the
// in-memory store's listing, and concurrent appends from several threads to a WAL file. The
// store contract itself (sessions, keyframes, poses, objects) is tested against every backend
// in db/results_log_test.cc.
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

class ResultsLogTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto db = SqliteDatabase::Open(":memory:", {});
    ASSERT_TRUE(db.ok()) << db.status();
    db_ = std::move(*db);
  }
  static SessionRecord Session(const std::string& name) {
    SessionRecord session;
    session.public_id = "pub-" + name;
    session.drone_id = "drone-" + name;
    session.resume_token = "token-" + name;
    session.camera = std::string("\x08\x80\x0f\x10\xb8\x08\0\x01", 8);
    session.started_unix_s = 1714560000.25;
    return session;
  }
  static KeyframeRecord Keyframe(int64_t session_id, uint64_t seq) {
    KeyframeRecord k;
    k.session_id = session_id;
    k.seq = seq;
    k.timestamp_s = 12.5 + seq;
    return k;
  }
  std::unique_ptr<SqliteDatabase> db_;
};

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

TEST_F(ResultsLogTest, ListSessionsAndCounts) {
  int64_t a = db_->CreateSession(Session("a"))->id;
  int64_t b = db_->CreateSession(Session("b"))->id;
  for (uint64_t seq = 1; seq <= 3; ++seq) ASSERT_TRUE(db_->AppendKeyframe(Keyframe(b, seq)).ok());
  PoseRecord pose;
  pose.session_id = b;
  pose.seq = 3;
  ASSERT_TRUE(db_->UpsertPose(pose).ok());
  auto sessions = db_->ListSessions();
  ASSERT_TRUE(sessions.ok()) << sessions.status();
  ASSERT_EQ(sessions->size(), 2u);
  EXPECT_EQ((*sessions)[0].session.id, a);
  EXPECT_EQ((*sessions)[0].keyframes, 0u);
  EXPECT_EQ((*sessions)[1].session.public_id, "pub-b");
  EXPECT_EQ((*sessions)[1].session.last_seq, 3u);
  EXPECT_EQ((*sessions)[1].keyframes, 3u);
  EXPECT_EQ((*sessions)[1].poses, 1u);
  EXPECT_EQ((*sessions)[1].objects, 0u);
  ResultsCounts counts = *db_->CountResults();
  EXPECT_EQ(counts.sessions, 2u);
  EXPECT_EQ(counts.keyframes, 3u);
  EXPECT_EQ(counts.poses, 1u);
  EXPECT_EQ(counts.objects, 0u);
}

TEST(ResultsLogThreadsTest, ConcurrentAppendsAreAllPersisted) {
  namespace fs = std::filesystem;
  fs::path dir = fs::path(::testing::TempDir()) / "geoloc_db_threads";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::string path = (dir / "map.sqlite").string();
  constexpr int kThreads = 4;
  constexpr uint64_t kKeyframes = 60;
  std::vector<int64_t> sessions;
  {
    DatabaseOptions options;
    options.create_if_missing = true;
    auto db = OpenDatabase(path, options);
    ASSERT_TRUE(db.ok()) << db.status();
    Database& store = **db;
    for (int t = 0; t < kThreads; ++t) {
      SessionRecord session;
      session.drone_id = "drone" + std::to_string(t);
      sessions.push_back(store.CreateSession(session)->id);
    }
    std::vector<std::thread> threads;
    std::vector<int> failures(kThreads, 0);
    for (int t = 0; t < kThreads; ++t) {
      threads.emplace_back([&, t] {
        for (uint64_t seq = 1; seq <= kKeyframes; ++seq) {
          KeyframeRecord k;
          k.session_id = sessions[t];
          k.seq = seq;
          k.jpeg = std::string(100 + seq, static_cast<char>(t));
          if (!store.AppendKeyframe(k).ok()) ++failures[t];
          PoseRecord pose;
          pose.session_id = sessions[t];
          pose.seq = seq;
          if (!store.UpsertPose(pose).ok()) ++failures[t];
          if (!store.GetSession(sessions[t]).ok()) ++failures[t];
        }
      });
    }
    for (std::thread& thread : threads) thread.join();
    for (int t = 0; t < kThreads; ++t) EXPECT_EQ(failures[t], 0) << "thread " << t;
  }
  auto reopened = SqliteDatabase::Open(path, {});
  ASSERT_TRUE(reopened.ok()) << reopened.status();
  for (int t = 0; t < kThreads; ++t) {
    EXPECT_EQ((*reopened)->GetSession(sessions[t])->last_seq, kKeyframes);
    auto keyframes = (*reopened)->ListKeyframes(sessions[t]);
    ASSERT_TRUE(keyframes.ok());
    ASSERT_EQ(keyframes->size(), kKeyframes);
    for (uint64_t i = 0; i < kKeyframes; ++i) {
      EXPECT_EQ((*keyframes)[i].seq, i + 1);
      EXPECT_EQ((*keyframes)[i].jpeg, std::string(101 + i, static_cast<char>(t)));
    }
    EXPECT_EQ((*reopened)->ListPoses(sessions[t])->size(), kKeyframes);
  }
  EXPECT_EQ((*reopened)->CountResults()->keyframes, kThreads * kKeyframes);
  reopened->reset();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace geoloc
