// camera.yaml of a flight directory, read with yaml-cpp (any valid YAML: block or flow maps
// and lists, comments, quotes). Two layouts:
//  * geoloc: width, height, fx, fy, cx, cy (pixels, required), `distortion: [k1, k2, p1, p2, k3]`
//    (optional; 0, 4, 5 or 8 values, OpenCV order) and `model: pinhole` (optional);
//  * ROS camera_info (camera_calibration's ost.yaml): image_width, image_height,
//    camera_matrix {rows: 3, cols: 3, data: [fx, 0, cx, 0, fy, cy, 0, 0, 1]}, optional
//    distortion_model (plumb_bob: 5, rational_polynomial: 8 coefficients, OpenCV order) with
//    distortion_coefficients {data: [...]}; camera_name, rectification_matrix and
//    projection_matrix are accepted and ignored (the frames are the raw images).
// Unknown, duplicate, missing or ill-typed keys are errors naming the file and line.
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
