// Marker point fusion: exact detections give the exact point and VO scale; with noise drawn
// from the stated covariances the estimate's spread matches its covariance; a gross outlier is
// gated; bad input is an error.
#include "engine/localization/markers/marker_point_fusion.h"

#include <cmath>
#include <random>

#include <Eigen/Cholesky>
#include <gtest/gtest.h>

namespace geoloc {
namespace {

// Cameras along a line past a marker at m (VO units), VO scale lambda (VO units per metre).
std::vector<MetricDetection> Detections(const Eigen::Vector3d& m, double lambda, int n, double sigma_lateral,
                                        double sigma_depth, std::mt19937_64* rng) {
  std::normal_distribution<double> g(0, 1);
  std::vector<MetricDetection> out;
  for (int k = 0; k < n; ++k) {
    MetricDetection d;
    d.vo_from_cam.translation = Eigen::Vector3d(-0.4 + 0.05 * k, -3.0 + 0.15 * k, 1.4);
    d.vo_from_cam.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * k, Eigen::Vector3d(0.2, 1, 0.3).normalized()));
    const Eigen::Vector3d in_cam = d.vo_from_cam.rotation.inverse() * (m - d.vo_from_cam.translation) / lambda;
    d.covariance = Eigen::Vector3d(sigma_lateral * sigma_lateral, sigma_lateral * sigma_lateral,
                                   sigma_depth * sigma_depth).asDiagonal();
    d.marker_in_cam = in_cam;
    if (rng) d.marker_in_cam += Eigen::Vector3d(sigma_lateral * g(*rng), sigma_lateral * g(*rng), sigma_depth * g(*rng));
    out.push_back(d);
  }
  return out;
}

TEST(MarkerPointFusionTest, ExactDetectionsGiveTheExactPointAndScale) {
  const Eigen::Vector3d m(0.5, 2.0, 0.0);
  const auto detections = Detections(m, 2.5, 12, 0.002, 0.01, nullptr);
  auto fused = FuseMarkerDetections(detections);
  ASSERT_TRUE(fused.ok()) << fused.status();
  EXPECT_LT((fused->point - m).norm(), 1e-9);
  EXPECT_NEAR(fused->vo_per_metre, 2.5, 1e-9);
  EXPECT_EQ(fused->inlier_count, 12);
}

TEST(MarkerPointFusionTest, SpreadMatchesCovarianceAndOutlierIsGated) {
  const Eigen::Vector3d m(0.5, 2.0, 0.0);
  std::mt19937_64 rng(11);
  MarkerPointFusionOptions options;
  options.vo_sigma = 1e-4;
  Eigen::Matrix4d empirical = Eigen::Matrix4d::Zero(), predicted = Eigen::Matrix4d::Zero();
  const int trials = 400;
  for (int t = 0; t < trials; ++t) {
    auto detections = Detections(m, 1.0, 15, 0.002, 0.02, &rng);
    auto fused = FuseMarkerDetections(detections, options);
    ASSERT_TRUE(fused.ok()) << fused.status();
    Eigen::Vector4d e;
    e << fused->point - m, fused->vo_per_metre - 1.0;
    empirical += e * e.transpose() / trials;
    predicted += fused->covariance / trials;
  }
  for (int k = 0; k < 4; ++k) {
    const double ratio = std::sqrt(empirical(k, k) / predicted(k, k));
    std::printf("axis %d: empirical / predicted sigma %.2f\n", k, ratio);
    EXPECT_GT(ratio, 0.8) << k;
    EXPECT_LT(ratio, 1.25) << k;
  }
  // A detection 0.5 m off is gated, the point stays within centimetres.
  auto detections = Detections(m, 1.0, 15, 0.002, 0.02, &rng);
  detections[4].marker_in_cam += Eigen::Vector3d(0.5, 0, 0);
  auto fused = FuseMarkerDetections(detections, options);
  ASSERT_TRUE(fused.ok());
  std::printf("outlier test: %d inliers, point error %.4f\n", fused->inlier_count, (fused->point - m).norm());
  EXPECT_FALSE(fused->inliers[4]);
  EXPECT_LT((fused->point - m).norm(), 0.03);
}

TEST(MarkerPointFusionTest, FixedScaleIsTheCovarianceWeightedMean) {
  const Eigen::Vector3d m(0.5, 2.0, 0.0);
  std::mt19937_64 rng(5);
  const auto detections = Detections(m, 1.0, 8, 0.002, 0.02, &rng);
  MarkerPointFusionOptions options;
  options.estimate_scale = false;
  options.vo_sigma = 0.003;
  auto fused = FuseMarkerDetections(detections, options);
  ASSERT_TRUE(fused.ok());
  Eigen::Matrix3d info = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  for (const MetricDetection& d : detections) {
    const Eigen::Matrix3d r = d.vo_from_cam.rotation.toRotationMatrix();
    const Eigen::Matrix3d w = (r * d.covariance * r.transpose() + 9e-6 * Eigen::Matrix3d::Identity()).inverse();
    info += w;
    rhs += w * (d.vo_from_cam.translation + r * d.marker_in_cam);
  }
  EXPECT_LT((fused->point - info.ldlt().solve(rhs)).norm(), 1e-9);
}

TEST(MarkerPointFusionTest, BadInputIsAnError) {
  const auto detections = Detections(Eigen::Vector3d(0.5, 2, 0), 1.0, 5, 0.002, 0.01, nullptr);
  EXPECT_FALSE(FuseMarkerDetections({detections[0]}).ok());
  auto bad = detections;
  bad[1].marker_in_cam.x() = NAN;
  EXPECT_FALSE(FuseMarkerDetections(bad).ok());
  MarkerPointFusionOptions options;
  options.vo_sigma = 0;
  EXPECT_FALSE(FuseMarkerDetections(detections, options).ok());
}

}  // namespace
}  // namespace geoloc
