// Results writer: builds a session's results from FlightUpdates, then parses the CSV,
// GeoJSON and JSON back and checks columns, values and structure.
#include "client/results_writer.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/str_split.h"
#include "client/json_test_util.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

using ::geoloc::testing::Json;
using ::geoloc::testing::JsonParser;
using ::geoloc::testing::SplitCsvLine;

v1::KeyframePose Pose(uint64_t seq, v1::PoseStatus status, double lat, double lon, double h) {
  v1::KeyframePose p;
  p.set_seq(seq);
  p.set_status(status);
  if (status != v1::POSE_STATUS_NOT_INITIALIZED) {
    p.mutable_position()->set_latitude_deg(lat);
    p.mutable_position()->set_longitude_deg(lon);
    p.mutable_position()->set_height_m(h);
    p.mutable_enu_from_cam()->set_w(1);
    for (double v : {4.0, 1.0, 0.0, 1.0, 9.0, 0.0, 0.0, 0.0, 16.0}) {
      p.mutable_position_covariance_enu()->add_values(v);
    }
    p.set_heading_sigma_deg(2.5);
    p.set_metric_scale(0.25);
    p.set_last_fix_source(v1::FIX_SOURCE_ORTHO);
    p.set_fix_count(seq);
  }
  return p;
}

FlightResults Sample() {
  FlightResults r;
  v1::FlightUpdate u;
  u.mutable_accepted()->set_session_id("s-1");
  r.Apply(u);
  for (uint64_t seq = 1; seq <= 3; ++seq) {
    r.AddSent(seq, 100.0 + seq);
    v1::FlightUpdate ack;
    ack.mutable_ack()->set_seq(seq);
    ack.mutable_ack()->set_persisted(seq != 3);
    r.Apply(ack);
  }
  v1::KeyframePose p1 = Pose(1, v1::POSE_STATUS_NOT_INITIALIZED, 0, 0, 0);
  p1.set_reason("waiting for a fix, \"ortho\" pending");
  u.Clear();
  *u.mutable_pose() = p1;
  r.Apply(u);
  *u.mutable_pose() = Pose(2, v1::POSE_STATUS_LOCALIZED, 47.0, 8.0, 500.0);
  r.Apply(u);
  *u.mutable_pose() = Pose(3, v1::POSE_STATUS_PREDICTED, 47.001, 8.001, 501.0);
  r.Apply(u);
  u.Clear();
  *u.mutable_trajectory()->add_poses() = Pose(1, v1::POSE_STATUS_PREDICTED, 46.999, 7.999, 499);
  *u.mutable_trajectory()->add_poses() = Pose(2, v1::POSE_STATUS_LOCALIZED, 47.0002, 8.0, 500);
  r.Apply(u);
  for (uint32_t count : {1u, 4u}) {
    u.Clear();
    v1::ObjectUpdate* o = u.mutable_object();
    o->set_track_id(9);
    o->set_class_name("car");
    o->mutable_position()->set_latitude_deg(47.0005);
    o->mutable_position()->set_longitude_deg(8.0005);
    o->mutable_position()->set_height_m(480);
    o->set_sigma_m(1.5);
    o->set_observation_count(count);
    r.Apply(u);
  }
  u.Clear();
  u.mutable_error()->set_seq(3);
  u.mutable_error()->set_code("INVALID_ARGUMENT");
  u.mutable_error()->set_message("bad \"jpeg\"");
  r.Apply(u);
  r.SetLatency(2, 40);
  r.SetLatency(3, 60);
  r.set_final_status(absl::OkStatus());
  return r;
}

std::vector<std::vector<std::string>> Rows(const std::string& csv) {
  std::vector<std::vector<std::string>> rows;
  for (absl::string_view line : absl::StrSplit(csv, '\n', absl::SkipEmpty())) {
    rows.push_back(SplitCsvLine(std::string(line)));
  }
  return rows;
}

TEST(ResultsWriterTest, EnumNamesWithoutPrefix) {
  EXPECT_EQ(PoseStatusName(v1::POSE_STATUS_NOT_INITIALIZED), "NOT_INITIALIZED");
  EXPECT_EQ(PoseStatusName(v1::POSE_STATUS_LOCALIZED), "LOCALIZED");
  EXPECT_EQ(FixSourceName(v1::FIX_SOURCE_NONE), "NONE");
  EXPECT_EQ(FixSourceName(v1::FIX_SOURCE_STREET_VIEW), "STREET_VIEW");
}

