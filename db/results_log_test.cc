// The results-log store tests, run against every backend (issue 14): SQLite (a results file
// opened through its sqlite:/// URL) and PostgreSQL (a real server started on loopback by
// db/postgres_test_util.h; the PostgreSQL cases skip, visibly, when its binaries are absent).
// Then what only the shared store has: schema versioning, the cluster-wide writer claim, the
// split store's routing and the URL errors.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <unistd.h>
#include <vector>

#include <sstream>

#include "db/map_cli.h"
#include "db/postgres_connection.h"
#include "db/postgres_results_log.h"
#include "db/postgres_test_util.h"
#include "db/results_store.h"
#include "db/token_hash.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

namespace fs = std::filesystem;

// One PostgreSQL server for the whole binary, started on first use.
testing::PostgresTestServer* SharedServer(absl::Status* why) {
  static absl::Status* status = new absl::Status();
  static testing::PostgresTestServer* server = [] {
    auto started = testing::PostgresTestServer::Start();
    if (!started.ok()) {
      *status = started.status();
      return static_cast<testing::PostgresTestServer*>(nullptr);
    }
    return started->release();
  }();
  *why = *status;
  return server;
}

// Stops the shared server at exit (a static's destructor would run after gtest's output).
class StopServerAtEnd : public ::testing::Environment {
 public:
  void TearDown() override {
    absl::Status ignored;
    delete SharedServer(&ignored);
  }
};
const ::testing::Environment* const kStopServer =
    ::testing::AddGlobalTestEnvironment(new StopServerAtEnd);

// Skips when the binaries are missing; fails on any other start-up error.
#define GEOLOC_NEED_POSTGRES(server)                                                   \
  absl::Status pg_status;                                                              \
  testing::PostgresTestServer* server = SharedServer(&pg_status);                      \
  if (server == nullptr) {                                                             \
    if (absl::IsNotFound(pg_status)) GTEST_SKIP() << pg_status.message();              \
    FAIL() << "PostgreSQL test server: " << pg_status;                                 \
  }

std::string TempSqlitePath(const std::string& tag) {
  static int n = 0;
  fs::path dir = fs::path(::testing::TempDir()) /
                 ("geoloc_results_" + std::to_string(::getpid()) + "_" + std::to_string(++n));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return (dir / (tag + ".sqlite")).string();
}

class ResultsLogStoreTest : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    std::string url;
    if (GetParam() == "postgres") {
      GEOLOC_NEED_POSTGRES(server);
      auto fresh = server->FreshDatabaseUrl();
      ASSERT_TRUE(fresh.ok()) << fresh.status();
      url = *fresh;
    } else {
      url = "sqlite://" + TempSqlitePath("results");
    }
    auto log = OpenResultsLog(url);
    ASSERT_TRUE(log.ok()) << log.status();
    db_ = std::move(*log);
    url_ = url;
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
  std::unique_ptr<ResultsLog> db_;
  std::string url_;
};

TEST_P(ResultsLogStoreTest, SessionRoundTripAndLookup) {
  auto created = db_->CreateSession(Session("a"));
  ASSERT_TRUE(created.ok()) << created.status();
  EXPECT_GT(created->id, 0);
  EXPECT_EQ(created->last_seq, 0u);
  auto read = db_->GetSession(created->id);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->public_id, "pub-a");
  EXPECT_EQ(read->drone_id, "drone-a");
  // Stored hashed: the store never holds the token itself (SHA-256 of "token-a").
  EXPECT_EQ(read->resume_token, StoredTokenHash("token-a"));
  EXPECT_EQ(read->resume_token.size(), 7u + 64u);
  EXPECT_EQ(read->camera, Session("a").camera);
  EXPECT_EQ(read->started_unix_s, 1714560000.25);
  EXPECT_EQ(read->ended_unix_s, 0);

  auto found = db_->FindSessionByResumeToken("token-a");
  ASSERT_TRUE(found.ok()) << found.status();
  EXPECT_EQ(found->id, created->id);
  EXPECT_EQ(db_->FindSessionByResumeToken("token-b").status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(db_->FindSessionByResumeToken("").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(db_->GetSession(created->id + 1).status().code(), absl::StatusCode::kNotFound);

  ASSERT_TRUE(db_->EndSession(created->id, 1714560100.5).ok());
  EXPECT_EQ(db_->GetSession(created->id)->ended_unix_s, 1714560100.5);
  EXPECT_EQ(db_->EndSession(created->id + 1, 1).code(), absl::StatusCode::kNotFound);

  EXPECT_EQ(db_->CreateSession(Session("a")).status().code(), absl::StatusCode::kAlreadyExists);
}

TEST_P(ResultsLogStoreTest, CreateSessionGeneratesMissingIds) {
  SessionRecord bare;
  bare.drone_id = "d";
  bare.last_seq = 99;  // ignored
  auto a = db_->CreateSession(bare);
  auto b = db_->CreateSession(bare);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->public_id.size(), 32u);
  EXPECT_EQ(a->resume_token.size(), 32u);
  EXPECT_NE(a->public_id, b->public_id);
  EXPECT_NE(a->resume_token, b->resume_token);
  EXPECT_EQ(a->last_seq, 0u);
  EXPECT_EQ(db_->FindSessionByResumeToken(b->resume_token)->id, b->id);
}

