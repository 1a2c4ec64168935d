// Precision/recall and recall at 100 % precision on known lists.
#include "tests/eval/place_recognition_metrics.h"

#include <gtest/gtest.h>

namespace geoloc::eval {
namespace {

TEST(PlaceRecognitionMetricsTest, KnownList) {
  const std::vector<PlaceRecognitionRow> rows = {
      {1, "sv_10", 0.9, true}, {2, "sv_11", 0.8, true}, {3, "sv_40", 0.7, false},
      {4, "sv_13", 0.6, true}, {5, "", 0.0, false},  // query 5 got no answer
      {1, "sv_99", 0.3, false}};                     // weaker candidate of query 1: ignored
  const PlaceRecognitionMetrics m = EvaluatePlaceRecognition(rows);
  EXPECT_EQ(m.queries, 5u);
  EXPECT_EQ(m.answered, 4u);
  EXPECT_EQ(m.correct, 3u);
  EXPECT_DOUBLE_EQ(m.precision_all, 0.75);
  EXPECT_DOUBLE_EQ(m.recall_all, 0.6);
  EXPECT_DOUBLE_EQ(m.recall_at_full_precision, 0.4);  // queries 1, 2 before the first wrong
  EXPECT_DOUBLE_EQ(m.threshold_at_full_precision, 0.8);
  EXPECT_NEAR(m.average_precision, 0.2 + 0.2 + 0.2 * 0.75, 1e-12);
  ASSERT_EQ(m.curve.size(), 4u);
  EXPECT_NEAR(m.curve[2].precision, 2.0 / 3, 1e-12);
}

TEST(PlaceRecognitionMetricsTest, WrongTopAnswerGivesZeroRecallAtFullPrecision) {
  const PlaceRecognitionMetrics m =
      EvaluatePlaceRecognition({{1, "a", 0.95, false}, {2, "b", 0.5, true}});
  EXPECT_DOUBLE_EQ(m.recall_at_full_precision, 0.0);
  EXPECT_DOUBLE_EQ(m.recall_all, 0.5);
}

TEST(PlaceRecognitionMetricsTest, TiedScoresAreOneThreshold) {
  // A tie between a right and a wrong answer cannot be split by a threshold.
  const PlaceRecognitionMetrics m = EvaluatePlaceRecognition(
      {{1, "a", 0.9, true}, {2, "b", 0.7, true}, {3, "c", 0.7, false}, {4, "d", 0.2, true}});
  EXPECT_DOUBLE_EQ(m.recall_at_full_precision, 0.25);
  EXPECT_EQ(m.curve.size(), 3u);
}

TEST(PlaceRecognitionMetricsTest, EmptyInput) {
  const PlaceRecognitionMetrics m = EvaluatePlaceRecognition({});
  EXPECT_EQ(m.queries, 0u);
  EXPECT_DOUBLE_EQ(m.recall_at_full_precision, 0.0);
}

}  // namespace
}  // namespace geoloc::eval
