// Wire -> engine priors: attitude frames (meridian convergence, mount), precedence of sensor vs
// fused attitude, the OrthoPrior mapping, fixes out.
#include "server/engine_adapter.h"

#include <gtest/gtest.h>

#include <cmath>

#include "common/geo/attitude.h"
#include "engine/localization/ortho_engine.h"

namespace geoloc {
namespace {

constexpr double kDeg = M_PI / 180;

MapContext Map() {
  MapContext map;
  map.frame = LocalFrame({47.0, 8.0, 400.0});
  return map;
}

// Heading (deg, clockwise from north, in the map's ENU axes) of the optical axis.
double MapHeadingDeg(const Eigen::Quaterniond& enu_from_cam) {
  const Eigen::Vector3d axis = enu_from_cam * Eigen::Vector3d::UnitZ();
  return std::atan2(axis.x(), axis.y()) / kDeg;
}

TEST(SensorCameraAttitude, AppliesMeridianConvergence) {
  const MapContext map = Map();
  // 60 km east of the origin: local north is rotated against the map's north by the meridian
  // convergence (about dlon * sin(lat) = 0.54 deg here).
  const GeodeticPoint at{47.0, 8.0 + 60.0 / (111.32 * std::cos(47.0 * kDeg)), 400.0};
  v1::CameraAttitude gimbal;
  gimbal.set_pitch_deg(0);  // horizontal, looking due north at `at`
  gimbal.set_yaw_deg(0);
  gimbal.set_tilt_sigma_deg(1);
  gimbal.set_yaw_sigma_deg(2);
  const auto prior = SensorCameraAttitude(map, &gimbal, nullptr, std::nullopt, at);
  ASSERT_TRUE(prior.has_value());
  // Ground truth of local north in map ENU, by geodesy: a step north at `at`.
  const Eigen::Vector3d step = map.frame.ToEnu({at.latitude_deg + 1e-4, at.longitude_deg, 400}) -
                               map.frame.ToEnu(at);
  const double north_heading_deg = std::atan2(step.x(), step.y()) / kDeg;
  EXPECT_LT(north_heading_deg, -0.4);  // east of the origin, local north leans west
  EXPECT_NEAR(MapHeadingDeg(prior->enu_from_cam), north_heading_deg, 0.002);
  EXPECT_EQ(prior->tilt_sigma_deg, 1);
  EXPECT_EQ(prior->yaw_sigma_deg, 2);
  // At the origin there is no convergence.
  const auto at_origin = SensorCameraAttitude(map, &gimbal, nullptr, std::nullopt,
                                              map.frame.origin());
  EXPECT_NEAR(MapHeadingDeg(at_origin->enu_from_cam), 0.0, 1e-9);
}

TEST(SensorCameraAttitude, BodyAttitudeNeedsTheMountAndCameraAttitudeWins) {
  const MapContext map = Map();
  v1::AttitudePrior body;
  body.set_roll_deg(2);
  body.set_pitch_deg(-3);
  body.set_yaw_deg(40);
  body.set_sigma_deg(1.5);
  EXPECT_FALSE(
      SensorCameraAttitude(map, nullptr, &body, std::nullopt, map.frame.origin()).has_value());
  const Eigen::Quaterniond mount(BodyFromForwardCam(90));
  const auto prior = SensorCameraAttitude(map, nullptr, &body, mount, map.frame.origin());
  ASSERT_TRUE(prior.has_value());
  const Eigen::Matrix3d expected = EnuFromBody(2, -3, 40) * mount.toRotationMatrix();
  EXPECT_LT(prior->enu_from_cam.angularDistance(Eigen::Quaterniond(expected)), 1e-9);
  EXPECT_EQ(prior->tilt_sigma_deg, 1.5);
  EXPECT_EQ(prior->yaw_sigma_deg, 1.5);
  // A nadir camera, image top forward: the image "up" direction (-y) points along the heading.
  const Eigen::Vector3d top = prior->enu_from_cam * Eigen::Vector3d(0, -1, 0);
  EXPECT_NEAR(std::atan2(top.x(), top.y()) / kDeg, 40, 4);
  v1::CameraAttitude gimbal;
  gimbal.set_pitch_deg(-90);
  gimbal.set_yaw_deg(10);
  gimbal.set_tilt_sigma_deg(0.7);
  gimbal.set_yaw_sigma_deg(200);
  const auto both = SensorCameraAttitude(map, &gimbal, &body, mount, map.frame.origin());
  EXPECT_EQ(both->tilt_sigma_deg, 0.7);  // the gimbal, not the body
  EXPECT_EQ(ToAttitudeObservation(*both).yaw_sigma_rad, 0.0);  // >= 180: heading unobserved
  EXPECT_NEAR(ToAttitudeObservation(*both).tilt_sigma_rad, 0.7 * kDeg, 1e-12);
  EXPECT_NEAR(ToAttitudeObservation(*prior).yaw_sigma_rad, 1.5 * kDeg, 1e-12);
}

TEST(SetKeyframePriors, SensorAttitudeOverridesTheFusedOne) {
  const MapContext map = Map();
  v1::Keyframe k;
  k.mutable_gnss()->mutable_position()->set_latitude_deg(47.0001);
  k.mutable_gnss()->mutable_position()->set_longitude_deg(8.0);
  k.mutable_gnss()->mutable_position()->set_height_m(450);
  k.mutable_gnss()->set_horizontal_sigma_m(4);
  k.mutable_altitude()->set_has_agl(true);
  k.mutable_altitude()->set_agl_m(42);
  FusedPose fused;
  engine::KeyframeInput input;
  SetKeyframePriors(map, k, fused, std::nullopt, &input);
  ASSERT_TRUE(input.position.has_value());
  EXPECT_NEAR(input.position->position_in_enu.y(), 11.1, 0.1);
  EXPECT_EQ(input.position->horizontal_sigma_m, 4);
  EXPECT_FALSE(input.attitude.has_value());  // GNSS prior: no attitude
  EXPECT_EQ(input.agl_m, 42);

  // A placed fused pose tighter than GNSS becomes the prior, with its rotation.
  fused.state = PoseState::kLocalized;
  fused.enu_from_cam = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX())),
                               Eigen::Vector3d(1, 2, 50));
  fused.position_covariance = Eigen::Matrix3d::Identity() * 0.04;  // 0.2 m -> clamped to 0.5
  fused.heading_sigma_deg = 2.5;
  SetKeyframePriors(map, k, fused, std::nullopt, &input);
  EXPECT_EQ(input.position->position_in_enu, Eigen::Vector3d(1, 2, 50));
  EXPECT_EQ(input.position->horizontal_sigma_m, 0.5);
  ASSERT_TRUE(input.attitude.has_value());
  EXPECT_LT(input.attitude->enu_from_cam.angularDistance(fused.enu_from_cam.rotation), 1e-12);
  EXPECT_EQ(input.attitude->tilt_sigma_deg, 2.5);
  EXPECT_EQ(input.attitude->yaw_sigma_deg, 2.5);

  engine::CameraAttitudePrior sensor;
  sensor.enu_from_cam = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()));
  sensor.tilt_sigma_deg = 0.8;
  sensor.yaw_sigma_deg = 190;
  SetKeyframePriors(map, k, fused, sensor, &input);
  EXPECT_LT(input.attitude->enu_from_cam.angularDistance(sensor.enu_from_cam), 1e-12);
  EXPECT_EQ(input.attitude->yaw_sigma_deg, 190);

  // The registrar sees the same numbers.
  const OrthoPrior ortho = ToOrthoPrior(input);
  ASSERT_TRUE(ortho.enu_from_cam.has_value());
  EXPECT_LT(ortho.enu_from_cam->angularDistance(sensor.enu_from_cam), 1e-12);
  EXPECT_EQ(ortho.attitude_sigma_deg, 0.8);
  EXPECT_EQ(ortho.yaw_sigma_deg, 190);
  EXPECT_EQ(ortho.horizontal_sigma_m, 0.5);
  EXPECT_TRUE(ortho.height_known);
  EXPECT_EQ(ortho.agl_m, 42);
  EXPECT_TRUE(ortho.Validate().ok());
  // No attitude prior: the registrar's defaults stay.
  input.attitude.reset();
  const OrthoPrior plain = ToOrthoPrior(input);
  EXPECT_FALSE(plain.enu_from_cam.has_value());
  EXPECT_EQ(plain.attitude_sigma_deg, OrthoPrior().attitude_sigma_deg);
  EXPECT_EQ(plain.yaw_sigma_deg, OrthoPrior().yaw_sigma_deg);
}

