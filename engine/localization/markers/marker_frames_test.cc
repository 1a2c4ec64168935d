// Marker frames: VO scale, local frame, the ENU similarity from surveyed markers against a
// known transform, geolocation covariance, and the camera fix's covariance by Monte Carlo.
#include "engine/localization/markers/marker_frames.h"

#include <cmath>
#include <random>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace geoloc {
namespace {

TEST(MarkerFramesTest, RobustVoScaleIgnoresOutliers) {
  auto scale = RobustVoScale({2.0, 2.02, 1.98, 2.01, 9.0, -1, NAN, 1.99});
  ASSERT_TRUE(scale.ok());
  EXPECT_NEAR(scale->metres_per_vo_unit, 2.0, 0.011);
  EXPECT_EQ(scale->samples, 6);
  EXPECT_GT(scale->sigma, 0);
  EXPECT_FALSE(RobustVoScale({}).ok());
  EXPECT_FALSE(RobustVoScale({-1, 0}).ok());
}

TEST(MarkerFramesTest, LocalFromVoPutsTheOriginMarkerAtZero) {
  const Rigid3d vo_from_marker(
      Eigen::Quaterniond(Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.3, -1, 0.2).normalized())),
      Eigen::Vector3d(4, -2, 1));
  auto local_from_vo = LocalFromVo(vo_from_marker, 2.5);
  ASSERT_TRUE(local_from_vo.ok());
  EXPECT_LT((*local_from_vo * vo_from_marker.translation).norm(), 1e-12);
  // A point 1 m along the marker's x axis is 0.4 VO units away in VO.
  const Eigen::Vector3d vo_point = vo_from_marker * Eigen::Vector3d(0.4, 0, 0);
  EXPECT_LT((*local_from_vo * vo_point - Eigen::Vector3d(1, 0, 0)).norm(), 1e-12);
  EXPECT_FALSE(LocalFromVo(vo_from_marker, 0).ok());
}

TEST(MarkerFramesTest, EnuFromLocalRecoversAKnownSimilarity) {
  const Sim3d truth(1.3, Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ())),
                    Eigen::Vector3d(120, -40, 3));
  const std::vector<Eigen::Vector3d> local2 = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.5, 15.7, 0.1)};
  std::vector<Eigen::Vector3d> enu2;
  for (const auto& l : local2) enu2.push_back(truth * l);
  auto exact = EstimateEnuFromLocal(local2, enu2);
  ASSERT_TRUE(exact.ok()) << exact.status();
  EXPECT_NEAR(exact->enu_from_local.scale, 1.3, 1e-12);
  EXPECT_LT(exact->enu_from_local.rotation.angularDistance(truth.rotation), 1e-12);
  EXPECT_LT((exact->enu_from_local.translation - truth.translation).norm(), 1e-9);
  EXPECT_LT(exact->rms_m, 1e-9);
  EXPECT_DOUBLE_EQ(exact->sigma_m, 0.02);  // the floor: 2 markers leave one dof
  // Noisy survey of 6 markers: the transform within a few sigma, residuals about the noise.
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0, 0.03);
  std::uniform_real_distribution<double> u(-10, 10);
  std::vector<Eigen::Vector3d> local, enu;
  for (int i = 0; i < 6; ++i) {
    local.emplace_back(u(rng), u(rng), 0.1 * u(rng));
    enu.push_back(truth * local.back() + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  }
  auto noisy = EstimateEnuFromLocal(local, enu);
  ASSERT_TRUE(noisy.ok());
  const double heading_err = noisy->enu_from_local.rotation.angularDistance(truth.rotation);
  EXPECT_LT(heading_err, 4 * std::sqrt(noisy->covariance(1, 1)));
  EXPECT_LT(std::abs(std::log(noisy->enu_from_local.scale / 1.3)), 4 * std::sqrt(noisy->covariance(0, 0)));
  EXPECT_GT(noisy->rms_m, 0.01);
  EXPECT_LT(noisy->rms_m, 0.06);
  // Errors.
  EXPECT_EQ(EstimateEnuFromLocal({local[0]}, {enu[0]}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(EstimateEnuFromLocal({local[0], local[0]}, {enu[0], enu[1]}).status().code(),
            absl::StatusCode::kFailedPrecondition);
}

TEST(MarkerFramesTest, GeolocatedPointCarriesTheLocalCovariance) {
  EnuFromLocal transform;
  transform.enu_from_local = Sim3d(2.0, Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())),
                                   Eigen::Vector3d(10, 20, 30));
  Eigen::Matrix3d cov = Eigen::Vector3d(0.01, 0.04, 0.0025).asDiagonal();
  const EnuPoint p = GeolocateLocalPoint(transform, Eigen::Vector3d(1, 0, 0), cov);
  EXPECT_LT((p.point - Eigen::Vector3d(10, 22, 30)).norm(), 1e-12);
  // x_local -> north, y_local -> -east, scale 2: variances x4 and swapped.
  EXPECT_NEAR(p.covariance(0, 0), 0.16, 1e-12);
  EXPECT_NEAR(p.covariance(1, 1), 0.04, 1e-12);
  EXPECT_NEAR(p.covariance(2, 2), 0.01, 1e-12);
  // A heading uncertainty adds across-track variance growing with the distance.
  transform.covariance(1, 1) = 1e-4;
  const EnuPoint far = GeolocateLocalPoint(transform, Eigen::Vector3d(10, 0, 0), cov);
  EXPECT_NEAR(far.covariance(0, 0), 0.16 + 1e-4 * 400, 1e-9);
}

