// Glue between the wire protocol / session state and the ortho registrar (common/localization):
// camera models, search priors, detections in; fixes and single-photo poses out.
#pragma once

#include <optional>
#include <vector>

#include "common/fusion/fusion_types.h"
#include "common/localization/ortho_types.h"
#include "geoloc/v1/localization.pb.h"
#include "server/map_context.h"

namespace geoloc {

CameraModel ToCameraModel(const v1::CameraIntrinsics& camera);
std::vector<DetectionBox> ToDetectionBoxes(const v1::Keyframe& keyframe);

// The search prior for a keyframe: the fused pose when it is placed and tighter than the GNSS
// prior, else the GNSS prior; nullopt when neither exists (no global search in this build).
std::optional<OrthoPrior> SearchPrior(const MapContext& map, const v1::Keyframe& keyframe,
                                      const FusedPose& fused);
// The prior of a single-photo request (GNSS prior + optional AGL); nullopt without a prior.
std::optional<OrthoPrior> SearchPrior(const MapContext& map, const v1::LocalizeFrameRequest& r);

// A fusion fix from a successful registration (camera centre, 3x3 covariance, orientation).
Fix ToFix(uint64_t seq, const OrthoRegistration& registration);

// The wire pose of a single registration (LocalizeFrame, no session): LOCALIZED from ORTHO.
v1::KeyframePose RegistrationToWirePose(const MapContext& map,
                                        const OrthoRegistration& registration);

}  // namespace geoloc
