// Conversions between the engine's types (map ENU frame, Eigen) and the wire's (WGS84,
// ENU at the pose's own position): fused poses out, GNSS priors in.
#pragma once

#include <optional>

#include "engine/fusion/fusion_types.h"
#include "geoloc/v1/localization.pb.h"
#include "server/map_context.h"

namespace geoloc {

// The wire pose of a fused pose: WGS84 position (ellipsoidal height), orientation and
// covariance re-expressed in the ENU frame at that position. Position fields stay unset when
// the pose is not initialised.
v1::KeyframePose ToWirePose(const MapContext& map, const FusedPose& pose);

// A keyframe's GNSS prior in the map's ENU frame; nullopt when absent.
std::optional<GnssObservation> ToGnssObservation(const MapContext& map, const v1::Keyframe& k);

// Fusion's view of a keyframe (VO pose, segment, GNSS; the session adds the camera attitude).
KeyframeInput ToKeyframeInput(const MapContext& map, const v1::Keyframe& keyframe);

}  // namespace geoloc