TEST(MarkerFramesTest, CameraFixFromAKnownMarkerAndItsCovariance) {
  MarkerDetection detection;
  detection.has_pose = true;
  detection.pose.cam_from_marker = Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(2.5, Eigen::Vector3d(1, 0.3, 0).normalized())),
      Eigen::Vector3d(0.2, -0.1, 4.0));
  Eigen::Matrix<double, 6, 6> a = Eigen::Matrix<double, 6, 6>::Random() * 0.01;
  detection.pose.covariance = a * a.transpose() + Eigen::Matrix<double, 6, 6>::Identity() * 1e-5;
  const Rigid3d enu_from_marker(Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ())),
                                Eigen::Vector3d(100, 200, 10));
  auto fix = CameraFixFromKnownMarker(detection, enu_from_marker, 0, 0);
  ASSERT_TRUE(fix.ok());
  const Rigid3d expected = enu_from_marker * detection.pose.cam_from_marker.Inverse();
  EXPECT_LT((fix->enu_from_cam.translation - expected.translation).norm(), 1e-12);
  // Monte Carlo of the detection covariance.
  const Eigen::Matrix<double, 6, 6> l = detection.pose.covariance.llt().matrixL();
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g(0, 1);
  Eigen::Matrix3d empirical = Eigen::Matrix3d::Zero();
  const int trials = 20000;
  for (int t = 0; t < trials; ++t) {
    Eigen::Matrix<double, 6, 1> z;
    for (int k = 0; k < 6; ++k) z[k] = g(rng);
    const Eigen::Matrix<double, 6, 1> d = l * z;
    const Eigen::Vector3d w = d.tail<3>();
    Rigid3d perturbed = detection.pose.cam_from_marker;
    perturbed.rotation = (Eigen::Quaterniond(Eigen::AngleAxisd(w.norm(), w.normalized())) * perturbed.rotation).normalized();
    perturbed.translation += d.head<3>();
    const Eigen::Vector3d e = (enu_from_marker * perturbed.Inverse()).translation - expected.translation;
    empirical += e * e.transpose() / trials;
  }
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(std::sqrt(empirical(k, k) / fix->covariance(k, k)), 1.0, 0.05) << "axis " << k;
  }
  MarkerDetection no_pose;
  EXPECT_FALSE(CameraFixFromKnownMarker(no_pose, enu_from_marker).ok());
  // The survey sigma adds to the position variance.
  auto with_survey = CameraFixFromKnownMarker(detection, enu_from_marker, 0.05, 0);
  EXPECT_NEAR(with_survey->covariance(2, 2) - fix->covariance(2, 2), 0.0025, 1e-12);
}

TEST(MarkerFramesTest, EnuFromMarkerRecord) {
  const LocalFrame frame({50.0, 4.0, 100.0});
  MarkerRecord record;
  record.latitude_deg = 50.0;
  record.longitude_deg = 4.0;
  record.height_m = 101.5;
  auto pose = EnuFromMarker(record, frame);
  ASSERT_TRUE(pose.ok());
  EXPECT_LT((pose->translation - Eigen::Vector3d(0, 0, 1.5)).norm(), 1e-6);
  record.enu_from_marker_q[0] = 0;  // zero quaternion
  EXPECT_FALSE(EnuFromMarker(record, frame).ok());
  record.enu_from_marker_q[0] = 1;
  record.latitude_deg = 95;
  EXPECT_FALSE(EnuFromMarker(record, frame).ok());
}

}  // namespace
}  // namespace geoloc
