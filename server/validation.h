// Checks every client message before anything is persisted: ranges, finiteness, sizes, JPEG
// headers. Each returns INVALID_ARGUMENT with a message naming the offending field.
#pragma once

#include <cstdint>

#include "absl/status/status.h"
#include "geoloc/v1/localization.pb.h"

namespace geoloc {

absl::Status ValidateCamera(const v1::CameraIntrinsics& camera);
absl::Status ValidateSessionStart(const v1::SessionStart& start);
absl::Status ValidateGnssPrior(const v1::GnssPrior& prior);
absl::Status ValidateAttitude(const v1::AttitudePrior& attitude);
// Gimbal angles: finite, |roll| <= 180, pitch in [-90, 90], |yaw| <= 360; tilt sigma in
// (0, 180], yaw sigma finite and > 0 (>= 180 means heading unknown).
absl::Status ValidateCameraAttitude(const v1::CameraAttitude& attitude);
// A rotation quaternion (e.g. SessionStart.body_from_cam): finite, unit norm within 1e-3.
absl::Status ValidateRotation(const v1::Quaternion& q, const std::string& name);
// `last_seq` is the highest seq accepted so far in the session (0 = none).
absl::Status ValidateKeyframe(const v1::Keyframe& keyframe, const v1::CameraIntrinsics& camera,
                              uint64_t last_seq);
// The image of a keyframe or single-photo request: a JPEG whose frame size is the camera's.
absl::Status ValidateJpeg(const std::string& jpeg, const v1::CameraIntrinsics& camera);
absl::Status ValidateLocalizeFrameRequest(const v1::LocalizeFrameRequest& request);

}  // namespace geoloc
