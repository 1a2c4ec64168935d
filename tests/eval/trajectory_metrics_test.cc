// Trajectory metrics on the synthetic flight (see eval_test_util.h for the known offsets).
#include "tests/eval/trajectory_metrics.h"

#include <cmath>

#include <gtest/gtest.h>

#include "tests/eval/eval_test_util.h"

namespace geoloc::eval {
namespace {

using testing_util::kOrigin;

class TrajectoryMetricsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing_util::MakeTempDir("run");
    testing_util::WriteSyntheticFlight(dir_, "");
    testing_util::WriteSyntheticResults(dir_);
    auto truth = LoadGroundTruth(dir_ + "/groundtruth.csv");
    ASSERT_TRUE(truth.ok()) << truth.status();
    truth_ = *truth;
    auto poses = LoadPoses(dir_ + "/poses.csv");
    ASSERT_TRUE(poses.ok()) << poses.status();
    poses_ = *poses;
    auto vo = LoadVo(dir_ + "/vo.csv");
    ASSERT_TRUE(vo.ok()) << vo.status();
    vo_ = *vo;
  }
  std::string dir_;
  std::vector<TruthPose> truth_;
  std::vector<EstimatedPose> poses_;
  std::vector<VoSample> vo_;
  LocalFrame frame_{kOrigin};
};

TEST_F(TrajectoryMetricsTest, LoadsRowsAndStatus) {
  ASSERT_EQ(poses_.size(), 5u);
  EXPECT_EQ(poses_[4].status, PoseStatus::kNotInitialized);
  EXPECT_FALSE(poses_[4].position.has_value());
  EXPECT_FALSE(poses_[4].latency_ms.has_value());
  EXPECT_TRUE(poses_[0].covariance_enu.has_value());
  ASSERT_EQ(vo_.size(), 5u);
}

TEST_F(TrajectoryMetricsTest, PositionErrorsMatchHandComputedValues) {
  const TrajectoryMetrics m = EvaluateTrajectory("fused", truth_, poses_, frame_, nullptr);
  EXPECT_EQ(m.num_rows, 5u);
  // NOT_INITIALIZED counts in the fractions, not in the errors.
  EXPECT_EQ(m.status_counts.at("NOT_INITIALIZED"), 1u);
  EXPECT_DOUBLE_EQ(m.fraction_localized, 0.4);
  EXPECT_DOUBLE_EQ(m.fraction_with_position, 0.8);
  ASSERT_EQ(m.records.size(), 4u);
  EXPECT_EQ(m.all.horizontal_m.count, 4u);
  EXPECT_NEAR(m.all.horizontal_m.rmse, std::sqrt(12.5), 1e-6);  // errors 3, 4, 5, 0
  EXPECT_NEAR(m.all.horizontal_m.median, 3.5, 1e-6);
  EXPECT_NEAR(m.all.horizontal_m.p95, 4.85, 1e-6);
  EXPECT_NEAR(m.all.horizontal_m.max, 5.0, 1e-6);
  EXPECT_NEAR(m.all.vertical_abs_m.rmse, std::sqrt(5.0 / 4), 1e-6);  // 0, 0, 2, 1
  EXPECT_NEAR(m.all.vertical_signed_m.mean, 0.25, 1e-6);
  EXPECT_NEAR(m.localized.horizontal_m.rmse, std::sqrt(12.5), 1e-6);  // 3, 4
  EXPECT_NEAR(m.predicted.horizontal_m.rmse, std::sqrt(12.5), 1e-6);  // 5, 0
  EXPECT_NEAR(m.records[1].distance_flown_m, 10.0, 1e-6);
  EXPECT_NEAR(m.records[2].horizontal_m, 5.0, 1e-6);
}

TEST_F(TrajectoryMetricsTest, HeadingErrorMatchesOffsets) {
  const TrajectoryMetrics m = EvaluateTrajectory("fused", truth_, poses_, frame_, nullptr);
  EXPECT_NEAR(*m.records[0].heading_error_deg, 2.0, 1e-6);
  EXPECT_NEAR(*m.records[1].heading_error_deg, -4.0, 1e-6);
  EXPECT_EQ(m.all.heading_abs_deg.count, 4u);  // 2, 4, 0, 6
  EXPECT_NEAR(m.all.heading_abs_deg.rmse, std::sqrt(14.0), 1e-6);
  EXPECT_NEAR(m.all.heading_abs_deg.median, 3.0, 1e-6);
  EXPECT_NEAR(m.all.heading_abs_deg.max, 6.0, 1e-6);
  EXPECT_EQ(m.heading_image_up_count, 0u);
}

