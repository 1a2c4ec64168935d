#include "common/geo/attitude.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

namespace geoloc {
namespace {

double Rad(double deg) { return deg * M_PI / 180.0; }
double Deg(double rad) { return rad * 180.0 / M_PI; }
double Wrap360(double deg) {
  double w = std::fmod(deg, 360.0);
  if (w < 0) w += 360.0;
  return w >= 360.0 ? 0.0 : w;
}

}  // namespace

Eigen::Matrix3d EnuFromNed() {
  Eigen::Matrix3d m;
  m << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  return m;
}

Eigen::Matrix3d EnuFromBody(double roll_deg, double pitch_deg, double yaw_deg) {
  const Eigen::Matrix3d ned_from_body =
      (Eigen::AngleAxisd(Rad(yaw_deg), Eigen::Vector3d::UnitZ()) *
       Eigen::AngleAxisd(Rad(pitch_deg), Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(Rad(roll_deg), Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  return EnuFromNed() * ned_from_body;
}

Eigen::Vector3d BodyAttitudeDeg(const Eigen::Matrix3d& enu_from_body) {
  const Eigen::Matrix3d r = EnuFromNed() * enu_from_body;  // ned_from_body
  const double pitch = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
  const double roll = std::atan2(r(2, 1), r(2, 2));
  const double yaw = std::atan2(r(1, 0), r(0, 0));
  return {Deg(roll), Deg(pitch), Wrap360(Deg(yaw))};
}

Eigen::Matrix3d BodyFromForwardCam(double tilt_deg) {
  const double t = Rad(tilt_deg);
  Eigen::Matrix3d m;
  m.col(0) = Eigen::Vector3d(0, 1, 0);
  m.col(1) = Eigen::Vector3d(-std::sin(t), 0, std::cos(t));
  m.col(2) = Eigen::Vector3d(std::cos(t), 0, std::sin(t));
  return m;
}

Eigen::Matrix3d EnuFromGimbalCam(double roll_deg, double pitch_deg, double yaw_deg) {
  return EnuFromBody(roll_deg, pitch_deg, yaw_deg) * BodyFromForwardCam(0);
}

Eigen::Vector3d GimbalAnglesDeg(const Eigen::Matrix3d& enu_from_cam) {
  return BodyAttitudeDeg(enu_from_cam * BodyFromForwardCam(0).transpose());
}

double OffNadirDeg(const Eigen::Matrix3d& enu_from_cam) {
  // atan2 rather than acos: acos loses half the digits next to nadir.
  const Eigen::Vector3d axis = enu_from_cam.col(2);
  return Deg(std::atan2(axis.head<2>().norm(), -axis.z()));
}

}  // namespace geoloc
