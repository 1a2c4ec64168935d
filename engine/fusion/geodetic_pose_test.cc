// ToGeodeticPose: round trip through the session frame, and the meridian-convergence rotation
// of orientation and covariance away from the origin.
#include "engine/fusion/geodetic_pose.h"

#include <gtest/gtest.h>

namespace geoloc {
namespace {

TEST(ToGeodeticPose, RoundTripsAndRotatesIntoTheLocalEnu) {
  const LocalFrame frame(GeodeticPoint{47.37, 8.54, 420});
  FusedPose pose;
  pose.state = PoseState::kLocalized;
  pose.enu_from_cam.translation = Eigen::Vector3d(20000, 5000, 60);
  pose.enu_from_cam.rotation = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ());
  pose.position_covariance = Eigen::Vector3d(4, 1, 9).asDiagonal();
  const GeodeticPose g = ToGeodeticPose(pose, frame);
  EXPECT_NEAR((frame.ToEnu(g.position) - pose.enu_from_cam.translation).norm(), 0, 1e-6);
  // 20 km east at 47 deg N: convergence ~ sin(lat) * dlon ~ 0.19 deg about up.
  const double angle = g.enu_from_cam.angularDistance(pose.enu_from_cam.rotation) * 180 / M_PI;
  EXPECT_GT(angle, 0.1);
  EXPECT_LT(angle, 0.3);
  EXPECT_NEAR(g.position_covariance.trace(), 14, 1e-9);
  EXPECT_GT(std::abs(g.position_covariance(0, 1)), 1e-4);
  FusedPose none;
  EXPECT_NEAR(ToGeodeticPose(none, frame).position.latitude_deg, 47.37, 1e-12);
}

}  // namespace
}  // namespace geoloc