TEST_F(TrajectoryMetricsTest, TrueScaleAndScaleError) {
  std::string note;
  auto scale = ComputeTrueScale(truth_, vo_, frame_, 10, &note);
  ASSERT_TRUE(scale.has_value()) << note;
  EXPECT_NEAR(scale->global_scale, 2.0, 1e-6);
  EXPECT_EQ(scale->pairs_used, 4u);
  EXPECT_NEAR(scale->local_scale_by_seq.at(0), 2.0, 1e-6);
  const TrajectoryMetrics m = EvaluateTrajectory("fused", truth_, poses_, frame_, &*scale);
  EXPECT_NEAR(*m.records[0].scale_error_pct, 10.0, 1e-6);  // 2.2 vs 2
  EXPECT_NEAR(*m.records[1].scale_error_pct, -5.0, 1e-6);  // 1.9 vs 2
  EXPECT_EQ(m.all.scale_abs_pct.count, 2u);
  EXPECT_NEAR(m.all.scale_abs_pct.rmse, std::sqrt(62.5), 1e-6);
  EXPECT_NEAR(m.all.scale_signed_pct.mean, 2.5, 1e-6);
}

TEST_F(TrajectoryMetricsTest, TrueScaleKeepsSegmentsApartAndRejectsGlitches) {
  // Segment 0 at 2 m/unit, segment 1 (after a reset, new origin) at 4 m/unit.
  std::vector<TruthPose> truth;
  std::vector<VoSample> vo;
  for (int i = 0; i < 12; ++i) {
    TruthPose p;
    p.seq = i;
    p.t = i;
    p.position = frame_.ToGeodetic(Eigen::Vector3d(10.0 * i, 0, 50));
    truth.push_back(p);
    const int segment = i < 6 ? 0 : 1;
    const double units = segment == 0 ? 5.0 * i : 1000 + 2.5 * i;
    vo.push_back({double(i), Eigen::Vector3d(units, 0, 0), segment});
  }
  vo[3].position.x() += 40;  // glitch: pairs 2-3 and 3-4 rejected
  std::string note;
  auto scale = ComputeTrueScale(truth, vo, frame_, 2, &note);
  ASSERT_TRUE(scale.has_value()) << note;
  EXPECT_NEAR(scale->local_scale_by_seq.at(0), 2.0, 1e-9);
  EXPECT_NEAR(scale->local_scale_by_seq.at(10), 4.0, 1e-9);
  EXPECT_EQ(scale->pairs_used, 3u + 5u);  // 5 pairs in segment 0 less 2 glitches, 5 in segment 1
}

TEST_F(TrajectoryMetricsTest, ReadsSimulatorVoFormatWithSegments) {
  testing_util::WriteFile(
      dir_ + "/vo_sim.csv",
      "# t tx ty tz qx qy qz qw segment  (vo_from_cam, TUM order; arbitrary scale)\n"
      "0.000 1.0 2.0 3.0 0 0 0 1 0\n0.100 1.5 2.0 3.0 0 0 0 1 2\n");
  auto vo = LoadVo(dir_ + "/vo_sim.csv");
  ASSERT_TRUE(vo.ok()) << vo.status();
  ASSERT_EQ(vo->size(), 2u);
  EXPECT_DOUBLE_EQ((*vo)[1].t, 0.1);
  EXPECT_DOUBLE_EQ((*vo)[1].position.x(), 1.5);
  EXPECT_EQ((*vo)[0].segment, 0);
  EXPECT_EQ((*vo)[1].segment, 2);
}

TEST_F(TrajectoryMetricsTest, TooLittleVoIsReported) {
  std::string note;
  EXPECT_FALSE(ComputeTrueScale(truth_, {}, frame_, 10, &note).has_value());
  EXPECT_FALSE(note.empty());
}

TEST_F(TrajectoryMetricsTest, LatencyStats) {
  const ErrorStats l = LatencyStats(poses_);  // 100, 200, 300, 400 (NOT_INITIALIZED empty)
  EXPECT_EQ(l.count, 4u);
  EXPECT_NEAR(l.median, 250, 1e-9);
  EXPECT_NEAR(l.p95, 385, 1e-9);
  EXPECT_NEAR(l.max, 400, 1e-9);
}

TEST_F(TrajectoryMetricsTest, RowsWithoutTruthAreNotScored) {
  std::vector<EstimatedPose> extra = poses_;
  extra.push_back(poses_[0]);
  extra.back().seq = 99;
  const TrajectoryMetrics m = EvaluateTrajectory("fused", truth_, extra, frame_, nullptr);
  EXPECT_EQ(m.num_without_truth, 1u);
  EXPECT_EQ(m.records.size(), 4u);
  const Json j = TrajectoryMetricsToJson(m);
  EXPECT_EQ(j.at("rows").get<double>(), 6);
  EXPECT_TRUE(j.at("all").at("scale_abs_pct").contains("note"));  // n/a, not 0
}

}  // namespace
}  // namespace geoloc::eval
