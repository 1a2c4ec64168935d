// ErrorStats against hand-computed values; heading conventions.
#include "tests/eval/stats.h"

#include <cmath>

#include <gtest/gtest.h>

#include "tests/eval/eval_test_util.h"

namespace geoloc::eval {
namespace {

TEST(StatsTest, MatchesHandComputedValues) {
  const ErrorStats s = ComputeStats({3, 4, 5, 0});
  EXPECT_EQ(s.count, 4u);
  EXPECT_NEAR(s.rmse, std::sqrt(12.5), 1e-12);
  EXPECT_NEAR(s.mean, 3.0, 1e-12);
  EXPECT_NEAR(s.std, std::sqrt(3.5), 1e-12);  // (9 + 0 + 1 + 4) / 4
  EXPECT_NEAR(s.median, 3.5, 1e-12);
  EXPECT_NEAR(s.p95, 4.85, 1e-12);  // 4 + 0.85 * (5 - 4)
  EXPECT_EQ(s.max, 5);
  EXPECT_EQ(s.min, 0);
}

TEST(StatsTest, EmptyInputIsNotZeroError) {
  const ErrorStats s = ComputeStats({});
  EXPECT_EQ(s.count, 0u);
  const Json j = StatsToJson(s, "m", "no data");
  EXPECT_EQ(j.at("note").get<std::string>(), "n/a (no data)");
  EXPECT_FALSE(j.contains("rmse"));
}

TEST(StatsTest, WrapsAngles) {
  EXPECT_DOUBLE_EQ(WrapDegrees(350), -10);
  EXPECT_DOUBLE_EQ(WrapDegrees(-190), 170);
  EXPECT_DOUBLE_EQ(WrapDegrees(180), 180);
  EXPECT_DOUBLE_EQ(WrapDegrees(5 - 355), 10);
}

TEST(StatsTest, HeadingOfOpticalAxis) {
  const Eigen::Quaterniond east = testing_util::EastLookingCamera();
  bool image_up = true;
  EXPECT_NEAR(CameraHeadingDeg(east, &image_up), 90.0, 1e-9);
  EXPECT_FALSE(image_up);
  EXPECT_NEAR(CameraHeadingDeg(testing_util::WithHeadingOffset(east, 30)), 120.0, 1e-9);
  // Nadir camera whose image top points north-east: falls back to image-up.
  Eigen::Matrix3d r;
  r.col(2) = Eigen::Vector3d(0, 0, -1);
  r.col(1) = -Eigen::Vector3d(1, 1, 0).normalized();  // image down = south-west
  r.col(0) = r.col(1).cross(r.col(2));
  EXPECT_NEAR(CameraHeadingDeg(Eigen::Quaterniond(r), &image_up), 45.0, 1e-9);
  EXPECT_TRUE(image_up);
}

}  // namespace
}  // namespace geoloc::eval
