// Conversions between the engine's types (map ENU frame, Eigen) and the wire's (WGS84,
// ENU at the pose's own position): fused poses out, GNSS priors in.
#pragma once

#include <optional>

#include "engine/fusion/fusion_options.h"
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

// A keyframe's AltitudeObservation as one height prior on the camera centre's ENU up (see
// AltitudeInputOptions): the barometric (WGS84 ellipsoidal) height at the keyframe's place,
// and / or the AGL over the map's DEM there (ortho registrar's DEM cache when the ortho engine
// is on, else the store's DEM tiles), fused by inverse variance. The place is the keyframe's
// GNSS, else `latest` (the session's newest fused pose). nullopt when the keyframe has no
// altitude, the options disable it, no place is known yet, or (AGL alone) the map has no DEM
// there. A DEM store error is treated as "no DEM" (the prior is optional; the pose still goes).
std::optional<HeightObservation> ToHeightObservation(const MapContext& map,
                                                     const v1::Keyframe& keyframe,
                                                     const AltitudeInputOptions& options,
                                                     const std::optional<FusedPose>& latest);

// Fusion's view of a keyframe (VO pose, segment, GNSS, height from the altitude observation
// with `altitude` and `latest` as in ToHeightObservation; the session adds the camera attitude).
KeyframeInput ToKeyframeInput(const MapContext& map, const v1::Keyframe& keyframe,
                              const AltitudeInputOptions& altitude = {},
                              const std::optional<FusedPose>& latest = std::nullopt);

}  // namespace geoloc