TEST(ToFix, KeepsPoseCovarianceAndSource) {
  engine::FixCandidate c;
  c.source = ReferenceKind::kOrthoTile;
  c.enu_from_cam = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(3, 4, 40));
  c.covariance = Eigen::Matrix<double, 6, 6>::Identity() * 0.01;
  c.covariance(0, 1) = 0.002;  // asymmetric on purpose: the fix is symmetrised
  c.covariance(3, 3) = c.covariance(4, 4) = std::pow(1 * kDeg, 2);
  c.covariance(5, 5) = std::pow(2 * kDeg, 2);  // the largest rotation sigma is kept
  const Fix fix = ToFix(7, c);
  EXPECT_EQ(fix.seq, 7u);
  EXPECT_EQ(fix.source, FixSource::kOrtho);
  EXPECT_EQ(fix.position_in_enu, Eigen::Vector3d(3, 4, 40));
  EXPECT_DOUBLE_EQ(fix.covariance(0, 1), 0.001);
  EXPECT_DOUBLE_EQ(fix.covariance(1, 0), 0.001);
  EXPECT_NEAR(fix.rotation_sigma_rad, 2 * kDeg, 1e-12);
  EXPECT_TRUE(ValidateFix(fix).ok());
  EXPECT_EQ(ToFixSource(ReferenceKind::kMarker), FixSource::kMarker);
  EXPECT_EQ(ToFixSource(ReferenceKind::kUnspecified), FixSource::kNone);
}

}  // namespace
}  // namespace geoloc