TEST_P(ResultsLogStoreTest, KeyframeRoundTripDuplicatesAndLastSeq) {
  int64_t session = db_->CreateSession(Session("k"))->id;
  KeyframeRecord full = Keyframe(session, 1);
  full.received_unix_s = 1714560001.125;
  const double q[4] = {0.9, 0.1, -0.2, 0.3}, t[3] = {1.5, -2.25, 3.125};
  std::copy(q, q + 4, full.vo_from_cam_q);
  std::copy(t, t + 3, full.vo_from_cam_t);
  full.vo_segment = 4;
  full.has_gnss = true;
  full.gnss_latitude_deg = 45.123456789;
  full.gnss_longitude_deg = 7.987654321;
  full.gnss_height_m = 301.5;
  full.gnss_horizontal_sigma_m = 2.5;
  full.gnss_vertical_sigma_m = 4.75;
  full.image_bytes = 123456;
  full.detection_count = 3;
  full.map_point_count = 250;
  full.jpeg = std::string("\xff\xd8\0\x01\xff\xd9", 6);
  ASSERT_TRUE(db_->AppendKeyframe(full).ok());
  EXPECT_EQ(db_->GetSession(session)->last_seq, 1u);
  ASSERT_TRUE(db_->AppendKeyframe(Keyframe(session, 2)).ok());
  ASSERT_TRUE(db_->AppendKeyframe(Keyframe(session, 3)).ok());
  EXPECT_EQ(db_->GetSession(session)->last_seq, 3u);

  absl::Status duplicate = db_->AppendKeyframe(Keyframe(session, 2));
  EXPECT_EQ(duplicate.code(), absl::StatusCode::kAlreadyExists) << duplicate;
  EXPECT_EQ(db_->GetSession(session)->last_seq, 3u);
  ASSERT_TRUE(db_->AppendKeyframe(Keyframe(session, 7)).ok());
  ASSERT_TRUE(db_->AppendKeyframe(Keyframe(session, 5)).ok());  // late arrival
  EXPECT_EQ(db_->GetSession(session)->last_seq, 7u);

  EXPECT_EQ(db_->AppendKeyframe(Keyframe(session, 0)).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(db_->AppendKeyframe(Keyframe(session, ~0ull)).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(db_->AppendKeyframe(Keyframe(session + 1, 1)).code(), absl::StatusCode::kNotFound);

  auto keyframes = db_->ListKeyframes(session);
  ASSERT_TRUE(keyframes.ok()) << keyframes.status();
  ASSERT_EQ(keyframes->size(), 5u);
  std::vector<uint64_t> seqs;
  for (const KeyframeRecord& k : *keyframes) seqs.push_back(k.seq);
  EXPECT_EQ(seqs, (std::vector<uint64_t>{1, 2, 3, 5, 7}));
  const KeyframeRecord& r = (*keyframes)[0];
  EXPECT_EQ(r.session_id, session);
  EXPECT_EQ(r.timestamp_s, full.timestamp_s);
  EXPECT_EQ(r.received_unix_s, full.received_unix_s);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(r.vo_from_cam_q[i], q[i]);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(r.vo_from_cam_t[i], t[i]);
  EXPECT_EQ(r.vo_segment, 4u);
  EXPECT_TRUE(r.has_gnss);
  EXPECT_EQ(r.gnss_latitude_deg, full.gnss_latitude_deg);
  EXPECT_EQ(r.gnss_longitude_deg, full.gnss_longitude_deg);
  EXPECT_EQ(r.gnss_height_m, full.gnss_height_m);
  EXPECT_EQ(r.gnss_horizontal_sigma_m, 2.5);
  EXPECT_EQ(r.gnss_vertical_sigma_m, 4.75);
  EXPECT_EQ(r.image_bytes, 123456u);
  EXPECT_EQ(r.detection_count, 3u);
  EXPECT_EQ(r.map_point_count, 250u);
  EXPECT_EQ(r.jpeg, full.jpeg);
  EXPECT_FALSE((*keyframes)[1].has_gnss);
  EXPECT_TRUE((*keyframes)[1].jpeg.empty());
}

TEST_P(ResultsLogStoreTest, PoseUpsertRoundTrip) {
  int64_t session = db_->CreateSession(Session("p"))->id;
  PoseRecord pose;
  pose.session_id = session;
  pose.seq = 4;
  pose.status = 2;
  pose.latitude_deg = 45.1;
  pose.longitude_deg = 7.2;
  pose.height_m = 350.75;
  const double q[4] = {0.5, 0.5, 0.5, 0.5};
  std::copy(q, q + 4, pose.enu_from_cam_q);
  for (int i = 0; i < 9; ++i) pose.covariance_enu[i] = 0.1 * (i + 1);
  pose.heading_sigma_deg = 1.5;
  pose.metric_scale = 0.987;
  pose.fix_source = 3;
  pose.fix_count = 12;
  pose.reason = "ok";
  ASSERT_TRUE(db_->UpsertPose(pose).ok());
  pose.reason = "refined";
  pose.fix_count = 13;
  ASSERT_TRUE(db_->UpsertPose(pose).ok());
  pose.seq = 2;
  ASSERT_TRUE(db_->UpsertPose(pose).ok());
  auto poses = db_->ListPoses(session);
  ASSERT_TRUE(poses.ok()) << poses.status();
  ASSERT_EQ(poses->size(), 2u);
  EXPECT_EQ((*poses)[0].seq, 2u);
  const PoseRecord& r = (*poses)[1];
  EXPECT_EQ(r.seq, 4u);
  EXPECT_EQ(r.session_id, session);
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(r.latitude_deg, 45.1);
  EXPECT_EQ(r.longitude_deg, 7.2);
  EXPECT_EQ(r.height_m, 350.75);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(r.enu_from_cam_q[i], q[i]);
  for (int i = 0; i < 9; ++i) EXPECT_EQ(r.covariance_enu[i], 0.1 * (i + 1)) << i;
  EXPECT_EQ(r.heading_sigma_deg, 1.5);
  EXPECT_EQ(r.metric_scale, 0.987);
  EXPECT_EQ(r.fix_source, 3);
  EXPECT_EQ(r.fix_count, 13u);
  EXPECT_EQ(r.reason, "refined");
  pose.session_id = session + 1;
  EXPECT_EQ(db_->UpsertPose(pose).code(), absl::StatusCode::kNotFound);
}

TEST_P(ResultsLogStoreTest, ObjectUpsertRoundTrip) {
  int64_t session = db_->CreateSession(Session("o"))->id;
  ObjectRecord object;
  object.session_id = session;
  object.track_id = 42;
  object.class_name = "car";
  object.latitude_deg = 45.05;
  object.longitude_deg = 7.66;
  object.height_m = 240.5;
  object.sigma_m = 3.25;
  object.observation_count = 1;
  ASSERT_TRUE(db_->UpsertObject(object).ok());
  object.observation_count = 5;
  object.sigma_m = 1.5;
  ASSERT_TRUE(db_->UpsertObject(object).ok());
  auto objects = db_->ListObjects(session);
  ASSERT_TRUE(objects.ok()) << objects.status();
  ASSERT_EQ(objects->size(), 1u);
  const ObjectRecord& r = (*objects)[0];
  EXPECT_EQ(r.session_id, session);
  EXPECT_EQ(r.track_id, 42u);
  EXPECT_EQ(r.class_name, "car");
  EXPECT_EQ(r.latitude_deg, 45.05);
  EXPECT_EQ(r.longitude_deg, 7.66);
  EXPECT_EQ(r.height_m, 240.5);
  EXPECT_EQ(r.sigma_m, 1.5);
  EXPECT_EQ(r.observation_count, 5u);
  object.session_id = session + 1;
  EXPECT_EQ(db_->UpsertObject(object).code(), absl::StatusCode::kNotFound);
}

TEST_P(ResultsLogStoreTest, ListSessionsAndCounts) {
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

// Four threads append and upsert to their own sessions at once; every row lands, last_seq
// ends at the maximum, and a fresh open of the same URL reads it all back.
TEST_P(ResultsLogStoreTest, ConcurrentAppendsAreAllPersisted) {
  constexpr int kThreads = 4;
  constexpr uint64_t kKeyframes = 40;
  std::vector<int64_t> sessions;
  for (int t = 0; t < kThreads; ++t) {
    SessionRecord session;
    session.drone_id = "drone" + std::to_string(t);
    sessions.push_back(db_->CreateSession(session)->id);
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
        if (!db_->AppendKeyframe(k).ok()) ++failures[t];
        PoseRecord pose;
        pose.session_id = sessions[t];
        pose.seq = seq;
        if (!db_->UpsertPose(pose).ok()) ++failures[t];
        if (!db_->GetSession(sessions[t]).ok()) ++failures[t];
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  for (int t = 0; t < kThreads; ++t) EXPECT_EQ(failures[t], 0) << "thread " << t;
  db_.reset();
  auto reopened = OpenResultsLog(url_);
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
}

// Doubles survive the round trip bit for bit, including values text formats get wrong (not
// -0.0: SQLite stores an integral REAL as an integer, which drops the sign of zero).
TEST_P(ResultsLogStoreTest, DoublesRoundTripExactly) {
  int64_t session = db_->CreateSession(Session("d"))->id;
  const double values[] = {0.1, 1.0 / 3.0, -2.2250738585072014e-308, 1.7976931348623157e308,
                           4.9406564584124654e-324, 45.000000000000007, -1e-300};
  uint64_t seq = 0;
  for (double v : values) {
    KeyframeRecord k = Keyframe(session, ++seq);
    k.timestamp_s = v;
    k.gnss_latitude_deg = v;
    ASSERT_TRUE(db_->AppendKeyframe(k).ok());
  }
  auto keyframes = db_->ListKeyframes(session);
  ASSERT_TRUE(keyframes.ok());
  ASSERT_EQ(keyframes->size(), std::size(values));
  for (size_t i = 0; i < std::size(values); ++i) {
    EXPECT_EQ((*keyframes)[i].timestamp_s, values[i]) << i;
    EXPECT_EQ(std::signbit((*keyframes)[i].gnss_latitude_deg), std::signbit(values[i])) << i;
  }
}

// A record with every part set, from awkward doubles (so the stored text must round-trip them).
FusionInputsRecord FullFusionInputs(int64_t session_id, uint64_t seq) {
  FusionInputsRecord f;
  f.session_id = session_id;
  f.seq = seq;
  f.has_gnss = true;
  f.gnss_position_enu[0] = 0.1;
  f.gnss_position_enu[1] = -1.0 / 3.0;
  f.gnss_position_enu[2] = 1e-300;
  f.gnss_horizontal_sigma_m = 2.0000000000000004;
  f.gnss_vertical_sigma_m = 3;
  f.has_attitude = true;
  const double q[4] = {0.96592582628906831, 0.0, -0.25881904510252074, 4.9406564584124654e-324};
  std::copy(q, q + 4, f.attitude_enu_from_cam_q);
  f.attitude_tilt_sigma_rad = 0.017453292519943295;
  f.attitude_yaw_sigma_rad = 0;
  f.has_height = true;
  f.height_up_m = 12.345678901234567;
  f.height_sigma_m = 0.3;
  FusionFixRecord marker;
  marker.source = 4;
  const double p[3] = {100.25, -7.0 / 9.0, 1.7976931348623157e308};
  std::copy(p, p + 3, marker.position_enu);
  for (int i = 0; i < 9; ++i) marker.covariance_enu[i] = (i % 4 == 0 ? 0.04 : 1e-5 * (i + 1) / 7.0);
  marker.has_rotation = true;
  std::copy(q, q + 4, marker.enu_from_cam_q);
  marker.rotation_sigma_rad = 0.0031415926535897933;
  FusionFixRecord ortho;  // position only
  ortho.source = 1;
  ortho.position_enu[0] = -5.5;
  for (int i = 0; i < 9; ++i) ortho.covariance_enu[i] = (i % 4 == 0 ? 1.0 / 3.0 : 0);
  ortho.rotation_sigma_rad = 0.02;
  f.fixes = {marker, ortho};
  f.has_answer_position = true;
  f.answer_latitude_deg = 47.376900000000006;
  f.answer_longitude_deg = -8.5417;
  f.answer_height_m = 450.12345678901234;
  return f;
}

void ExpectSameFusionInputs(const FusionInputsRecord& a, const FusionInputsRecord& b) {
  EXPECT_EQ(a.session_id, b.session_id);
  EXPECT_EQ(a.seq, b.seq);
  EXPECT_EQ(a.has_gnss, b.has_gnss);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(a.gnss_position_enu[i], b.gnss_position_enu[i]) << i;
  EXPECT_EQ(a.gnss_horizontal_sigma_m, b.gnss_horizontal_sigma_m);
  EXPECT_EQ(a.gnss_vertical_sigma_m, b.gnss_vertical_sigma_m);
  EXPECT_EQ(a.has_attitude, b.has_attitude);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(a.attitude_enu_from_cam_q[i], b.attitude_enu_from_cam_q[i]);
  EXPECT_EQ(a.attitude_tilt_sigma_rad, b.attitude_tilt_sigma_rad);
  EXPECT_EQ(a.attitude_yaw_sigma_rad, b.attitude_yaw_sigma_rad);
  EXPECT_EQ(a.has_height, b.has_height);
  EXPECT_EQ(a.height_up_m, b.height_up_m);
  EXPECT_EQ(a.height_sigma_m, b.height_sigma_m);
  ASSERT_EQ(a.fixes.size(), b.fixes.size());
  for (size_t k = 0; k < a.fixes.size(); ++k) {
    const FusionFixRecord &x = a.fixes[k], &y = b.fixes[k];
    EXPECT_EQ(x.source, y.source) << k;
    for (int i = 0; i < 3; ++i) EXPECT_EQ(x.position_enu[i], y.position_enu[i]) << k;
    for (int i = 0; i < 9; ++i) EXPECT_EQ(x.covariance_enu[i], y.covariance_enu[i]) << k;
    EXPECT_EQ(x.has_rotation, y.has_rotation) << k;
    for (int i = 0; i < 4; ++i) EXPECT_EQ(x.enu_from_cam_q[i], y.enu_from_cam_q[i]) << k;
    EXPECT_EQ(x.rotation_sigma_rad, y.rotation_sigma_rad) << k;
  }
  EXPECT_EQ(a.has_answer_position, b.has_answer_position);
  EXPECT_EQ(a.answer_latitude_deg, b.answer_latitude_deg);
  EXPECT_EQ(a.answer_longitude_deg, b.answer_longitude_deg);
  EXPECT_EQ(a.answer_height_m, b.answer_height_m);
}

TEST_P(ResultsLogStoreTest, FusionInputsRoundTripExactlyInSeqOrder) {
  const int64_t session = db_->CreateSession(Session("f"))->id;
  const int64_t other = db_->CreateSession(Session("g"))->id;
  for (uint64_t seq = 1; seq <= 4; ++seq) ASSERT_TRUE(db_->AppendKeyframe(Keyframe(session, seq)).ok());
  ASSERT_TRUE(db_->AppendKeyframe(Keyframe(other, 1)).ok());
  // Written out of order; keyframe 2 has none (persisted, never answered), keyframe 1 only the
  // bare minimum (a degraded answer: no observation, no fix).
  const FusionInputsRecord full = FullFusionInputs(session, 3);
  ASSERT_TRUE(db_->UpsertFusionInputs(full).ok());
  FusionInputsRecord bare;
  bare.session_id = session;
  bare.seq = 1;
  ASSERT_TRUE(db_->UpsertFusionInputs(bare).ok());
  FusionInputsRecord first_try = FullFusionInputs(session, 4);
  first_try.fixes.clear();
  ASSERT_TRUE(db_->UpsertFusionInputs(first_try).ok());
  const FusionInputsRecord replaced = FullFusionInputs(session, 4);  // answered again: replaced
  ASSERT_TRUE(db_->UpsertFusionInputs(replaced).ok());

  auto listed = db_->ListFusionInputs(session);
  ASSERT_TRUE(listed.ok()) << listed.status();
  ASSERT_EQ(listed->size(), 3u);
  ExpectSameFusionInputs((*listed)[0], bare);
  ExpectSameFusionInputs((*listed)[1], full);
  ExpectSameFusionInputs((*listed)[2], replaced);
  EXPECT_EQ((*listed)[2].fixes.size(), 2u);
  auto none = db_->ListFusionInputs(other);
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_TRUE(none->empty());
}

TEST_P(ResultsLogStoreTest, FusionInputsNeedAPersistedKeyframeAndFiniteValues) {
  const int64_t session = db_->CreateSession(Session("h"))->id;
  ASSERT_TRUE(db_->AppendKeyframe(Keyframe(session, 1)).ok());
  FusionInputsRecord f = FullFusionInputs(session, 2);  // keyframe 2 is not persisted
  absl::Status s = db_->UpsertFusionInputs(f);
  EXPECT_EQ(s.code(), absl::StatusCode::kNotFound) << s;
  EXPECT_NE(s.message().find("not persisted"), std::string::npos) << s;
  f = FullFusionInputs(session + 100, 1);  // no such session
  EXPECT_EQ(db_->UpsertFusionInputs(f).code(), absl::StatusCode::kNotFound);
  f = FullFusionInputs(session, 0);
  EXPECT_EQ(db_->UpsertFusionInputs(f).code(), absl::StatusCode::kInvalidArgument);
  f = FullFusionInputs(session, 1);
  f.fixes[1].covariance_enu[4] = std::nan("");
  s = db_->UpsertFusionInputs(f);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_NE(s.message().find("fix covariance"), std::string::npos) << s;
  f = FullFusionInputs(session, 1);
  f.height_up_m = INFINITY;
  EXPECT_EQ(db_->UpsertFusionInputs(f).code(), absl::StatusCode::kInvalidArgument);
  f = FullFusionInputs(session, 1);
  f.answer_latitude_deg = 91;
  EXPECT_EQ(db_->UpsertFusionInputs(f).code(), absl::StatusCode::kInvalidArgument);
  // Nothing of the refused writes was stored.
  auto listed = db_->ListFusionInputs(session);
  ASSERT_TRUE(listed.ok()) << listed.status();
  EXPECT_TRUE(listed->empty());
}

TEST_P(ResultsLogStoreTest, FusionInputsAndPoseAreLoggedTogetherOrNotAtAll) {
  const int64_t session = db_->CreateSession(Session("i"))->id;
  ASSERT_TRUE(db_->AppendKeyframe(Keyframe(session, 1)).ok());
  PoseRecord pose;
  pose.session_id = session;
  pose.seq = 1;
  pose.status = 3;
  pose.latitude_deg = 47.1;
  pose.fix_count = 2;
  pose.reason = "fused";
  const FusionInputsRecord inputs = FullFusionInputs(session, 1);
  ASSERT_TRUE(db_->UpsertFusionInputsAndPose(inputs, pose).ok());
  auto poses = db_->ListPoses(session);
  ASSERT_TRUE(poses.ok()) << poses.status();
  ASSERT_EQ(poses->size(), 1u);
  EXPECT_EQ(poses->front().latitude_deg, 47.1);
  EXPECT_EQ(poses->front().fix_count, 2u);
  auto listed = db_->ListFusionInputs(session);
  ASSERT_TRUE(listed.ok()) << listed.status();
  ASSERT_EQ(listed->size(), 1u);
  ExpectSameFusionInputs(listed->front(), inputs);

  // Keyframe 2 is not persisted: neither row is written (the pose alone would have been).
  PoseRecord pose2 = pose;
  pose2.seq = 2;
  const absl::Status refused = db_->UpsertFusionInputsAndPose(FullFusionInputs(session, 2), pose2);
  EXPECT_EQ(refused.code(), absl::StatusCode::kNotFound) << refused;
  // Bad inputs: nothing written either.
  FusionInputsRecord bad = FullFusionInputs(session, 1);
  bad.gnss_position_enu[1] = std::nan("");
  PoseRecord moved = pose;
  moved.latitude_deg = 48;
  EXPECT_EQ(db_->UpsertFusionInputsAndPose(bad, moved).code(), absl::StatusCode::kInvalidArgument);
  poses = db_->ListPoses(session);
  ASSERT_TRUE(poses.ok()) << poses.status();
  ASSERT_EQ(poses->size(), 1u);
  EXPECT_EQ(poses->front().latitude_deg, 47.1);
  EXPECT_EQ(db_->ListFusionInputs(session)->size(), 1u);
}

INSTANTIATE_TEST_SUITE_P(Backends, ResultsLogStoreTest, ::testing::Values("sqlite", "postgres"),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           return info.param;
                         });

// --- PostgreSQL only ---------------------------------------------------------------------

TEST(PostgresResultsLog, MigratesOnceAndRefusesANewerSchema) {
  GEOLOC_NEED_POSTGRES(server);
  auto url = server->FreshDatabaseUrl();
  ASSERT_TRUE(url.ok()) << url.status();
  {
    // Two stores opening a fresh database at once (two replicas starting): one migrates.
    std::unique_ptr<PostgresResultsLog> a, b;
    std::thread other([&] { a = std::move(PostgresResultsLog::Open(*url)).value(); });
    b = std::move(PostgresResultsLog::Open(*url)).value();
    other.join();
    ASSERT_TRUE(a && b);
    EXPECT_EQ(*a->SchemaVersion(), kPostgresResultsSchemaVersion);
    EXPECT_TRUE(a->CreateSession(SessionRecord{}).ok());
  }
  auto admin = PgConnection::Connect(*url);
  ASSERT_TRUE(admin.ok()) << admin.status();
  auto rows = (*admin)->Exec("SELECT count(*) FROM geoloc_schema_version");
  ASSERT_TRUE(rows.ok());
  EXPECT_EQ(rows->Int64(0, 0), kPostgresResultsSchemaVersion);
  ASSERT_TRUE((*admin)->Exec("INSERT INTO geoloc_schema_version (version, name) VALUES (99, 'x')").ok());
  auto newer = PostgresResultsLog::Open(*url);
  EXPECT_EQ(newer.status().code(), absl::StatusCode::kFailedPrecondition) << newer.status();
}

// The writer claim is exclusive across stores (replicas): a second store is refused while the
// first holds it, gets it after a release, and gets it when the first store's process is gone
// (its connections closed: PostgreSQL drops the advisory lock with the session).
TEST(PostgresResultsLog, WriterClaimIsExclusiveAcrossReplicas) {
  GEOLOC_NEED_POSTGRES(server);
  auto url = server->FreshDatabaseUrl();
  ASSERT_TRUE(url.ok()) << url.status();
  auto a = PostgresResultsLog::Open(*url);
  auto b = PostgresResultsLog::Open(*url);
  ASSERT_TRUE(a.ok() && b.ok());
  const int64_t s1 = (*a)->CreateSession(SessionRecord{})->id;
  const int64_t s2 = (*a)->CreateSession(SessionRecord{})->id;
  ASSERT_TRUE((*a)->ClaimSessionWriter(s1, 0).ok());
  EXPECT_EQ((*a)->ClaimSessionWriter(s1, 0).code(), absl::StatusCode::kAborted);
  const auto t0 = std::chrono::steady_clock::now();
  absl::Status refused = (*b)->ClaimSessionWriter(s1, 0.3);
  const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(refused.code(), absl::StatusCode::kAborted) << refused;
  EXPECT_GE(waited, 0.29);
  EXPECT_TRUE((*b)->ClaimSessionWriter(s2, 0).ok());  // other sessions are independent
  (*a)->ReleaseSessionWriter(s1);
  EXPECT_TRUE((*b)->ClaimSessionWriter(s1, 0).ok());
  // b "dies" holding s1 and s2: a waits for it, and takes both over once b is gone.
  std::thread death([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    b->reset();
  });
  EXPECT_TRUE((*a)->ClaimSessionWriter(s1, 10).ok());
  death.join();
  EXPECT_TRUE((*a)->ClaimSessionWriter(s2, 1).ok());
}

TEST(PostgresResultsLog, ConnectionErrorsAreClear) {
  GEOLOC_NEED_POSTGRES(server);
  auto missing_db = PostgresResultsLog::Open(server->Url("no_such_database"));
  EXPECT_EQ(missing_db.status().code(), absl::StatusCode::kNotFound) << missing_db.status();
  // Nothing listens on the port just below the server's (reserved ports aside).
  auto refused = PostgresResultsLog::Open("postgresql://postgres@127.0.0.1:1/x?connect_timeout=2");
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kUnavailable) << refused.status();
  EXPECT_NE(refused.status().message().find("cannot connect"), std::string::npos);
}

// The server's store: reference reads from the map file, results to the shared log, and the
// map file's own results tables untouched.
TEST(SplitStore, RoutesResultsToTheResultsLog) {
  const std::string map_path = TempSqlitePath("map");
  const std::string results_path = TempSqlitePath("results");
  DatabaseOptions create;
  create.create_if_missing = true;
  {
    auto map = OpenDatabase(map_path, create);
    ASSERT_TRUE(map.ok()) << map.status();
    MapMeta meta;
    meta.origin_latitude_deg = 45.0;
    meta.origin_longitude_deg = 7.0;
    meta.origin_height_m = 300.0;
    ASSERT_TRUE((*map)->InitMap(meta).ok());
  }
  auto store = OpenStore(map_path, "sqlite://" + results_path);
  ASSERT_TRUE(store.ok()) << store.status();
  auto meta = (*store)->GetMapMeta();
  ASSERT_TRUE(meta.ok()) << meta.status();
  EXPECT_EQ(meta->origin_latitude_deg, 45.0);
  auto session = (*store)->CreateSession(SessionRecord{});
  ASSERT_TRUE(session.ok()) << session.status();
  ASSERT_TRUE((*store)->AppendKeyframe(KeyframeRecord{session->id, 1}).ok());
  EXPECT_TRUE((*store)->ClaimSessionWriter(session->id, 0).ok());
  // Beside a separate results log the map is opened read-only: nothing can write it.
  MarkerRecord marker;
  marker.dictionary = "DICT_4X4_50";
  marker.marker_id = 3;
  marker.size_m = 0.2;
  marker.latitude_deg = 45.0;
  marker.longitude_deg = 7.0;
  marker.footprint = EnuBox{-1, -1, 1, 1};  // min_e, min_n, max_e, max_n
  EXPECT_EQ((*store)->InsertMarker(marker).status().code(), absl::StatusCode::kFailedPrecondition);
  store->reset();
  auto map_only = SqliteDatabase::Open(map_path, {});
  auto results_only = SqliteDatabase::Open(results_path, {});
  ASSERT_TRUE(map_only.ok() && results_only.ok());
  EXPECT_EQ((*map_only)->CountResults()->keyframes, 0u);
  EXPECT_EQ((*results_only)->CountResults()->keyframes, 1u);
  EXPECT_EQ((*results_only)->GetSession(session->id)->last_seq, 1u);

  EXPECT_EQ(OpenStore(map_path, "mysql://x").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(OpenStore(map_path, "sqlite://relative.sqlite").status().code(),
            absl::StatusCode::kInvalidArgument);
  auto plain = OpenStore(map_path, "");
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(dynamic_cast<SplitDatabase*>(plain->get()), nullptr);
  EXPECT_TRUE((*plain)->InsertMarker(marker).ok());  // the same write on the plain store
}

TEST(SplitStore, PostgresResultsBehindTheMap) {
  GEOLOC_NEED_POSTGRES(server);
  auto url = server->FreshDatabaseUrl();
  ASSERT_TRUE(url.ok());
  const std::string map_path = TempSqlitePath("map_pg");
  DatabaseOptions create;
  create.create_if_missing = true;
  ASSERT_TRUE(OpenDatabase(map_path, create).ok());
  auto replica_a = OpenStore(map_path, *url);
  auto replica_b = OpenStore(map_path, *url);
  ASSERT_TRUE(replica_a.ok() && replica_b.ok()) << replica_a.status() << replica_b.status();
  SessionRecord fresh;
  fresh.drone_id = "uav-1";
  auto session = (*replica_a)->CreateSession(fresh);
  ASSERT_TRUE(session.ok());
  ASSERT_TRUE((*replica_a)->ClaimSessionWriter(session->id, 0).ok());
  ASSERT_TRUE((*replica_a)->AppendKeyframe(KeyframeRecord{session->id, 1}).ok());
  // The other replica sees the session by its token and must wait for the writer.
  auto found = (*replica_b)->FindSessionByResumeToken(session->resume_token);
  ASSERT_TRUE(found.ok()) << found.status();
  EXPECT_EQ(found->last_seq, 1u);
  EXPECT_EQ((*replica_b)->ClaimSessionWriter(session->id, 0).code(), absl::StatusCode::kAborted);
  replica_a->reset();  // replica A gone
  EXPECT_TRUE((*replica_b)->ClaimSessionWriter(session->id, 5).ok());
  EXPECT_EQ((*replica_b)->AppendKeyframe(KeyframeRecord{session->id, 1}).code(),
            absl::StatusCode::kAlreadyExists);
  EXPECT_TRUE((*replica_b)->AppendKeyframe(KeyframeRecord{session->id, 2}).ok());
  auto sqlite_map = SqliteDatabase::Open(map_path, {});
  ASSERT_TRUE(sqlite_map.ok());
  EXPECT_EQ((*sqlite_map)->CountResults()->sessions, 0u);
}

// geoloc-map sessions reads the servers' shared log when given its URL.
TEST(SplitStore, MapCliListsSessionsOfAResultsUrl) {
  GEOLOC_NEED_POSTGRES(server);
  auto url = server->FreshDatabaseUrl();
  ASSERT_TRUE(url.ok());
  {
    auto log = OpenResultsLog(*url);
    ASSERT_TRUE(log.ok());
    SessionRecord s;
    s.drone_id = "uav-cli";
    auto created = (*log)->CreateSession(s);
    ASSERT_TRUE(created.ok());
    ASSERT_TRUE((*log)->AppendKeyframe(KeyframeRecord{created->id, 1}).ok());
    ASSERT_TRUE((*log)->AppendKeyframe(KeyframeRecord{created->id, 2}).ok());
  }
  std::ostringstream out, err;
  EXPECT_EQ(RunMapCli({"sessions", "--results-store", *url, "unused.sqlite"}, out, err), 0)
      << err.str();
  EXPECT_NE(out.str().find("uav-cli"), std::string::npos) << out.str();
  std::ostringstream out2, err2;
  EXPECT_NE(RunMapCli({"sessions", "--results-store", "sqlite:///no/such/results.sqlite",
                       "unused.sqlite"}, out2, err2), 0);
  EXPECT_FALSE(fs::exists("/no/such/results.sqlite"));
}

}  // namespace
}  // namespace geoloc