TEST(ResultsWriterTest, HorizontalSigmaIsSemiMajorAxis) {
  v1::KeyframePose p = Pose(1, v1::POSE_STATUS_LOCALIZED, 0, 0, 0);
  // [[4, 1], [1, 9]]: eigenvalues 6.5 +- sqrt(6.25 + 1).
  EXPECT_NEAR(*HorizontalSigmaM(p), std::sqrt(6.5 + std::sqrt(7.25)), 1e-12);
  EXPECT_FALSE(HorizontalSigmaM(v1::KeyframePose()).has_value());
}

TEST(ResultsWriterTest, LiveAndFinalPosesCsv) {
  const FlightResults r = Sample();
  const auto live = Rows(PosesCsv(r, /*live=*/true));
  const auto final_rows = Rows(PosesCsv(r, /*live=*/false));
  const std::vector<std::string> header = absl::StrSplit(kPosesCsvHeader, ',');
  ASSERT_EQ(header.size(), 24u);
  ASSERT_EQ(live.size(), 4u);
  ASSERT_EQ(final_rows.size(), 4u);
  EXPECT_EQ(live[0], header);
  for (const auto& row : live) EXPECT_EQ(row.size(), 24u);
  for (const auto& row : final_rows) EXPECT_EQ(row.size(), 24u);
  // Live seq 1: not initialised, empty position, quoted reason round-trips.
  EXPECT_EQ(live[1][0], "1");
  EXPECT_EQ(live[1][1], "101.000000");
  EXPECT_EQ(live[1][2], "NOT_INITIALIZED");
  EXPECT_EQ(live[1][3], "");
  EXPECT_EQ(live[1][5], "");
  EXPECT_EQ(live[1][18], "NONE");
  EXPECT_EQ(live[1][23], "waiting for a fix, \"ortho\" pending");
  // Live seq 2 as first received; final seq 2 corrected by the trajectory update.
  EXPECT_EQ(live[2][2], "LOCALIZED");
  EXPECT_DOUBLE_EQ(std::stod(live[2][3]), 47.0);
  EXPECT_DOUBLE_EQ(std::stod(final_rows[2][3]), 47.0002);
  EXPECT_DOUBLE_EQ(std::stod(final_rows[2][6]), 1.0);   // qw
  EXPECT_DOUBLE_EQ(std::stod(final_rows[2][10]), 4.0);  // cov_ee
  EXPECT_DOUBLE_EQ(std::stod(final_rows[2][11]), 1.0);  // cov_en
  EXPECT_DOUBLE_EQ(std::stod(final_rows[2][13]), 9.0);  // cov_nn
  EXPECT_DOUBLE_EQ(std::stod(final_rows[2][15]), 16.0); // cov_uu
  EXPECT_DOUBLE_EQ(std::stod(final_rows[2][17]), 0.25); // metric_scale
  EXPECT_EQ(final_rows[2][18], "ORTHO");
  EXPECT_EQ(final_rows[2][20], "1");                    // acked
  EXPECT_EQ(final_rows[2][21], "1");                    // persisted
  EXPECT_DOUBLE_EQ(std::stod(final_rows[2][22]), 40.0); // latency_ms
  // Final seq 1 now PREDICTED with a position; seq 3 acked but not persisted.
  EXPECT_EQ(final_rows[1][2], "PREDICTED");
  EXPECT_DOUBLE_EQ(std::stod(final_rows[1][4]), 7.999);
  EXPECT_EQ(final_rows[1][22], "");
  EXPECT_EQ(final_rows[3][21], "0");
}

TEST(ResultsWriterTest, ObjectsCsvKeepsLatestPerTrack) {
  const auto rows = Rows(ObjectsCsv(Sample()));
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0], std::vector<std::string>(absl::StrSplit(kObjectsCsvHeader, ',')));
  EXPECT_EQ(rows[1][0], "9");
  EXPECT_EQ(rows[1][1], "car");
  EXPECT_DOUBLE_EQ(std::stod(rows[1][2]), 47.0005);
  EXPECT_EQ(rows[1][6], "4");
}

