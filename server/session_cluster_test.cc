// One writer per session across replicas (issue 14): two "replicas" (their own map store, their
// own process registry) on one PostgreSQL results log that the test starts on loopback. A
// resume on replica B of a session live on replica A is refused (ABORTED) even though B's
// registry knows nothing of it, and succeeds, continuing after A's last keyframe, once A's
// writer is gone. Skipped, visibly, without the postgresql-15 server binaries.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include <chrono>
#include <memory>

#include "db/postgres_test_util.h"
#include "db/results_store.h"
#include "server/session.h"

namespace geoloc {
namespace {

struct Replica {
  std::unique_ptr<Database> db;
  std::unique_ptr<MapContext> map;
  ServingState serving;  // this replica's own one-writer registry
};

absl::Status OpenReplica(const std::string& results_url, Replica* r) {
  // Each replica its own map (as on its own host): an in-memory SQLite map with an origin.
  auto map_store = OpenDatabase(":memory:", {.create_if_missing = true});
  if (!map_store.ok()) return map_store.status();
  MapMeta meta;
  meta.map_id = "cluster";
  meta.origin_latitude_deg = 47.3769;
  meta.origin_longitude_deg = 8.5417;
  meta.origin_height_m = 450;
  meta.crs = "EPSG:32632";
  if (absl::Status s = (*map_store)->InitMap(meta); !s.ok()) return s;
  auto results = OpenResultsLog(results_url);
  if (!results.ok()) return results.status();
  r->db = std::make_unique<SplitDatabase>(std::move(*map_store), std::move(*results));
  auto map = LoadMapContext(r->db.get());
  if (!map.ok()) return map.status();
  r->map = std::move(*map);
  return absl::OkStatus();
}

v1::SessionStart Start() {
  v1::SessionStart s;
  s.set_drone_id("uav-9");
  auto* c = s.mutable_camera();
  c->set_width_px(64);
  c->set_height_px(48);
  c->set_fx_px(50);
  c->set_fy_px(50);
  c->set_cx_px(32);
  c->set_cy_px(24);
  return s;
}

v1::Keyframe Keyframe(uint64_t seq) {
  std::vector<uchar> buf;
  cv::imencode(".jpg", cv::Mat(48, 64, CV_8UC3, cv::Scalar(1, 2, 3)), buf);
  v1::Keyframe k;
  k.set_seq(seq);
  k.set_timestamp_s(0.1 * seq);
  k.set_jpeg(std::string(buf.begin(), buf.end()));
  k.mutable_vo_from_cam()->mutable_rotation()->set_w(1);
  k.mutable_vo_from_cam()->mutable_translation()->set_x(0.5 * seq);
  return k;
}

TEST(SessionCluster, ResumeOnAnotherReplicaWaitsForTheWriterToGo) {
  auto server = testing::PostgresTestServer::Start({.fsync = false});
  if (!server.ok() && absl::IsNotFound(server.status())) GTEST_SKIP() << server.status().message();
  ASSERT_TRUE(server.ok()) << server.status();
  auto url = (*server)->FreshDatabaseUrl();
  ASSERT_TRUE(url.ok()) << url.status();
  Replica a, b;
  ASSERT_TRUE(OpenReplica(*url, &a).ok());
  ASSERT_TRUE(OpenReplica(*url, &b).ok());

  auto owner = std::make_unique<Session>(a.map.get(), SessionOptions{.serving = &a.serving});
  auto accepted = owner->Start(Start());
  ASSERT_TRUE(accepted.ok()) << accepted.status();
  ASSERT_TRUE(owner->ProcessKeyframe(Keyframe(1))[0].ack().persisted());
  ASSERT_TRUE(owner->ProcessKeyframe(Keyframe(2))[0].ack().persisted());

  v1::SessionStart resume = Start();
  resume.set_resume_token(accepted->resume_token());
  {
    Session intruder(b.map.get(), {.serving = &b.serving});
    const auto t0 = std::chrono::steady_clock::now();
    const auto refused = intruder.Start(resume);
    const double waited =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_EQ(refused.status().code(), absl::StatusCode::kAborted) << refused.status();
    EXPECT_NE(refused.status().message().find("another server replica"), std::string::npos)
        << refused.status();
    EXPECT_GE(waited, 0.9);  // it waited its second for a writer that is ending
  }
  // Replica B's refusal left nothing claimed there, and A keeps writing.
  EXPECT_TRUE(owner->ProcessKeyframe(Keyframe(3))[0].ack().persisted());
  owner.reset();  // A's stream is gone (its claim connection closed)

  Session next(b.map.get(), {.serving = &b.serving});
  auto resumed = next.Start(resume);
  ASSERT_TRUE(resumed.ok()) << resumed.status();
  EXPECT_TRUE(resumed->resumed());
  EXPECT_EQ(resumed->last_persisted_seq(), 3u);
  EXPECT_EQ(resumed->resume_token(), accepted->resume_token());
  EXPECT_TRUE(next.ProcessKeyframe(Keyframe(4))[0].ack().persisted());
  // A replica's own registry still refuses a second stream of the session (process-local).
  Session second(b.map.get(), {.serving = &b.serving});
  EXPECT_EQ(second.Start(resume).status().code(), absl::StatusCode::kAborted);
  auto keyframes = b.db->ListKeyframes(b.db->FindSessionByResumeToken(resume.resume_token())->id);
  ASSERT_TRUE(keyframes.ok());
  ASSERT_EQ(keyframes->size(), 4u);
  for (uint64_t i = 0; i < 4; ++i) EXPECT_EQ((*keyframes)[i].seq, i + 1);
}

}  // namespace
}  // namespace geoloc
