// GNSS error statistics: nominal errors are zero-mean with the reported sigma; faulty offsets
// are uniform within the configured bound; dropouts and denied stretches remove fixes.
#include "tests/sim/gnss_sim.h"

#include <cmath>

#include <gtest/gtest.h>

namespace geoloc::sim {
namespace {

std::vector<double> Times(int n) {
  std::vector<double> t(n);
  for (int i = 0; i < n; ++i) t[i] = i;
  return t;
}

TEST(GnssSimTest, NominalErrorsMatchTheReportedSigma) {
  GnssOptions o;
  o.dropout_probability = 0;
  Rng rng(11);
  const std::vector<GnssFix> fixes = SimulateGnss(Times(60000), o, rng);
  ASSERT_EQ(fixes.size(), 60000u);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero(), sq = Eigen::Vector3d::Zero();
  for (const GnssFix& f : fixes) { sum += f.error_enu; sq += f.error_enu.cwiseAbs2(); }
  const Eigen::Vector3d mean = sum / fixes.size();
  const Eigen::Vector3d sigma = (sq / fixes.size() - mean.cwiseAbs2()).cwiseSqrt();
  // 60000 s with a 60 s bias correlation: ~500 independent bias values -> ~5% accuracy.
  EXPECT_NEAR(mean.x(), 0, 0.2);
  EXPECT_NEAR(mean.y(), 0, 0.2);
  EXPECT_NEAR(mean.z(), 0, 0.4);
  EXPECT_NEAR(sigma.x(), o.ReportedHorizontalSigma(), 0.1 * o.ReportedHorizontalSigma());
  EXPECT_NEAR(sigma.y(), o.ReportedHorizontalSigma(), 0.1 * o.ReportedHorizontalSigma());
  EXPECT_NEAR(sigma.z(), o.ReportedVerticalSigma(), 0.1 * o.ReportedVerticalSigma());
}

TEST(GnssSimTest, FaultyOffsetsAreUniformWithinTheBound) {
  GnssOptions o;
  o.mode = "faulty";
  o.fault_max_m = 60;
  o.horizontal_bias_m = 0;
  o.horizontal_noise_m = 0.5;
  o.dropout_probability = 0;
  Rng rng(12);
  const std::vector<GnssFix> fixes = SimulateGnss(Times(20000), o, rng);
  double sq = 0, max_abs = 0;
  for (const GnssFix& f : fixes) {
    EXPECT_TRUE(f.faulty);
    sq += f.error_enu.x() * f.error_enu.x();
    max_abs = std::max(max_abs, std::abs(f.error_enu.y()));
  }
  const double sigma = std::sqrt(sq / fixes.size());
  const double expected = std::sqrt(60.0 * 60.0 / 3.0 + 0.25);
  EXPECT_NEAR(sigma, expected, 0.03 * expected);
  EXPECT_LT(max_abs, 60 + 5 * 0.5);
  EXPECT_GT(max_abs, 55);
}

TEST(GnssSimTest, DropoutsAndDeniedStretchesRemoveFixes) {
  GnssOptions o;
  o.dropout_probability = 0.1;
  o.denied = {{100, 199}};
  Rng rng(13);
  const std::vector<GnssFix> fixes = SimulateGnss(Times(10000), o, rng);
  for (const GnssFix& f : fixes) EXPECT_FALSE(f.frame >= 100 && f.frame <= 199);
  const double kept = fixes.size() / 9900.0;
  EXPECT_NEAR(kept, 0.9, 0.015);
  o.mode = "off";
  EXPECT_TRUE(SimulateGnss(Times(10), o, rng).empty());
  o.mode = "bogus";
  EXPECT_FALSE(o.Validate().ok());
}

}  // namespace
}  // namespace geoloc::sim
