// Session marker accumulator: unknown markers seen from a walk are geolocated in ENU (metric
// detections and size-less bearings), surveyed ids are skipped, near-parallel rays refused, a
// marker's error under noisy fused poses stays within its covariance; bad input is an error.
#include "engine/localization/markers/marker_session.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "engine/localization/markers/marker_scene_test_util.h"

namespace geoloc {
namespace {

// Camera at `eye` looking at `target` (x right, y down, z forward).
Rigid3d EnuFromCam(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  Eigen::Matrix3d r;
  r << x, z.cross(x), z;
  return Rigid3d(Eigen::Quaterniond(r), eye);
}

MarkerDetection Detect(int id, const Rigid3d& enu_from_cam, const Rigid3d& enu_from_marker, double size_m,
                       bool with_pose, const CameraModel& camera) {
  MarkerDetection d;
  d.marker_id = id;
  const Rigid3d cam_from_marker = enu_from_cam.Inverse() * enu_from_marker;
  const auto corners = testing::ProjectMarkerCorners(camera, cam_from_marker, size_m);
  for (int k = 0; k < 4; ++k) d.corners_px[k] = corners[k];
  if (with_pose) {
    d.has_pose = true;
    d.size_m = size_m;
    d.pose.cam_from_marker = cam_from_marker;
    d.pose.covariance = MarkerPoseCovariance(cam_from_marker, size_m, camera, 0.2);
  }
  return d;
}

const Eigen::Matrix<double, 6, 6> kPoseCov = Eigen::Matrix<double, 6, 6>::Identity() * 0.01;

TEST(MarkerSessionTest, UnknownMarkersAreGeolocatedAndSurveyedSkipped) {
  const CameraModel camera = testing::SyntheticCamera640();
  const Rigid3d metric_marker(Eigen::Quaterniond::Identity(), Eigen::Vector3d(5, 10, 0));
  const Rigid3d bare_marker(Eigen::Quaterniond::Identity(), Eigen::Vector3d(6, 11, 0));
  auto acc = MarkerSessionAccumulator::Create();
  ASSERT_TRUE(acc.ok());
  for (int k = 0; k < 12; ++k) {
    const Rigid3d cam = EnuFromCam(Eigen::Vector3d(3.5 + 0.25 * k, 6 + 0.2 * k, 1.5), Eigen::Vector3d(5.5, 10.5, 0));
    std::vector<MarkerDetection> detections = {Detect(1, cam, metric_marker, 0.2, true, camera),
                                               Detect(2, cam, bare_marker, 0.2, false, camera),
                                               Detect(9, cam, metric_marker, 0.2, true, camera)};
    ASSERT_TRUE(acc->AddKeyframe(cam, kPoseCov, camera, detections, {9}).ok());
  }
  EXPECT_EQ(acc->marker_count(), 2);
  const auto markers = acc->Geolocate();
  ASSERT_EQ(markers.size(), 2u);
  EXPECT_EQ(markers[0].marker_id, 1);
  EXPECT_TRUE(markers[0].metric);
  EXPECT_LT((markers[0].enu - metric_marker.translation).norm(), 1e-6);
  EXPECT_EQ(markers[1].marker_id, 2);
  EXPECT_FALSE(markers[1].metric);
  EXPECT_LT((markers[1].enu - bare_marker.translation).norm(), 1e-4);
  // Only the ids asked for.
  const std::set<int> only = {2};
  const auto just_two = acc->Geolocate(nullptr, &only);
  ASSERT_EQ(just_two.size(), 1u);
  EXPECT_EQ(just_two[0].marker_id, 2);
  EXPECT_LT((just_two[0].enu - markers[1].enu).norm(), 1e-12);
  for (const GeolocatedMarker& m : markers) {
    EXPECT_EQ(m.keyframes, 12);
    EXPECT_GT(m.baseline_deg, 5);
    // The camera covariance (0.1 m per axis) is part of the marker's.
    for (int i = 0; i < 3; ++i) EXPECT_GE(m.covariance(i, i), 0.01 - 1e-12);
  }
}

TEST(MarkerSessionTest, NearParallelRaysAreRefused) {
  const CameraModel camera = testing::SyntheticCamera640();
  const Rigid3d marker(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 10, 0));
  auto acc = MarkerSessionAccumulator::Create();
  ASSERT_TRUE(acc.ok());
  for (int k = 0; k < 6; ++k) {  // straight at the marker
    const Eigen::Vector3d eye = marker.translation + (6.0 - 0.3 * k) * Eigen::Vector3d(0, -0.8, 0.6);
    const Rigid3d cam = EnuFromCam(eye, marker.translation);
    ASSERT_TRUE(acc->AddKeyframe(cam, kPoseCov, camera, {Detect(4, cam, marker, 0.2, false, camera)}).ok());
  }
  std::map<int, absl::Status> refused;
  EXPECT_TRUE(acc->Geolocate(&refused).empty());
  ASSERT_EQ(refused.count(4), 1u);
  EXPECT_EQ(refused[4].code(), absl::StatusCode::kFailedPrecondition);
}

TEST(MarkerSessionTest, ErrorUnderNoisyPosesIsWithinTheCovariance) {
  const CameraModel camera = testing::SyntheticCamera640();
  const Rigid3d marker(Eigen::Quaterniond::Identity(), Eigen::Vector3d(5, 10, 0));
  std::mt19937_64 rng(21);
  std::normal_distribution<double> g(0, 1);
  const double sigma = 0.2;  // fused camera position sigma per axis
  Eigen::Matrix<double, 6, 6> cov = Eigen::Matrix<double, 6, 6>::Identity() * 1e-4;
  cov.topLeftCorner<3, 3>() = Eigen::Matrix3d::Identity() * sigma * sigma;
  double sum_mahalanobis = 0;
  const int trials = 200;
  for (int t = 0; t < trials; ++t) {
    auto acc = MarkerSessionAccumulator::Create();
    ASSERT_TRUE(acc.ok());
    // A fused trajectory error correlated along the walk: one offset per trial.
    const Eigen::Vector3d offset = sigma * Eigen::Vector3d(g(rng), g(rng), g(rng));
    for (int k = 0; k < 10; ++k) {
      const Rigid3d truth = EnuFromCam(Eigen::Vector3d(3.5 + 0.3 * k, 6 + 0.2 * k, 1.5), marker.translation);
      const MarkerDetection d = Detect(3, truth, marker, 0.2, true, camera);
      Rigid3d fused = truth;
      fused.translation += offset;
      ASSERT_TRUE(acc->AddKeyframe(fused, cov, camera, {d}).ok());
    }
    const auto markers = acc->Geolocate();
    ASSERT_EQ(markers.size(), 1u);
    const Eigen::Vector3d e = markers[0].enu - marker.translation;
    sum_mahalanobis += e.dot(markers[0].covariance.inverse() * e);
  }
  const double mean = sum_mahalanobis / trials;  // 3 for a consistent covariance
  std::printf("measured mean squared Mahalanobis error %.2f (consistent: 3)\n", mean);
  EXPECT_GT(mean, 1.5);
  EXPECT_LT(mean, 4.5);
}

TEST(MarkerSessionTest, BadInputIsAnError) {
  const CameraModel camera = testing::SyntheticCamera640();
  MarkerSessionOptions bad;
  bad.min_keyframes = 1;
  EXPECT_FALSE(MarkerSessionAccumulator::Create(bad).ok());
  auto acc = MarkerSessionAccumulator::Create();
  ASSERT_TRUE(acc.ok());
  Rigid3d pose;
  pose.translation.x() = NAN;
  EXPECT_FALSE(acc->AddKeyframe(pose, kPoseCov, camera, {}).ok());
  EXPECT_FALSE(acc->AddKeyframe(Rigid3d(), kPoseCov, CameraModel{}, {}).ok());
}

}  // namespace
}  // namespace geoloc
