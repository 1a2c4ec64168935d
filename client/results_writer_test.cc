// Results writer: builds a session's results from FlightUpdates, then parses the CSV,
// GeoJSON and JSON back and checks columns, values and structure.
#include "client/results_writer.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/str_split.h"
#include "client/json_test_util.h"
#include "common/util/csv.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

using ::geoloc::testing::ParseStrictJson;
using Json = nlohmann::json;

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

// Records of a CSV text read back with the project's RFC 4180 reader.
std::vector<std::vector<std::string>> Rows(const std::string& csv) {
  absl::StatusOr<std::vector<CsvRecord>> records = ParseCsvRecords(csv, "test.csv");
  EXPECT_TRUE(records.ok()) << records.status();
  std::vector<std::vector<std::string>> rows;
  if (records.ok()) {
    for (CsvRecord& r : *records) rows.push_back(std::move(r.fields));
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
  const std::optional<Json> g = ParseStrictJson(ResultsGeoJson(Sample()), &error);
  ASSERT_TRUE(g.has_value()) << error;
  EXPECT_EQ(g->at("type"), "FeatureCollection");
  const Json& features = g->at("features");
  ASSERT_EQ(features.size(), 1u + 3u + 1u);  // line, 3 keyframes, 1 object
  const Json& line = features[0];
  EXPECT_EQ(line.at("type"), "Feature");
  EXPECT_EQ(line.at("geometry").at("type"), "LineString");
  const Json& coords = line.at("geometry").at("coordinates");
  ASSERT_EQ(coords.size(), 3u);
  ASSERT_EQ(coords[0].size(), 3u);
  EXPECT_DOUBLE_EQ(coords[0][0].get<double>(), 7.999);   // lon first
  EXPECT_DOUBLE_EQ(coords[0][1].get<double>(), 46.999);  // then lat
  EXPECT_DOUBLE_EQ(coords[0][2].get<double>(), 499);     // then height
  for (size_t i = 1; i <= 3; ++i) {
    EXPECT_EQ(features[i].at("geometry").at("type"), "Point");
    EXPECT_EQ(features[i].at("properties").at("seq"), i);
    EXPECT_TRUE(features[i].at("properties").at("sigma_m").is_number());
  }
  EXPECT_EQ(features[2].at("properties").at("status"), "LOCALIZED");
  EXPECT_EQ(features[4].at("properties").at("kind"), "object");
  EXPECT_EQ(features[4].at("properties").at("track_id"), 9);
  EXPECT_EQ(features[4].at("properties").at("class_name"), "car");
}

TEST(ResultsWriterTest, GeoJsonKeepsFullPrecisionAndEscapes) {
  FlightResults r;
  v1::FlightUpdate u;
  // 1e-9 deg is 0.1 mm; the written coordinate must round-trip to the bit.
  const double lat = 47.123456789123, lon = 8.000000001;
  *u.mutable_pose() = Pose(1, v1::POSE_STATUS_LOCALIZED, lat, lon, 512.125);
  r.Apply(u);
  u.Clear();
  u.mutable_object()->set_track_id(3);
  u.mutable_object()->set_class_name("van \"blue\"\\\n\t\x01");
  u.mutable_object()->mutable_position()->set_latitude_deg(lat + 1e-9);
  u.mutable_object()->mutable_position()->set_longitude_deg(lon);
  u.mutable_object()->set_sigma_m(std::nan(""));
  r.Apply(u);
  std::string error;
  const std::optional<Json> g = ParseStrictJson(ResultsGeoJson(r), &error);
  ASSERT_TRUE(g.has_value()) << error;
  const Json& features = g->at("features");
  ASSERT_EQ(features.size(), 2u);
  const Json& point = features[0].at("geometry").at("coordinates");
  EXPECT_EQ(point[0].get<double>(), lon);
  EXPECT_EQ(point[1].get<double>(), lat);
  EXPECT_EQ(point[2].get<double>(), 512.125);
  const Json& object = features[1];
  EXPECT_EQ(object.at("geometry").at("coordinates")[1].get<double>(), lat + 1e-9);
  EXPECT_EQ(object.at("properties").at("class_name"), "van \"blue\"\\\n\t\x01");
  EXPECT_TRUE(object.at("properties").at("sigma_m").is_null());  // NaN has no JSON form
  // The CSV carries the same object name intact, quoted where needed.
  const auto rows = Rows(ObjectsCsv(r));
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[1][1], "van \"blue\"\\\n\t\x01");
  EXPECT_EQ(rows[1][5], "");  // NaN sigma: no value
}

