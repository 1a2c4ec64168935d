// Object metrics: matching, errors against hand-computed values, DBSCAN spread (seed 001).
#include "tests/eval/object_metrics.h"

#include <cmath>

#include <gtest/gtest.h>

#include "tests/eval/eval_test_util.h"

namespace geoloc::eval {
namespace {

using testing_util::kOrigin;

class ObjectMetricsTest : public ::testing::Test {
 protected:
  GeodeticPoint At(double e, double n, double u = 0) const { return frame_.ToGeodetic({e, n, u}); }
  LocalFrame frame_{kOrigin};
};

TEST_F(ObjectMetricsTest, MatchesByIdThenNearestAndScoresStaticObjects) {
  const std::vector<TruthObject> truth = {{"1", "car", At(0, 0), false},
                                          {"2", "car", At(50, 0), false},
                                          {"3", "truck", At(100, 0), false},
                                          {"4", "car", At(0, 100), true}};
  const std::vector<TruthTrackSample> tracks = {{0, "4", At(0, 100)}, {10, "4", At(0, 200)}};
  const std::vector<EstimatedObject> est = {
      {"1", "car", At(1, 0, 0.5), 0.8, 12},                 // 1 m off
      {"2", "car", At(50, 2), std::nullopt, std::nullopt},  // 2 m off
      {"x7", "truck", At(104, 3), 1.0, 3},                  // nearest truck, 5 m off
      {"4", "car", At(3, 150), 2.0, 20},                    // moving: scored against its track
      {"x9", "car", At(500, 500), 1.0, 2}};                 // false track
  const ObjectMetrics m = EvaluateObjects(&truth, &tracks, &est, nullptr, {}, frame_);
  ASSERT_EQ(m.rows.size(), 5u);
  EXPECT_EQ(m.rows[0].matched_by, "track_id");
  EXPECT_NEAR(m.rows[0].horizontal_m, 1.0, 1e-6);
  EXPECT_NEAR(m.rows[0].vertical_m, 0.5, 1e-6);
  EXPECT_EQ(m.rows[2].matched_by, "nearest");
  EXPECT_EQ(m.rows[2].truth_track_id, "3");
  EXPECT_NEAR(m.rows[2].horizontal_m, 5.0, 1e-6);
  EXPECT_TRUE(m.rows[3].moving);
  EXPECT_EQ(m.rows[4].matched_by, "none");
  EXPECT_EQ(m.unmatched_estimates, 1u);
  EXPECT_EQ(m.truth_static, 3u);
  // Static objects: 1, 2, 5 -> mean 8/3, population std sqrt(((5/3)^2+(2/3)^2+(7/3)^2)/3).
  EXPECT_EQ(m.static_horizontal_m.count, 3u);
  EXPECT_NEAR(m.static_horizontal_m.mean, 8.0 / 3, 1e-6);
  EXPECT_NEAR(m.static_horizontal_m.std, std::sqrt((25.0 + 4 + 49) / 27), 1e-6);
  EXPECT_NEAR(m.static_horizontal_m.p95, 2 + 0.9 * 3, 1e-6);
  EXPECT_EQ(m.all_horizontal_m.count, 4u);  // + the moving one (track has only two samples)
}

TEST_F(ObjectMetricsTest, DbscanFindsClusterAndNoise) {
  const std::vector<Eigen::Vector2d> pts = {{0, 0}, {1, 0}, {-1, 0}, {0, 1}, {0, -1}, {50, 0}};
  const std::vector<int> labels = Dbscan(pts, 4.48, 5);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(labels[i], 0);
  EXPECT_EQ(labels[5], -1);
}

TEST_F(ObjectMetricsTest, SpreadAboutClusterCentreAndPerFrameError) {
  std::vector<TruthPose> poses(6);
  for (int i = 0; i < 6; ++i) {
    poses[i].seq = i;
    poses[i].t = i;
  }
  const std::vector<TruthObject> truth = {{"7", "car", At(0, 0), false}};
  std::vector<ObjectObservation> obs;
  const Eigen::Vector2d offsets[6] = {{0, 0}, {1, 0}, {-1, 0}, {0, 1}, {0, -1}, {50, 0}};
  for (int i = 0; i < 6; ++i) obs.push_back({i, "7", At(offsets[i].x(), offsets[i].y())});
  obs.push_back({0, "8", At(10, 10)});  // seen once: no spread row
  const ObjectMetrics m = EvaluateObjects(&truth, nullptr, nullptr, &obs, poses, frame_);
  ASSERT_EQ(m.spread.size(), 1u);
  EXPECT_EQ(m.spread[0].observations, 6u);
  EXPECT_EQ(m.spread[0].in_cluster, 5u);                // the 50 m outlier is removed
  EXPECT_NEAR(m.spread[0].distance_m.mean, 0.8, 1e-6);  // 0, 1, 1, 1, 1
  EXPECT_NEAR(m.spread[0].distance_m.std, 0.4, 1e-6);
  EXPECT_NEAR(m.spread_all_m.mean, 0.8, 1e-6);
  // Per-frame error vs the static truth: 0, 1, 1, 1, 1, 50.
  EXPECT_EQ(m.observation_horizontal_m.count, 6u);
  EXPECT_NEAR(m.observation_horizontal_m.max, 50, 1e-6);
  EXPECT_EQ(m.static_horizontal_m.count, 0u);  // no objects.csv
  const Json j = ObjectMetricsToJson(m, true, false, true);
  EXPECT_EQ(j.at("static_horizontal_m").at("note").get<std::string>(),
            "n/a (no objects.csv in results)");
}

TEST_F(ObjectMetricsTest, MovingObjectPerFrameErrorUsesTrackAtFrameTime) {
  std::vector<TruthPose> poses(2);
  poses[0].seq = 10;
  poses[0].t = 5;
  poses[1].seq = 11;
  poses[1].t = 7.5;
  const std::vector<TruthObject> truth = {{"4", "car", At(0, 0), true}};
  const std::vector<TruthTrackSample> tracks = {{0, "4", At(0, 0)}, {10, "4", At(100, 0)}};
  const std::vector<ObjectObservation> obs = {{10, "4", At(50, 1)}, {11, "4", At(75, 0)}};
  const ObjectMetrics m = EvaluateObjects(&truth, &tracks, nullptr, &obs, poses, frame_);
  EXPECT_EQ(m.observation_horizontal_m.count, 2u);
  EXPECT_NEAR(m.observation_horizontal_m.max, 1.0, 1e-6);
  EXPECT_NEAR(m.observation_horizontal_m.min, 0.0, 1e-6);
}

}  // namespace
}  // namespace geoloc::eval
