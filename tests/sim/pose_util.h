// Attitude conventions shared by flights and street views: body axes x forward, y right,
// z down; attitude = aerospace ZYX (yaw clockwise from north, pitch nose-up, roll right-wing-
// down) of the body in NED, expressed here as rotations into ENU. Camera axes x right, y down,
// z forward; the camera is mounted looking forward and tilted down by `tilt` about body y.
#pragma once

#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace geoloc::sim {

// ENU axes expressed in NED (and back: the matrix is its own inverse).
inline Eigen::Matrix3d EnuFromNed() {
  Eigen::Matrix3d m;
  m << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  return m;
}

// Rotation taking body vectors to ENU for roll/pitch/yaw in radians.
inline Eigen::Matrix3d EnuFromBody(double roll, double pitch, double yaw) {
  const Eigen::Matrix3d ned_from_body =
      (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
       Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX())).toRotationMatrix();
  return EnuFromNed() * ned_from_body;
}

// Roll, pitch, yaw (radians, yaw in [-pi, pi]) of an ENU-from-body rotation.
inline Eigen::Vector3d BodyAttitude(const Eigen::Matrix3d& enu_from_body) {
  const Eigen::Matrix3d r = EnuFromNed() * enu_from_body;  // ned_from_body
  const double pitch = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
  const double roll = std::atan2(r(2, 1), r(2, 2));
  const double yaw = std::atan2(r(1, 0), r(0, 0));
  return {roll, pitch, yaw};
}

// Camera axes in body coordinates for a camera tilted `tilt` radians below the body x axis
// (0 = looking forward, pi/2 = nadir with the image top pointing forward).
inline Eigen::Matrix3d BodyFromCam(double tilt) {
  Eigen::Matrix3d m;
  m.col(0) = Eigen::Vector3d(0, 1, 0);
  m.col(1) = Eigen::Vector3d(-std::sin(tilt), 0, std::cos(tilt));
  m.col(2) = Eigen::Vector3d(std::cos(tilt), 0, std::sin(tilt));
  return m;
}

inline double DegToRad(double d) { return d * M_PI / 180.0; }
inline double RadToDeg(double r) { return r * 180.0 / M_PI; }

// Yaw (clockwise from north, radians) of an ENU direction.
inline double YawOfDirection(const Eigen::Vector2d& d) { return std::atan2(d.x(), d.y()); }

}  // namespace geoloc::sim
