// Synthetic marker images for the marker engine's tests, evaluation and benchmark: ArUco
// markers (cv::aruco::drawMarker with a white quiet zone) warped by their true homography into
// a pinhole camera image over a textured background, then blurred and noised (seeded).
// Distortion-free cameras only (the homography is exact only without distortion).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <opencv2/aruco.hpp>
#include <opencv2/core.hpp>

#include "common/geometry/rigid3.h"
#include "common/image/camera_model.h"

namespace geoloc::testing {

struct SyntheticMarker {
  int id = 0;
  double size_m = 0.2;         // black-border side
  Rigid3d world_from_marker;   // marker frame: x right, y up, z out of the marker
};

struct MarkerRenderOptions {
  double blur_sigma_px = 0.7;   // Gaussian blur after warping (optics)
  double noise_sigma = 3.0;     // additive Gaussian grey-level noise
  double min_depth_m = 0.1;     // a marker with any quiet-zone corner nearer is not drawn
  uint64_t seed = 1;
};

// A 8-bit grey texture (blurred random blobs around mid grey) of `size`, seeded.
cv::Mat MakeTexturedBackground(const cv::Size& size, uint64_t seed);

// The raw pixels of a marker's corners (TL, TR, BR, BL) under cam_from_marker.
std::array<cv::Point2d, 4> ProjectMarkerCorners(const CameraModel& camera,
                                                const Rigid3d& cam_from_marker, double size_m);

// Renders `markers` seen from cam_from_world over `background` (grey, camera-sized).
// `drawn_ids` (optional) gets the ids of markers fully inside the image and in front.
cv::Mat RenderMarkers(const cv::Mat& background, const CameraModel& camera,
                      const Rigid3d& cam_from_world, const std::vector<SyntheticMarker>& markers,
                      const cv::Ptr<cv::aruco::Dictionary>& dictionary,
                      const MarkerRenderOptions& options, std::vector<int>* drawn_ids = nullptr);

// A distortion-free 640x480 camera with focal length `focal_px`, principal point at the centre.
CameraModel SyntheticCamera640(double focal_px = 500);

}  // namespace geoloc::testing