TEST(ResultsWriterTest, SummaryJson) {
  const FlightResults r = Sample();
  std::string error;
  const std::optional<Json> s = ParseStrictJson(SummaryJson(r), &error);
  ASSERT_TRUE(s.has_value()) << error;
  EXPECT_EQ(s->at("session_id"), "s-1");
  EXPECT_EQ(s->at("keyframes_sent"), 3);
  EXPECT_EQ(s->at("acks"), 3);
  EXPECT_EQ(s->at("persisted"), 2);
  EXPECT_EQ(s->at("status_counts").at("PREDICTED"), 2);
  EXPECT_EQ(s->at("status_counts").at("LOCALIZED"), 1);
  ASSERT_EQ(s->at("errors").size(), 1u);
  EXPECT_EQ(s->at("errors")[0], "seq 3: INVALID_ARGUMENT: bad \"jpeg\"");
  EXPECT_EQ(s->at("final_status").at("code"), "OK");
  EXPECT_EQ(s->at("latency_ms").at("median"), 50);
  EXPECT_EQ(s->at("latency_ms").at("p95"), 60);
  EXPECT_EQ(s->at("latency_ms").at("max"), 60);
  EXPECT_FALSE(r.AllPersisted());
}

TEST(ResultsWriterTest, EmptySessionIsStillValid) {
  FlightResults r;
  r.AddSent(1, 5.0);
  r.set_final_status(absl::UnavailableError("server went away"));
  const std::optional<Json> g = ParseStrictJson(ResultsGeoJson(r));
  ASSERT_TRUE(g.has_value());
  EXPECT_TRUE(g->at("features").empty());
  const std::optional<Json> s = ParseStrictJson(SummaryJson(r));
  ASSERT_TRUE(s.has_value());
  EXPECT_EQ(s->at("status_counts").at("MISSING"), 1);
  EXPECT_EQ(s->at("final_status").at("code"), "UNAVAILABLE");
  EXPECT_EQ(s->at("final_status").at("message"), "server went away");
  EXPECT_EQ(s->at("latency_ms").at("count"), 0);
  // The sent keyframe without an answer keeps its row: MISSING, not acked.
  const auto rows = Rows(PosesCsv(r, false));
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[1][0], "1");
  EXPECT_EQ(rows[1][2], "MISSING");
  EXPECT_EQ(rows[1][3], "");
  EXPECT_EQ(rows[1][20], "0");
  EXPECT_EQ(rows[1][23], "no pose received for this keyframe");
}

TEST(ResultsWriterTest, StoredKeyframeWithoutAPoseIsListedAcked) {
  // A resumed session acks what the server stored before it died (last_persisted_seq); the
  // pose of such a keyframe may never come. It is listed, acked and persisted, in both files.
  FlightResults r;
  r.AddSent(1, 5.0);
  r.AddSent(2, 6.0);
  for (uint64_t seq : {1, 2}) {
    v1::FlightUpdate ack;
    ack.mutable_ack()->set_seq(seq);
    ack.mutable_ack()->set_persisted(true);
    r.Apply(ack);
  }
  v1::FlightUpdate u;
  *u.mutable_pose() = Pose(2, v1::POSE_STATUS_LOCALIZED, 47.0, 8.0, 500.0);
  r.Apply(u);
  for (bool live : {true, false}) {
    const auto rows = Rows(PosesCsv(r, live));
    ASSERT_EQ(rows.size(), 3u);
    EXPECT_EQ(rows[1][2], "MISSING");
    EXPECT_EQ(rows[1][20], "1");
    EXPECT_EQ(rows[1][21], "1");
    EXPECT_EQ(rows[1][23], "no pose received for this keyframe (it is stored)");
    EXPECT_EQ(rows[2][2], "LOCALIZED");
  }
}

TEST(ResultsWriterTest, StrictParserRejectsDuplicateKeysAndGarbage) {
  std::string error;
  EXPECT_FALSE(ParseStrictJson("{\"a\": 1, \"b\": {\"a\": 2}, \"a\": 3}", &error).has_value());
  EXPECT_EQ(error, "duplicate key 'a'");
  EXPECT_TRUE(ParseStrictJson("{\"a\": 1, \"b\": {\"a\": 2}}").has_value());
  EXPECT_FALSE(ParseStrictJson("{\"a\": 1} x").has_value());
  EXPECT_FALSE(ParseStrictJson("[1, 2,]").has_value());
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
