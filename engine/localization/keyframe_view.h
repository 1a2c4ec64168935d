// The keyframe as the registrar matches it against the orthophoto: either scaled (the raw image
// resized to about the ortho's ground resolution) or rectified (warped by the prior pose onto
// the ground plane at a chosen ground resolution, so ortho and keyframe features see the same
// scale and perspective). Both map view pixels back to raw and
// undistorted full-resolution keyframe pixels.
#pragma once

#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "common/geometry/rigid3.h"
#include "engine/localization/ortho_types.h"

namespace geoloc {

struct KeyframeView {
  cv::Mat gray;   // CV_8UC1 image features are extracted from
  cv::Mat mask;   // CV_8UC1, non-zero = usable; empty = everything
  cv::Mat valid;  // CV_8UC1 pixels with image content; empty = all
  bool rectified = false;
  double scale = 1;  // scaled views: view px = scale * (raw px + 0.5) - 0.5
  cv::Matx33d undistorted_from_view = cv::Matx33d::eye();  // rectified views: homography
  cv::Matx33d enu_from_view = cv::Matx33d::eye();          // rectified: (E, N, 1) of view px
  double gsd_m = 0;  // rectified: ground sample distance of the view

  // Raw (distorted) and undistorted full-resolution pixels of view pixels.
  std::vector<cv::Point2d> RawPixels(const std::vector<cv::Point2f>& view_px,
                                     const CameraModel& camera) const;
  std::vector<cv::Point2d> UndistortedPixels(const std::vector<cv::Point2f>& view_px,
                                             const CameraModel& camera) const;
  // Homography from view pixels to undistorted full-resolution pixels. For scaled views this
  // ignores lens distortion (the model is fitted on undistorted points instead).
  cv::Matx33d UndistortedFromViewHomography() const;
};

// The raw grey keyframe resized by `scale` (<= 1), with detection boxes (grown by margin_px)
// masked out when `detections` is non-empty.
KeyframeView MakeScaledView(const cv::Mat& gray, double scale,
                            const std::vector<DetectionBox>& detections, double margin_px);

// The keyframe warped onto the plane up = ground_up_m seen from `prior_enu_from_cam`, at
// `gsd_m` per pixel: north-up like the ortho, or (north_up false) along the image x axis and
// its perpendicular on the ground, which hugs the footprint (fewer pixels, faster) but matched
// worse on simulated flights. View pixels map to ENU through enu_from_view. nullopt when an image
// corner does not reach the ground within `max_radius_m` of the camera's nadir point or the view
// would exceed max_side_px.
std::optional<KeyframeView> MakeRectifiedView(const cv::Mat& gray, const CameraModel& camera,
                                              const Rigid3d& prior_enu_from_cam, double ground_up_m,
                                              double gsd_m, double max_radius_m, int max_side_px,
                                              const std::vector<DetectionBox>& detections,
                                              double margin_px, bool north_up = true);

}  // namespace geoloc
