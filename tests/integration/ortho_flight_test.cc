// Orthophoto registration through the real server: geoloc-sim renders a small world and a
// survey flight, geoloc-map imports the world's GeoTIFF ortho tiles, geoloc-server registers
// every JPEG keyframe against them and fuses the fixes; geoloc-client flies it. The answers
// are scored against the simulator's ground truth.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>

#include "common/geo/geodetic.h"
#include "tests/integration/csv_rows.h"
#include "tests/testing/server_process.h"

namespace geoloc::testing {
namespace {

TEST(OrthoFlight, SurveyKeyframesAreRegisteredToTheImportedOrthoAndFused) {
  const std::string dir = ::testing::TempDir() + "/ortho_flight_" + std::to_string(getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string world = dir + "/world", flight = dir + "/flight", map = dir + "/map.sqlite";
  constexpr int kFrames = 12;
  auto w = RunCommand({BinaryPath("geoloc-sim"), "world", "--seed", "3", "--size-m", "300",
                       "--streetview-spacing-m", "0", "--out", world});
  ASSERT_EQ(w.exit_code, 0) << w.output;
  auto f = RunCommand({BinaryPath("geoloc-sim"), "flight", "--world", world, "--profile",
                       "survey", "--frames", std::to_string(kFrames), "--seed", "3", "--out",
                       flight});
  ASSERT_EQ(f.exit_code, 0) << f.output;
  // The world's origin anchors the map's ENU frame (first line of groundtruth is ENU-based).
  auto init = RunCommand({BinaryPath("geoloc-map"), "init", map, "--origin", "47.3769,8.5417,455"});
  ASSERT_EQ(init.exit_code, 0) << init.output;
  std::vector<std::string> import = {BinaryPath("geoloc-map"), "import-ortho", map};
  for (const auto& entry : std::filesystem::directory_iterator(world + "/ortho")) {
    if (entry.path().extension() == ".tif") import.push_back(entry.path().string());
  }
  ASSERT_GT(import.size(), 3u);
  auto imported = RunCommand(import);
  ASSERT_EQ(imported.exit_code, 0) << imported.output;

  ServerProcess server;
  ASSERT_TRUE(server.Start(map)) << server.log();
  auto fly = RunCommand({BinaryPath("geoloc-client"), "fly", flight, "--server", server.address(),
                         "--out", dir + "/results", "--timeout-s", "120"});
  ASSERT_EQ(fly.exit_code, 0) << fly.output << "\n" << server.log();
  EXPECT_EQ(server.Stop(), 0);

  const auto truth = ReadCsvRows(flight + "/groundtruth.csv");
  const auto live = ReadCsvRows(dir + "/results/poses_live.csv");
  ASSERT_EQ(truth.size(), static_cast<size_t>(kFrames));
  ASSERT_EQ(live.size(), static_cast<size_t>(kFrames));
  const LocalFrame frame({47.3769, 8.5417, 455});
  int ortho_localized = 0;
  double worst_m = 0;
  for (int i = 0; i < kFrames; ++i) {
    const auto& row = live[i];
    if (row.at("status") == "NOT_INITIALIZED") continue;
    const Eigen::Vector3d est = frame.ToEnu({std::stod(row.at("latitude_deg")),
                                             std::stod(row.at("longitude_deg")),
                                             std::stod(row.at("height_m"))});
    const Eigen::Vector3d gt(std::stod(truth[i].at("east_m")), std::stod(truth[i].at("north_m")),
                             std::stod(truth[i].at("up_m")));
    if (row.at("fix_source") == "ORTHO" && row.at("status") == "LOCALIZED") {
      ++ortho_localized;
      worst_m = std::max(worst_m, (est - gt).head<2>().norm());
    }
  }
  // The ortho fixes must carry the session (GNSS alone cannot initialise a straight line).
  // Bounds about 1.5x the measured figures (printed, and recorded in the test XML): 10 of 12
  // keyframes ortho-localized, worst 0.94 m, objects 0.50 m mean over 21.
  EXPECT_GE(ortho_localized, kFrames - 3) << fly.output;
  std::printf("measured %d/%d ortho-localized, worst horizontal %.3f m\n", ortho_localized,
              kFrames, worst_m);
  RecordProperty("ortho_localized", ortho_localized);
  RecordProperty("worst_horizontal_m", std::to_string(worst_m));
  EXPECT_LT(worst_m, 1.4);

  // Objects: every static vehicle the client was told about lies near its true position.
  std::map<std::string, Eigen::Vector2d> truth_objects;
  for (const auto& row : ReadCsvRows(flight + "/objects_truth.csv")) {
    if (row.at("moving") == "0" || row.at("moving") == "false") {
      truth_objects[row.at("track_id")] = {std::stod(row.at("east_m")), std::stod(row.at("north_m"))};
    }
  }
  int scored = 0;
  double sum_m = 0;
  for (const auto& row : ReadCsvRows(dir + "/results/objects.csv")) {
    auto it = truth_objects.find(row.at("track_id"));
    if (it == truth_objects.end()) continue;  // moving vehicle or false positive
    const Eigen::Vector3d est = frame.ToEnu({std::stod(row.at("latitude_deg")),
                                             std::stod(row.at("longitude_deg")),
                                             std::stod(row.at("height_m"))});
    sum_m += (est.head<2>() - it->second).norm();
    ++scored;
  }
  ASSERT_GT(scored, 0) << "no static object was geolocated";
  std::printf("measured object mean error %.3f m over %d static objects\n", sum_m / scored,
              scored);
  RecordProperty("object_mean_error_m", std::to_string(sum_m / scored));
  EXPECT_LT(sum_m / scored, 0.75) << scored << " objects";
}

}  // namespace
}  // namespace geoloc::testing
