// Marker metrics in seed 002's Table 4 layout against hand-computed values.
#include "tests/eval/marker_metrics.h"

#include <cmath>

#include <gtest/gtest.h>

#include "tests/eval/eval_test_util.h"

namespace geoloc::eval {
namespace {

TEST(MarkerMetricsTest, Table4Values) {
  const LocalFrame frame(testing_util::kOrigin);
  auto at = [&](double e, double n, double u) { return frame.ToGeodetic({e, n, u}); };
  const std::vector<TruthMarker> truth = {{1, "DICT_4X4_50", 0.5, at(0, 0, 0)},
                                          {2, "DICT_4X4_50", 0.5, at(0, 16, 0)},
                                          {3, "DICT_4X4_50", 0.5, at(30, 0, 0)}};
  const std::vector<EstimatedMarker> est = {
      {1, at(0.1, -0.2, 0.05)}, {2, at(0.3, 16.4, -0.05)}, {42, at(0, 0, 0)}};
  const MarkerMetrics m = EvaluateMarkers(truth, est, frame);
  ASSERT_EQ(m.rows.size(), 2u);
  EXPECT_EQ(m.unmatched_estimates, 1u);
  EXPECT_EQ(*m.origin_marker_id, 1);
  EXPECT_NEAR(m.x_abs_m.mean, 0.2, 1e-6);
  EXPECT_NEAR(m.x_abs_m.std, 0.1, 1e-6);
  EXPECT_NEAR(m.x_abs_m.rmse, std::sqrt(0.05), 1e-6);
  EXPECT_NEAR(m.y_abs_m.rmse, std::sqrt(0.10), 1e-6);
  EXPECT_NEAR(m.z_abs_m.mean, 0.05, 1e-6);
  EXPECT_NEAR(m.rmse_xy_m, std::sqrt(0.15), 1e-6);
  ASSERT_EQ(m.distance_abs_m.count, 1u);
  EXPECT_NEAR(m.distance_abs_m.mean, std::sqrt(0.04 + 16.6 * 16.6 + 0.01) - 16.0, 1e-6);
  const Json j = MarkerMetricsToJson(m);
  EXPECT_NEAR(j.at("rmse_xy_m").get<double>(), std::sqrt(0.15), 1e-6);
}

TEST(MarkerMetricsTest, NoMatchesGiveNoRows) {
  const LocalFrame frame(testing_util::kOrigin);
  const MarkerMetrics m = EvaluateMarkers({}, {{5, testing_util::kOrigin}}, frame);
  EXPECT_TRUE(m.rows.empty());
  EXPECT_EQ(m.x_abs_m.count, 0u);
  EXPECT_TRUE(MarkerMetricsToJson(m).at("rmse_xy_m").is_null());
}

}  // namespace
}  // namespace geoloc::eval
