// Tests of the registration checks: a nadir homography passes, mirrored / horizon-crossing /
// wrongly scaled / sheared ones fail with a reason; the edge correlation is high for the same
// scene under different radiometry and low for a shifted or different scene (the wrong-tile
// guard of seed 003).
#include "engine/localization/registration_checks.h"

#include <opencv2/imgproc.hpp>

#include "tests/testing/synthetic_texture.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

const cv::Size kSize(1280, 720);

TEST(CheckGroundModelTest, NadirPassesAndBadModelsFail) {
  // Nadir, 4 cm/px, north up: east = 0.04 u, north = -0.04 v.
  const cv::Matx33d nadir(0.04, 0, 100, 0, -0.04, 50, 0, 0, 1);
  GroundModelCheck ok = CheckGroundModel(nadir, kSize, 0.04, 8, 2);
  EXPECT_TRUE(ok.ok) << ok.reason;
  EXPECT_NEAR(ok.gsd_m, 0.04, 1e-9);
  EXPECT_NEAR(ok.anisotropy, 1, 1e-9);
  // Mirror image (camera looking up).
  EXPECT_FALSE(
      CheckGroundModel(cv::Matx33d(0.04, 0, 0, 0, 0.04, 0, 0, 0, 1), kSize, 0.04, 8, 2).ok);
  // Wrong scale.
  GroundModelCheck scale =
      CheckGroundModel(nadir * 4.0 + cv::Matx33d(0, 0, 0, 0, 0, 0, 0, 0, -3), kSize, 0.04, 8, 2);
  EXPECT_FALSE(scale.ok);
  EXPECT_FALSE(scale.reason.empty());
  // Strong shear.
  EXPECT_FALSE(
      CheckGroundModel(cv::Matx33d(0.4, 0.39, 0, 0, -0.01, 0, 0, 0, 1), kSize, std::nullopt, 8, 2)
          .ok);
  // Horizon inside the image: w changes sign across it.
  EXPECT_FALSE(
      CheckGroundModel(cv::Matx33d(1, 0, 0, 0, -1, 0, 0, 0.01, -3), kSize, std::nullopt, 8, 2).ok);
  // Without expectation the scale is free.
  EXPECT_TRUE(CheckGroundModel(nadir * 5.0, kSize, std::nullopt, 8, 2).ok);
}

TEST(EdgeCorrelationTest, SameSceneHighShiftedOrOtherSceneLow) {
  const cv::Mat scene = testing::SyntheticAerialTexture(400, 300, 42);
  cv::Mat a, other, b, shifted;
  cv::cvtColor(scene, a, cv::COLOR_BGR2GRAY);
  cv::cvtColor(testing::SyntheticAerialTexture(400, 300, 43), other, cv::COLOR_BGR2GRAY);
  // Same scene, other radiometry and noise.
  a.convertTo(b, CV_8U, 0.7, 40);
  cv::Mat noise(b.size(), CV_8U);
  cv::randn(noise, 0, 6);
  b += noise;
  cv::warpAffine(a, shifted, cv::Matx23d(1, 0, 12, 0, 1, -9), a.size());
  const cv::Mat mask(a.size(), CV_8U, cv::Scalar(255));
  const double same = EdgeCorrelation(a, b, mask);
  const double moved = EdgeCorrelation(a, shifted, mask);
  const double wrong = EdgeCorrelation(a, other, mask);
  EXPECT_GT(same, 0.4);
  EXPECT_LT(moved, 0.5 * same) << same;
  EXPECT_LT(wrong, 0.1);
  std::printf("edge correlation: same %.3f shifted %.3f other scene %.3f\n", same, moved, wrong);
  EXPECT_EQ(EdgeCorrelation(a, b, cv::Mat(a.size(), CV_8U, cv::Scalar(0))), 0.0);
  EXPECT_EQ(EdgeCorrelation(a, cv::Mat(), mask), 0.0);
}

}  // namespace
}  // namespace geoloc
