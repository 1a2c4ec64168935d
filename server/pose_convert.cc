// Pose conversions between engine and wire.
#include "server/pose_convert.h"

#include "engine/fusion/geodetic_pose.h"

namespace geoloc {
namespace {

v1::PoseStatus ToWire(PoseState state) {
  switch (state) {
    case PoseState::kLocalized: return v1::POSE_STATUS_LOCALIZED;
    case PoseState::kPredicted: return v1::POSE_STATUS_PREDICTED;
    case PoseState::kNotInitialized: return v1::POSE_STATUS_NOT_INITIALIZED;
  }
  return v1::POSE_STATUS_UNSPECIFIED;
}

v1::FixSource ToWire(FixSource source) {
  switch (source) {
    case FixSource::kNone: return v1::FIX_SOURCE_NONE;
    case FixSource::kOrtho: return v1::FIX_SOURCE_ORTHO;
    case FixSource::kStreetView: return v1::FIX_SOURCE_STREET_VIEW;
    case FixSource::kLandmark: return v1::FIX_SOURCE_LANDMARK;
    case FixSource::kMarker: return v1::FIX_SOURCE_MARKER;
    case FixSource::kGnss: return v1::FIX_SOURCE_GNSS;
  }
  return v1::FIX_SOURCE_NONE;
}

}  // namespace

v1::KeyframePose ToWirePose(const MapContext& map, const FusedPose& pose) {
  v1::KeyframePose out;
  out.set_seq(pose.seq);
  out.set_status(ToWire(pose.state));
  // Fusion names only registrar fixes; a pose placed in the world without any fix was placed
  // by the GNSS priors (the only other absolute input), so say so rather than "none".
  out.set_last_fix_source(pose.state != PoseState::kNotInitialized &&
                                  pose.last_fix_source == FixSource::kNone
                              ? v1::FIX_SOURCE_GNSS
                              : ToWire(pose.last_fix_source));
  out.set_fix_count(pose.fix_count);
  out.set_reason(pose.reason);
  out.set_metric_scale(pose.metric_scale);
  if (pose.state == PoseState::kNotInitialized) return out;
  const GeodeticPose g = ToGeodeticPose(pose, map.frame);
  out.mutable_position()->set_latitude_deg(g.position.latitude_deg);
  out.mutable_position()->set_longitude_deg(g.position.longitude_deg);
  out.mutable_position()->set_height_m(g.position.height_m);
  out.mutable_enu_from_cam()->set_w(g.enu_from_cam.w());
  out.mutable_enu_from_cam()->set_x(g.enu_from_cam.x());
  out.mutable_enu_from_cam()->set_y(g.enu_from_cam.y());
  out.mutable_enu_from_cam()->set_z(g.enu_from_cam.z());
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      out.mutable_position_covariance_enu()->add_values(g.position_covariance(r, c));
    }
  out.set_heading_sigma_deg(pose.heading_sigma_deg);
  return out;
}

std::optional<GnssObservation> ToGnssObservation(const MapContext& map, const v1::Keyframe& k) {
  if (!k.has_gnss()) return std::nullopt;
  const auto& p = k.gnss().position();
  GnssObservation gnss;
  gnss.position_in_enu = map.frame.ToEnu({p.latitude_deg(), p.longitude_deg(), p.height_m()});
  gnss.horizontal_sigma_m = k.gnss().horizontal_sigma_m();
  gnss.vertical_sigma_m = k.gnss().vertical_sigma_m();
  return gnss;
}

KeyframeInput ToKeyframeInput(const MapContext& map, const v1::Keyframe& k) {
  KeyframeInput input;
  input.seq = k.seq();
  input.timestamp_s = k.timestamp_s();
  const auto& q = k.vo_from_cam().rotation();
  const auto& t = k.vo_from_cam().translation();
  input.vo_from_cam = Rigid3d(Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).normalized(),
                              Eigen::Vector3d(t.x(), t.y(), t.z()));
  input.vo_segment = k.vo_segment();
  input.gnss = ToGnssObservation(map, k);
  // The camera attitude (a keyframe's CameraAttitude, or its body AttitudePrior through the
  // session's camera mount) is set by the Session, which knows the mount.
  return input;
}

}  // namespace geoloc
