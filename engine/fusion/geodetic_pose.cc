// ToGeodeticPose: GeographicLib via LocalFrame, plus the meridian-convergence rotation.
#include "engine/fusion/geodetic_pose.h"

namespace geoloc {

GeodeticPose ToGeodeticPose(const FusedPose& pose, const LocalFrame& session_frame) {
  GeodeticPose out;
  if (pose.state == PoseState::kNotInitialized) {
    out.position = session_frame.origin();
    return out;
  }
  out.position = session_frame.ToGeodetic(pose.enu_from_cam.translation);
  const Eigen::Matrix3d session_from_local = session_frame.ThisEnuFromEnuAt(out.position);
  out.enu_from_cam =
      (Eigen::Quaterniond(session_from_local.transpose()) * pose.enu_from_cam.rotation)
          .normalized();
  out.position_covariance =
      session_from_local.transpose() * pose.position_covariance * session_from_local;
  return out;
}

}  // namespace geoloc
