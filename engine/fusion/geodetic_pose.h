// Conversion of a fused ENU pose to what the wire protocol carries: WGS84 position (ellipsoidal
// height) and the camera orientation / position covariance in the local ENU frame *at* that
// position (they differ from the session frame's axes by the meridian convergence).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "engine/fusion/fusion_types.h"
#include "common/geo/geodetic.h"

namespace geoloc {

struct GeodeticPose {
  GeodeticPoint position;
  Eigen::Quaterniond enu_from_cam = Eigen::Quaterniond::Identity();  // ENU at `position`
  Eigen::Matrix3d position_covariance = Eigen::Matrix3d::Zero();     // m^2, ENU at `position`
};

// `session_frame` is the ENU frame the fusion engine works in (the map's origin). Meaningless
// for a kNotInitialized pose (returns the frame origin).
GeodeticPose ToGeodeticPose(const FusedPose& pose, const LocalFrame& session_frame);

}  // namespace geoloc
