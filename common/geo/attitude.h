// Attitude conventions on the wire, in one place. Body axes FRD (x forward, y right, z down);
// body attitude = aerospace ZYX angles (yaw clockwise from north, pitch nose-up, roll right wing
// down) of the body in NED. Camera axes OpenCV (x right, y down, z along the optical axis).
// A gimbal's angles (DJI XMP Gimbal*Degree) are the same ZYX angles applied to a frame whose
// x axis is the optical axis: yaw = optical-axis heading, pitch = its elevation (-90 nadir),
// roll about it. All rotations here are `a_from_b` matrices taking b vectors into a.
#pragma once

#include <Eigen/Core>

namespace geoloc {

// ENU axes from NED axes (its own inverse).
Eigen::Matrix3d EnuFromNed();

// Rotation taking body (FRD) vectors to ENU, angles in degrees.
Eigen::Matrix3d EnuFromBody(double roll_deg, double pitch_deg, double yaw_deg);

// (roll, pitch, yaw) in degrees, yaw in [0, 360), of an ENU-from-body rotation.
Eigen::Vector3d BodyAttitudeDeg(const Eigen::Matrix3d& enu_from_body);

// Rotation taking camera (OpenCV) vectors to body (FRD) axes for a camera looking along the body
// x axis tilted `tilt_deg` down about body y (0 forward, 90 nadir with the image top forward).
Eigen::Matrix3d BodyFromForwardCam(double tilt_deg);

// Camera attitude in ENU from gimbal angles (degrees).
Eigen::Matrix3d EnuFromGimbalCam(double roll_deg, double pitch_deg, double yaw_deg);

// Gimbal angles (roll, pitch, yaw) in degrees, yaw in [0, 360), of an ENU-from-camera rotation.
Eigen::Vector3d GimbalAnglesDeg(const Eigen::Matrix3d& enu_from_cam);

// Angle in degrees between the optical axis and straight down (0 = nadir).
double OffNadirDeg(const Eigen::Matrix3d& enu_from_cam);

}  // namespace geoloc
