// camera.yaml of a flight directory: a YAML subset parsed by hand (the client links no
// yaml-cpp). One `key: value` per line, '#' comments, keys width, height, fx, fy, cx, cy
// (required), `distortion: [k1, k2, p1, p2, k3]` (optional; 0, 4, 5 or 8 values, OpenCV
// order) and `model: pinhole` (optional). Anything else is an error naming file and line.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "geoloc/v1/common.pb.h"

namespace geoloc {

// Parses camera.yaml text; `path` is only used in error messages.
absl::StatusOr<v1::CameraIntrinsics> ParseCameraYaml(const std::string& text,
                                                     const std::string& path);
// Reads and parses the file at `path`.
absl::StatusOr<v1::CameraIntrinsics> ReadCameraYaml(const std::string& path);
// Checks the ranges documented in common.proto CameraIntrinsics.
absl::Status ValidateCamera(const v1::CameraIntrinsics& camera);

}  // namespace geoloc
