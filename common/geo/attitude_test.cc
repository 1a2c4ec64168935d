#include "common/geo/attitude.h"

#include <Eigen/Geometry>

#include "gtest/gtest.h"

namespace geoloc {
namespace {

TEST(Attitude, LevelBodyLooksNorthEastDown) {
  const Eigen::Matrix3d r = EnuFromBody(0, 0, 0);
  EXPECT_TRUE(r.col(0).isApprox(Eigen::Vector3d(0, 1, 0)));   // forward = north
  EXPECT_TRUE(r.col(1).isApprox(Eigen::Vector3d(1, 0, 0)));   // right = east
  EXPECT_TRUE(r.col(2).isApprox(Eigen::Vector3d(0, 0, -1)));  // down
}

TEST(Attitude, YawIsClockwiseFromNorth) {
  const Eigen::Matrix3d r = EnuFromBody(0, 0, 90);
  EXPECT_TRUE(r.col(0).isApprox(Eigen::Vector3d(1, 0, 0), 1e-12));  // nose east
}

TEST(Attitude, NadirGimbalHasImageTopAlongYaw) {
  for (double yaw : {0.0, 37.0, 180.0, 300.0}) {
    const Eigen::Matrix3d r = EnuFromGimbalCam(0, -90, yaw);
    EXPECT_NEAR(OffNadirDeg(r), 0, 1e-9);
    const Eigen::Vector3d top = -r.col(1);  // image up direction on the ground
    const double heading = std::atan2(top.x(), top.y()) * 180 / M_PI;
    EXPECT_NEAR(std::remainder(heading - yaw, 360.0), 0, 1e-9) << yaw;
  }
}

TEST(Attitude, GimbalPitchIsOpticalAxisElevation) {
  const Eigen::Matrix3d r = EnuFromGimbalCam(0, -30, 90);
  EXPECT_NEAR(OffNadirDeg(r), 60, 1e-9);
  EXPECT_GT(r.col(2).x(), 0);  // looking east
}

TEST(Attitude, AnglesRoundTrip) {
  for (double roll : {-20.0, 0.0, 3.0}) {
    for (double pitch : {-89.0, -45.0, 0.0, 10.0}) {
      for (double yaw : {0.0, 45.0, 181.0, 359.0}) {
        const Eigen::Vector3d b = BodyAttitudeDeg(EnuFromBody(roll, pitch, yaw));
        EXPECT_NEAR(b.x(), roll, 1e-9);
        EXPECT_NEAR(b.y(), pitch, 1e-9);
        EXPECT_NEAR(std::remainder(b.z() - yaw, 360.0), 0, 1e-9);
        const Eigen::Vector3d g = GimbalAnglesDeg(EnuFromGimbalCam(roll, pitch, yaw));
        EXPECT_NEAR(g.x(), roll, 1e-9);
        EXPECT_NEAR(g.y(), pitch, 1e-9);
        EXPECT_NEAR(std::remainder(g.z() - yaw, 360.0), 0, 1e-9);
      }
    }
  }
}

TEST(Attitude, NadirMountOnLevelBodyEqualsNadirGimbal) {
  // Body level heading 30 deg with a camera tilted 90 deg down = gimbal pitch -90, yaw 30.
  const Eigen::Matrix3d via_body = EnuFromBody(0, 0, 30) * BodyFromForwardCam(90);
  EXPECT_TRUE(via_body.isApprox(EnuFromGimbalCam(0, -90, 30), 1e-12));
}

}  // namespace
}  // namespace geoloc
