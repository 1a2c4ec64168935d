// What the real server process logs: session start / end with drone and session id, every
// stream-ending status with its reason, shutdown progress; plain glog lines by default, one
// parseable JSON object per line with --log-json, and --log-level filtering.
#include <gtest/gtest.h>

#include <filesystem>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tests/integration/fly_test_util.h"
#include "tests/testing/server_process.h"

namespace geoloc::testing {
namespace {

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// The one line containing `needle`; fails the test when there is none or several.
std::string LineWith(const std::string& log, const std::string& needle) {
  std::vector<std::string> found;
  for (const std::string& line : Lines(log)) {
    if (line.find(needle) != std::string::npos) found.push_back(line);
  }
  EXPECT_EQ(found.size(), 1u) << "lines with \"" << needle << "\" in:\n" << log;
  return found.empty() ? std::string() : found[0];
}

class ServerLoggingTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/server_logging_" + std::to_string(getpid()) + "_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    map_ = dir_ + "/map.sqlite";
    ASSERT_EQ(
        RunCommand({BinaryPath("geoloc-map"), "init", map_, "--origin", "47.3769,8.5417,450"})
            .exit_code,
        0);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // One clean session (start, 2 keyframes, end) and one stream that sends a keyframe first;
  // returns the clean session's id. The server is stopped afterwards (exit 0 expected).
  std::string FlyAndStop(ServerProcess* server) {
    auto stub = v1::Localization::NewStub(TestChannel(server->address()));
    const FlyResult clean = RunFly(stub.get(), {Wrap(TestSessionStart("log-uav")),
                                                Wrap(TestKeyframe(1)), Wrap(TestKeyframe(2)),
                                                WrapEnd()});
    EXPECT_TRUE(clean.status.ok()) << clean.status.error_message();
    std::string session_id;
    for (const v1::FlightUpdate& u : clean.updates) {
      if (u.has_accepted()) session_id = u.accepted().session_id();
    }
    EXPECT_EQ(session_id.size(), 32u);
    const FlyResult bad = RunFly(stub.get(), {Wrap(TestKeyframe(1))});
    EXPECT_EQ(bad.status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_EQ(server->Stop(20), 0) << server->log();
    return session_id;
  }

  std::string dir_, map_;
};

TEST_F(ServerLoggingTest, PlainLinesForSessionsStreamEndsAndShutdown) {
  ServerProcess server;
  ASSERT_TRUE(server.Start(map_)) << server.log();
  const std::string id = FlyAndStop(&server);
  const std::string log = server.log();
  const std::string prefix = R"(\d{8} \d\d:\d\d:\d\d\.\d{6} +\d+ [a-z_]+\.cc:\d+\] )";
  EXPECT_TRUE(std::regex_match(LineWith(log, "session start: "),
                               std::regex("I" + prefix + "session start: drone \"log-uav\" session " +
                                          id + " new, seq 0")))
      << log;
  EXPECT_TRUE(std::regex_match(
      LineWith(log, "session end: "),
      std::regex("I" + prefix + "session end: drone \"log-uav\" session " + id + " last seq 2")));
  EXPECT_TRUE(std::regex_match(
      LineWith(log, "Fly stream finished OK"),
      std::regex("I" + prefix + "Fly stream finished OK: drone \"log-uav\" session " + id)));
  EXPECT_TRUE(std::regex_match(
      LineWith(log, "Fly stream ended: "),
      std::regex("W" + prefix +
                 "Fly stream ended: no session started: FAILED_PRECONDITION: the first message "
                 "of a Fly stream must be SessionStart")));
  const std::string serving = LineWith(log, "serving map ");
  EXPECT_NE(serving.find("engines: ortho"), std::string::npos) << serving;
  // Shutdown progress, in order.
  const size_t draining = log.find("shutdown: not serving new calls");
  const size_t closed = log.find("shutdown: streams closed");
  const size_t done = log.find("shutdown: queued work done, store checkpointed");
  ASSERT_NE(draining, std::string::npos) << log;
  ASSERT_NE(closed, std::string::npos) << log;
  ASSERT_NE(done, std::string::npos) << log;
  EXPECT_LT(draining, closed);
  EXPECT_LT(closed, done);
}

TEST_F(ServerLoggingTest, JsonLinesParseAndWarningLevelFilters) {
  ServerProcess server;
  ASSERT_TRUE(server.Start(map_, {"--log-json", "--log-level", "warning"})) << server.log();
  FlyAndStop(&server);
  int json_lines = 0;
  std::vector<nlohmann::json> records;
  for (const std::string& line : Lines(server.log())) {
    if (line.empty() || line[0] != '{') continue;  // stdout banner lines are not logs
    ++json_lines;
    nlohmann::json record;
    ASSERT_NO_THROW(record = nlohmann::json::parse(line)) << line;
    for (const char* key : {"ts", "level", "msg", "file", "line"}) {
      EXPECT_TRUE(record.contains(key)) << key << " missing in " << line;
    }
    records.push_back(record);
  }
  // Only warnings and errors: the refused stream; no session start, no shutdown info lines.
  ASSERT_GE(json_lines, 1) << server.log();
  bool found_stream_end = false;
  for (const nlohmann::json& r : records) {
    EXPECT_TRUE(r.at("level") == "warning" || r.at("level") == "error") << r;
    const std::string msg = r.at("msg");
    EXPECT_EQ(msg.find("session start: "), std::string::npos) << msg;
    if (msg.find("Fly stream ended: no session started: FAILED_PRECONDITION") == 0) {
      found_stream_end = true;
      EXPECT_EQ(r.at("file"), "fly_reactor.cc");
      EXPECT_GT(r.at("line").get<int>(), 0);
    }
  }
  EXPECT_TRUE(found_stream_end) << server.log();
  EXPECT_EQ(server.log().find("session start: "), std::string::npos);
}

}  // namespace
}  // namespace geoloc::testing
