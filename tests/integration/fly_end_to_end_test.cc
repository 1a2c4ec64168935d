// The whole chain with real parts: geoloc-map init writes a SQLite map, geoloc-server serves it
// on 127.0.0.1:0, geoloc-client streams a flight directory; every keyframe must be acknowledged,
// persisted in the store and answered with an honest status.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "db/database.h"
#include "tests/integration/flight_fixture.h"
#include "tests/integration/csv_rows.h"
#include "tests/testing/server_process.h"

namespace geoloc::testing {
namespace {

bool Truthy(const std::string& v) { return v == "1" || v == "true"; }

TEST(FlyEndToEnd, EveryKeyframeAckedPersistedAndHonestlyAnswered) {
  const std::string dir = ::testing::TempDir() + "/e2e_" + std::to_string(getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string map = dir + "/map.sqlite";
  const std::string flight = dir + "/flight";
  const std::string results = dir + "/results";
  constexpr int kFrames = 24;

  auto init = RunCommand({BinaryPath("geoloc-map"), "init", map, "--origin", "47.3769,8.5417,450"});
  ASSERT_EQ(init.exit_code, 0) << init.output;
  ASSERT_TRUE(WriteFlightFixture(flight, {.frames = kFrames}));

  ServerProcess server;
  ASSERT_TRUE(server.Start(map)) << server.log();
  auto fly = RunCommand({BinaryPath("geoloc-client"), "fly", flight, "--server", server.address(),
                         "--out", results, "--drone-id", "e2e-uav"});
  ASSERT_EQ(fly.exit_code, 0) << fly.output << "\nserver log:\n" << server.log();
  EXPECT_EQ(server.Stop(), 0) << server.log();
  EXPECT_NE(server.log().find("listening on port"), std::string::npos);
  EXPECT_NE(server.log().find("stopped"), std::string::npos);

  // The client's view: one row per keyframe, acked + persisted, and every status honest: no
  // localization engine runs on an empty map, so the only absolute information is GNSS.
  const auto poses = ReadCsvRows(results + "/poses.csv");
  ASSERT_EQ(poses.size(), static_cast<size_t>(kFrames)) << fly.output;
  int with_position = 0;
  double worst_horizontal_m = 0, worst_vertical_m = 0;
  for (size_t i = 0; i < poses.size(); ++i) {
    const auto& row = poses[i];
    EXPECT_EQ(row.at("seq"), std::to_string(i + 1));
    EXPECT_TRUE(Truthy(row.at("acked"))) << i;
    EXPECT_TRUE(Truthy(row.at("persisted"))) << i;
    const std::string& status = row.at("status");
    if (status == "NOT_INITIALIZED") {
      EXPECT_TRUE(row.at("latitude_deg").empty()) << i;
      EXPECT_FALSE(row.at("reason").empty()) << i;
      continue;
    }
    ASSERT_TRUE(status == "LOCALIZED" || status == "PREDICTED") << status;
    EXPECT_EQ(row.at("fix_source"), "GNSS") << i;
    ++with_position;
    // Against the fixture's truth: GNSS is exact with sigma 3 m (h) / 5 m (v).
    const LocalFrame frame(kFixtureOrigin);
    const Eigen::Vector3d est = frame.ToEnu({std::stod(row.at("latitude_deg")),
                                             std::stod(row.at("longitude_deg")),
                                             std::stod(row.at("height_m"))});
    const Eigen::Vector3d truth = FixturePositionInEnu(static_cast<int>(i), kFrames);
    worst_horizontal_m = std::max(worst_horizontal_m, (est - truth).head<2>().norm());
    worst_vertical_m = std::max(worst_vertical_m, std::abs(est.z() - truth.z()));
    const double cov_ee = std::stod(row.at("cov_ee")), cov_nn = std::stod(row.at("cov_nn"));
    EXPECT_GT(cov_ee, 0);
    EXPECT_GT(cov_nn, 0);
  }
  // The L-shaped path makes the VO-to-ENU similarity observable from GNSS: the session must
  // initialise from it before the end of the flight.
  EXPECT_GT(with_position, 0) << fly.output;
  // The fixture's GNSS is exact, so the answers sit on the truth: measured 0.000 m both ways
  // (printed, and recorded in the test XML); the bounds leave room for numerics only.
  std::printf("measured worst horizontal %.2e m, vertical %.2e m over %d keyframes\n",
              worst_horizontal_m, worst_vertical_m, with_position);
  RecordProperty("worst_horizontal_m", std::to_string(worst_horizontal_m));
  RecordProperty("worst_vertical_m", std::to_string(worst_vertical_m));
  EXPECT_LT(worst_horizontal_m, 0.01);
  EXPECT_LT(worst_vertical_m, 0.01);

  // The store's view, read back through the real SQLite file after the server exited.
  auto db = OpenDatabase(map, {.read_only = true});
  ASSERT_TRUE(db.ok()) << db.status();
  std::ifstream summary_file(results + "/summary.json");
  std::stringstream summary;
  summary << summary_file.rdbuf();
  const std::string text = summary.str();
  const size_t key = text.find("\"session_id\"");
  ASSERT_NE(key, std::string::npos) << text;
  const size_t open = text.find('"', text.find(':', key));
  const std::string public_id = text.substr(open + 1, text.find('"', open + 1) - open - 1);
  int64_t found_id = 0;
  for (int64_t id = 1; id <= 10; ++id) {
    auto s = (*db)->GetSession(id);
    if (s.ok() && s->public_id == public_id) {
      found_id = id;
      EXPECT_EQ(s->drone_id, "e2e-uav");
      EXPECT_GT(s->ended_unix_s, 0);
      EXPECT_EQ(s->last_seq, static_cast<uint64_t>(kFrames));
    }
  }
  ASSERT_NE(found_id, 0) << "session " << public_id << " not in the store";
  auto keyframes = (*db)->ListKeyframes(found_id);
  ASSERT_TRUE(keyframes.ok());
  ASSERT_EQ(keyframes->size(), static_cast<size_t>(kFrames));
  for (int i = 0; i < kFrames; ++i) {
    const KeyframeRecord& k = (*keyframes)[i];
    EXPECT_EQ(k.seq, static_cast<uint64_t>(i + 1));
    EXPECT_NEAR(k.timestamp_s, 100.0 + 0.5 * i, 1e-6);
    EXPECT_NEAR(k.vo_from_cam_t[1], 0.1 * FixturePositionInEnu(i, kFrames).x(), 1e-6);
    ASSERT_TRUE(k.has_gnss);
    const GeodeticPoint g = LocalFrame(kFixtureOrigin).ToGeodetic(FixturePositionInEnu(i, kFrames));
    EXPECT_NEAR(k.gnss_latitude_deg, g.latitude_deg, 1e-9);
    EXPECT_GT(k.image_bytes, 1000u);
    EXPECT_EQ(k.detection_count, i % 2 == 0 ? 1u : 0u);
  }
  auto logged = (*db)->ListPoses(found_id);
  ASSERT_TRUE(logged.ok());
  EXPECT_EQ(logged->size(), static_cast<size_t>(kFrames));
  // The log holds the final answer per keyframe (trajectory corrections included).
  for (size_t i = 0; i < logged->size(); ++i) {
    EXPECT_EQ((*logged)[i].status == 1 /* NOT_INITIALIZED */,
              poses[i].at("status") == "NOT_INITIALIZED")
        << "seq " << i + 1;
  }
}

TEST(FlyEndToEnd, ClientReportsUnreachableServerClearly) {
  auto fly = RunCommand({BinaryPath("geoloc-client"), "fly", "/nonexistent", "--server",
                         "127.0.0.1:1"});
  EXPECT_NE(fly.exit_code, 0);
  EXPECT_FALSE(fly.output.empty());
}

TEST(FlyEndToEnd, ServerRefusesUninitialisedOrMissingMap) {
  auto missing = RunCommand({BinaryPath("geoloc-server"), "--map", "/nonexistent/map.sqlite",
                             "--listen", "127.0.0.1:0"});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_FALSE(missing.output.empty());
  auto usage = RunCommand({BinaryPath("geoloc-server"), "--bogus"});
  EXPECT_EQ(usage.exit_code, 2);
  EXPECT_NE(usage.output.find("usage"), std::string::npos);
}

}  // namespace
}  // namespace geoloc::testing