TEST(ResultsWriterTest, GeoJsonStructure) {
  std::string error;
  const std::optional<Json> g = JsonParser::Parse(ResultsGeoJson(Sample()), &error);
  ASSERT_TRUE(g.has_value()) << error;
  EXPECT_EQ((*g)["type"].string, "FeatureCollection");
  const std::vector<Json>& features = (*g)["features"].array;
  ASSERT_EQ(features.size(), 1u + 3u + 1u);  // line, 3 keyframes, 1 object
  const Json& line = features[0];
  EXPECT_EQ(line["type"].string, "Feature");
  EXPECT_EQ(line["geometry"]["type"].string, "LineString");
  const std::vector<Json>& coords = line["geometry"]["coordinates"].array;
  ASSERT_EQ(coords.size(), 3u);
  ASSERT_EQ(coords[0].array.size(), 3u);
  EXPECT_DOUBLE_EQ(coords[0].array[0].number, 7.999);   // lon first
  EXPECT_DOUBLE_EQ(coords[0].array[1].number, 46.999);  // then lat
  EXPECT_DOUBLE_EQ(coords[0].array[2].number, 499);     // then height
  for (int i = 1; i <= 3; ++i) {
    EXPECT_EQ(features[i]["geometry"]["type"].string, "Point");
    EXPECT_EQ(features[i]["properties"]["seq"].number, i);
    EXPECT_EQ(features[i]["properties"]["sigma_m"].type, Json::kNumber);
  }
  EXPECT_EQ(features[2]["properties"]["status"].string, "LOCALIZED");
  EXPECT_EQ(features[4]["properties"]["kind"].string, "object");
  EXPECT_EQ(features[4]["properties"]["track_id"].number, 9);
  EXPECT_EQ(features[4]["properties"]["class_name"].string, "car");
}

TEST(ResultsWriterTest, SummaryJson) {
  const FlightResults r = Sample();
  std::string error;
  const std::optional<Json> s = JsonParser::Parse(SummaryJson(r), &error);
  ASSERT_TRUE(s.has_value()) << error;
  EXPECT_EQ((*s)["session_id"].string, "s-1");
  EXPECT_EQ((*s)["keyframes_sent"].number, 3);
  EXPECT_EQ((*s)["acks"].number, 3);
  EXPECT_EQ((*s)["persisted"].number, 2);
  EXPECT_EQ((*s)["status_counts"]["PREDICTED"].number, 2);
  EXPECT_EQ((*s)["status_counts"]["LOCALIZED"].number, 1);
  ASSERT_EQ((*s)["errors"].array.size(), 1u);
  EXPECT_EQ((*s)["errors"].array[0].string, "seq 3: INVALID_ARGUMENT: bad \"jpeg\"");
  EXPECT_EQ((*s)["final_status"]["code"].string, "OK");
  EXPECT_EQ((*s)["latency_ms"]["median"].number, 50);
  EXPECT_EQ((*s)["latency_ms"]["p95"].number, 60);
  EXPECT_EQ((*s)["latency_ms"]["max"].number, 60);
  EXPECT_FALSE(r.AllPersisted());
}

TEST(ResultsWriterTest, EmptySessionIsStillValid) {
  FlightResults r;
  r.AddSent(1, 5.0);
  r.set_final_status(absl::UnavailableError("server went away"));
  const std::optional<Json> g = JsonParser::Parse(ResultsGeoJson(r));
  ASSERT_TRUE(g.has_value());
  EXPECT_TRUE((*g)["features"].array.empty());
  const std::optional<Json> s = JsonParser::Parse(SummaryJson(r));
  ASSERT_TRUE(s.has_value());
  EXPECT_EQ((*s)["status_counts"]["MISSING"].number, 1);
  EXPECT_EQ((*s)["final_status"]["code"].string, "UNAVAILABLE");
  EXPECT_EQ((*s)["final_status"]["message"].string, "server went away");
  EXPECT_EQ(Rows(PosesCsv(r, false)).size(), 1u);  // header only
}

TEST(ResultsWriterTest, WritesAllFiles) {
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) / "results_out/x";
  std::filesystem::remove_all(dir);
  ASSERT_TRUE(WriteResults(dir.string(), Sample()).ok());
  for (const char* name :
       {"poses_live.csv", "poses.csv", "objects.csv", "results.geojson", "summary.json"}) {
    std::ifstream in(dir / name);
    std::stringstream text;
    text << in.rdbuf();
    EXPECT_FALSE(text.str().empty()) << name;
  }
  std::filesystem::remove_all(dir.parent_path());
}

}  // namespace
}  // namespace geoloc
