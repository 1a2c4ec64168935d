// End to end on synthetic truth/results directories: every output written, metrics.json
// carries the hand-computed values, optional inputs may be absent, eval.geojson parses.
#include "tests/eval/evaluator.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "tests/eval/eval_test_util.h"
#include "tests/eval/geojson_writer.h"
#include "tests/eval/report.h"

namespace geoloc::eval {
namespace {

namespace fs = std::filesystem;
using testing_util::kOrigin;
using testing_util::WriteFile;

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class EvaluatorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    flight_ = testing_util::MakeTempDir("flight");
    world_ = testing_util::MakeTempDir("world");
    results_ = testing_util::MakeTempDir("results");
  }
  // Optional inputs on top of the basic flight: objects, markers, place recognition.
  void WriteOptionalInputs() {
    const LocalFrame frame(kOrigin);
    auto cells = [&](double e, double n) {
      return testing_util::GeoCells(frame.ToGeodetic({e, n, 0}));
    };
    WriteFile(flight_ + "/objects_truth.csv",
              "track_id,class_name,latitude_deg,longitude_deg,height_m,east_m,north_m,up_m,moving\n"
              "1,car," +
                  cells(10, 5) + ",10,5,0,0\n2,car," + cells(30, -5) + ",30,-5,0,0\n");
    WriteFile(results_ + "/objects.csv",
              "track_id,class_name,latitude_deg,longitude_deg,height_m,sigma_m,observation_count\n"
              "1,car," +
                  cells(11, 5) + ",0.5,4\n2,car," + cells(30, -3) + ",0.7,6\n");
    WriteFile(world_ + "/markers.csv",
              "dictionary,marker_id,size_m,latitude_deg,longitude_deg,height_m,qw,qx,qy,qz\n"
              "DICT_4X4_50,0,0.5," +
                  cells(0, 0) + ",1,0,0,0\nDICT_4X4_50,1,0.5," + cells(0, 16) + ",1,0,0,0\n");
    WriteFile(results_ + "/markers.csv", "marker_id,latitude_deg,longitude_deg,height_m\n0," +
                                             cells(0.2, 0) + "\n1," + cells(0, 16.3) + "\n");
    WriteFile(results_ + "/place_recognition.csv",
              "seq,reference,score,correct\n0,sv1,0.9,1\n1,sv2,0.5,0\n2,sv3,0.4,1\n");
  }
  std::string flight_, world_, results_;
};

TEST_F(EvaluatorTest, WritesAllOutputsWithKnownMetrics) {
  testing_util::WriteSyntheticFlight(flight_, world_);
  testing_util::WriteSyntheticResults(results_);
  WriteOptionalInputs();
  EvalOptions options{flight_, results_, "", ""};
  auto result = RunEvaluation(options);
  ASSERT_TRUE(result.ok()) << result.status();
  const std::string out = results_ + "/eval";
  for (const char* f :
       {"metrics.json", "report.md", "trajectory.png", "error_over_distance.png", "eval.geojson"}) {
    EXPECT_TRUE(fs::is_regular_file(out + "/" + f)) << f;
  }
  EXPECT_EQ(result->inputs.origin_source, "world.json origin");
  auto metrics = ReadJsonFile(out + "/metrics.json");
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  const Json& fused = metrics->at("trajectory").at("fused");
  ASSERT_TRUE(fused.is_object());
  EXPECT_NEAR(fused.at("fraction_localized").get<double>(), 0.4, 1e-9);
  EXPECT_NEAR(fused.at("all").at("horizontal_m").at("rmse").get<double>(), std::sqrt(12.5), 1e-6);
  EXPECT_NEAR(fused.at("all").at("heading_abs_deg").at("rmse").get<double>(), std::sqrt(14.0),
              1e-6);
  EXPECT_NEAR(fused.at("all").at("scale_abs_pct").at("rmse").get<double>(), std::sqrt(62.5), 1e-6);
  EXPECT_NEAR(metrics->at("true_vo_scale").at("global_m_per_vo_unit").get<double>(), 2.0, 1e-6);
  EXPECT_NEAR(metrics->at("latency_ms").at("median").get<double>(), 250, 1e-9);
  const Json& objects = metrics->at("objects");
  EXPECT_NEAR(objects.at("static_horizontal_m").at("mean").get<double>(), 1.5, 1e-6);  // 1, 2
  EXPECT_NEAR(metrics->at("markers").at("rmse_xy_m").get<double>(), std::sqrt((0.04 + 0.09) / 2),
              1e-6);
  EXPECT_NEAR(metrics->at("place_recognition").at("recall_at_100_precision").get<double>(), 1.0 / 3,
              1e-9);
  // The pictures: expected sizes and real content.
  const cv::Mat map = cv::imread(out + "/trajectory.png");
  ASSERT_FALSE(map.empty());
  EXPECT_EQ(std::max(map.cols, map.rows), 1400);
  const cv::Mat err = cv::imread(out + "/error_over_distance.png");
  EXPECT_EQ(err.cols, 1200);
  EXPECT_EQ(err.rows, 600);
  // The report: Markdown tables and the seed 002 layout.
  const std::string md = ReadAll(out + "/report.md");
  EXPECT_NE(md.find("| Target marker | X Error | Y Error | Z Error | Distance Error |"),
            std::string::npos);
  EXPECT_NE(md.find("| fused | all | 4 | 3.54 |"), std::string::npos) << md;
  const std::string summary = BuildSummaryText(*result);
  EXPECT_NE(summary.find("horizontal error RMSE 3.54 m"), std::string::npos) << summary;
}

