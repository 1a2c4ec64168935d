// LatencyStats: median, nearest-rank p95 and max on hand-checked samples.
#include "client/latency_stats.h"

#include "gtest/gtest.h"

namespace geoloc {
namespace {

TEST(LatencyStatsTest, EmptyIsZero) {
  LatencyStats s;
  EXPECT_EQ(s.count(), 0u);
  EXPECT_EQ(s.Median(), 0);
  EXPECT_EQ(s.Percentile(95), 0);
  EXPECT_EQ(s.Max(), 0);
}

TEST(LatencyStatsTest, OddAndEvenMedian) {
  LatencyStats s;
  s.Add(1, 30);
  s.Add(2, 10);
  s.Add(3, 20);
  EXPECT_EQ(s.Median(), 20);
  s.Add(4, 40);
  EXPECT_EQ(s.Median(), 25);
  EXPECT_EQ(s.Max(), 40);
}

TEST(LatencyStatsTest, NearestRankPercentile) {
  LatencyStats s;
  for (uint64_t i = 1; i <= 20; ++i) s.Add(i, static_cast<double>(i));  // 1..20 ms
  EXPECT_EQ(s.Percentile(95), 19);   // rank ceil(0.95 * 20) = 19
  EXPECT_EQ(s.Percentile(100), 20);
  EXPECT_EQ(s.Percentile(0), 1);
  EXPECT_EQ(s.Percentile(50), 10);
  s.Add(21, 1000);
  EXPECT_EQ(s.Percentile(95), 20);   // rank ceil(19.95) = 20
  EXPECT_EQ(s.Max(), 1000);
}

TEST(LatencyStatsTest, FirstValuePerSeqWins) {
  LatencyStats s;
  s.Add(7, 5);
  s.Add(7, 500);
  EXPECT_EQ(s.count(), 1u);
  EXPECT_EQ(*s.Get(7), 5);
  EXPECT_FALSE(s.Get(8).has_value());
}

}  // namespace
}  // namespace geoloc
