// Graceful shutdown of the real server process: SIGTERM with a Fly stream still open drains it
// within the deadline, exits 0, and every keyframe acknowledged before is in the store.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>

#include "db/database.h"
#include "tests/integration/fly_test_util.h"
#include "tests/testing/server_process.h"

namespace geoloc::testing {
namespace {

TEST(Shutdown, SigtermDrainsOpenStreamAndKeepsEveryAckedKeyframe) {
  const std::string dir = ::testing::TempDir() + "/shutdown_" + std::to_string(getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string map = dir + "/map.sqlite";
  ASSERT_EQ(RunCommand({BinaryPath("geoloc-map"), "init", map, "--origin", "47.3769,8.5417,450"})
                .exit_code,
            0);
  ServerProcess server;
  ASSERT_TRUE(server.Start(map, {"--shutdown-deadline-s", "1"})) << server.log();

  auto channel = TestChannel(server.address());
  auto stub = v1::Localization::NewStub(channel);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  auto stream = stub->Fly(&context);
  ASSERT_TRUE(stream->Write(Wrap(TestSessionStart("shutdown-uav"))));
  v1::FlightUpdate update;
  ASSERT_TRUE(stream->Read(&update) && update.has_accepted());
  constexpr int kKeyframes = 6;
  for (int seq = 1; seq <= kKeyframes; ++seq) ASSERT_TRUE(stream->Write(Wrap(TestKeyframe(seq))));
  int acked = 0;
  while (acked < kKeyframes && stream->Read(&update)) {
    acked += update.has_ack() && update.ack().persisted();
  }
  ASSERT_EQ(acked, kKeyframes);

  // The stream is still open (no SessionEnd): SIGTERM must still stop the server cleanly.
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(server.Stop(15), 0) << server.log();
  const double stop_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(stop_s, 10) << "shutdown did not honour its 1 s drain deadline";
  while (stream->Read(&update)) {
  }
  EXPECT_FALSE(stream->Finish().ok());  // cancelled by the shutdown, not a clean end

  auto db = OpenDatabase(map, {.read_only = true});
  ASSERT_TRUE(db.ok()) << db.status();
  // The map holds exactly one session, id 1.
  auto record = (*db)->GetSession(1);
  ASSERT_TRUE(record.ok()) << record.status();
  EXPECT_EQ(record->drone_id, "shutdown-uav");
  EXPECT_EQ(record->last_seq, static_cast<uint64_t>(kKeyframes));
  auto keyframes = (*db)->ListKeyframes(1);
  ASSERT_TRUE(keyframes.ok());
  EXPECT_EQ(keyframes->size(), static_cast<size_t>(kKeyframes));
}

}  // namespace
}  // namespace geoloc::testing