TEST_F(EvaluatorTest, GeoJsonParsesWithExpectedFeatures) {
  testing_util::WriteSyntheticFlight(flight_, world_);
  testing_util::WriteSyntheticResults(results_);
  WriteOptionalInputs();
  auto result = RunEvaluation({flight_, results_, "", ""});
  ASSERT_TRUE(result.ok()) << result.status();
  auto geojson = ReadJsonFile(results_ + "/eval/eval.geojson");
  ASSERT_TRUE(geojson.ok()) << geojson.status();
  EXPECT_EQ(geojson->at("type").get<std::string>(), "FeatureCollection");
  std::map<std::string, int> kinds;
  for (const Json& f : geojson->at("features")) {
    ASSERT_EQ(f.at("type").get<std::string>(), "Feature");
    const Json& geometry = f.at("geometry");
    ASSERT_TRUE(geometry.is_object());
    const std::string type = geometry.at("type").get<std::string>();
    const Json& coords = geometry.at("coordinates");
    const Json& first = type == "Point" ? coords : coords.front();
    ASSERT_EQ(first.size(), 3u);
    EXPECT_NEAR(first[0].get<double>(), kOrigin.longitude_deg, 0.01);  // lon first
    EXPECT_NEAR(first[1].get<double>(), kOrigin.latitude_deg, 0.01);
    ++kinds[f.at("properties").at("kind").get<std::string>()];
  }
  EXPECT_EQ(kinds["truth_trajectory"], 1);
  EXPECT_EQ(kinds["estimated_trajectory"], 1);
  EXPECT_EQ(kinds["estimated_pose"], 4);  // NOT_INITIALIZED has no position
  EXPECT_EQ(kinds["live_pose"], 4);
  EXPECT_EQ(kinds["truth_object"], 2);
  EXPECT_EQ(kinds["estimated_object"], 2);
  EXPECT_EQ(kinds["truth_marker"], 2);
  EXPECT_EQ(kinds["estimated_marker"], 2);
}

TEST_F(EvaluatorTest, MissingOptionalFilesAreNotedNotZero) {
  testing_util::WriteSyntheticFlight(flight_, "");  // no flight.json, no world
  fs::remove(flight_ + "/vo.csv");
  testing_util::WriteSyntheticResults(results_);
  fs::remove(results_ + "/poses_live.csv");
  const std::string out = testing_util::MakeTempDir("out");
  auto result = RunEvaluation({flight_, results_, out, ""});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_FALSE(result->live.has_value());
  EXPECT_FALSE(result->objects.has_value());
  EXPECT_NE(result->inputs.origin_source.find("first ground-truth pose"), std::string::npos);
  auto metrics = ReadJsonFile(out + "/metrics.json");
  ASSERT_TRUE(metrics.ok());
  EXPECT_FALSE(metrics->at("objects").at("available").get<bool>());
  EXPECT_EQ(metrics->at("markers").at("note").get<std::string>(),
            "n/a (no markers.csv in results)");
  EXPECT_EQ(metrics->at("true_vo_scale").at("note").get<std::string>(),
            "n/a (no vo.csv in the flight directory)");
  EXPECT_TRUE(metrics->at("trajectory").at("live").contains("note"));
  EXPECT_TRUE(metrics->at("trajectory").at("fused").at("all").at("scale_abs_pct").contains("note"));
  // Errors are still right with the fallback origin (origin = first truth pose).
  EXPECT_NEAR(
      metrics->at("trajectory").at("fused").at("all").at("horizontal_m").at("rmse").get<double>(),
      std::sqrt(12.5), 1e-4);
  EXPECT_NEAR(metrics->at("latency_ms").at("median").get<double>(), 250, 1e-9);  // from poses.csv
  const std::string md = ReadAll(out + "/report.md");
  EXPECT_NE(md.find("n/a (no objects.csv in results)"), std::string::npos);
  EXPECT_NE(md.find("poses_live.csv not found"), std::string::npos);
  EXPECT_TRUE(fs::is_regular_file(out + "/trajectory.png"));
}

TEST_F(EvaluatorTest, EmptyResultsDirectoryStillReports) {
  testing_util::WriteSyntheticFlight(flight_, world_);
  auto result = RunEvaluation({flight_, results_, "", ""});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_FALSE(result->fused.has_value());
  EXPECT_NE(BuildSummaryText(*result).find("n/a (no poses.csv)"), std::string::npos);
}

TEST_F(EvaluatorTest, RequiredInputsAreChecked) {
  EXPECT_EQ(RunEvaluation({flight_, results_, "", ""}).status().code(),
            absl::StatusCode::kNotFound);
  testing_util::WriteSyntheticFlight(flight_, "");
  EXPECT_EQ(RunEvaluation({flight_, results_ + "/nope", "", ""}).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(RunEvaluation({"", results_, "", ""}).status().code(),
            absl::StatusCode::kInvalidArgument);
  WriteFile(flight_ + "/groundtruth.csv", "t,seq\n0,0\n");
  EXPECT_EQ(RunEvaluation({flight_, results_, "", ""}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace geoloc::eval
