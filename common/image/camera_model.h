// The keyframe camera every engine shares: a pinhole model with OpenCV distortion, and the
// object detections a client sends with a keyframe (image pixels).
#pragma once

#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

#include "absl/status/status.h"

namespace geoloc {

// Pinhole camera with OpenCV distortion; pixel centres at integer coordinates, axes x right,
// y down, z forward.
struct CameraModel {
  cv::Matx33d K = cv::Matx33d::eye();
  cv::Mat dist;  // empty or 4, 5, 8, 12 or 14 OpenCV coefficients (CV_64F)
  int width = 0, height = 0;

  // INVALID_ARGUMENT for non-positive size or focal length, non-finite values, bad dist shape.
  absl::Status Validate() const;
  // Undistorted pixel (same K) of a raw pixel.
  cv::Point2d Undistort(const cv::Point2d& raw_px) const;
};

// An object detection in the keyframe (YOLO + tracker).
struct DetectionBox {
  uint64_t track_id = 0;
  std::string class_name;
  double x_min_px = 0, y_min_px = 0, x_max_px = 0, y_max_px = 0;  // raw image pixels
  double score = 0;
};

}  // namespace geoloc
