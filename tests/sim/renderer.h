// Per-pixel ray-casting renderer: for each (supersampled) pixel the undistorted camera ray is
// cast into a Scene and shaded, then averaged (box filter) for anti-aliasing. Distortion is
// exact because rays come from CameraModel::PixelRay. Deterministic; rows run in parallel.
#pragma once

#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "common/geometry/rigid3.h"
#include "tests/sim/camera_model.h"
#include "tests/sim/scene.h"

namespace geoloc::sim {

struct RenderOptions {
  int supersample = 2;           // samples per pixel along each axis
  double max_distance_m = 2500;  // rays beyond this see the sky
  int threads = 0;               // 0 = hardware concurrency
  // Adaptive anti-aliasing: one ray through each pixel centre first, then the full
  // supersample x supersample rays only where a pixel differs from a 4-neighbour (another
  // surface, or a colour step above adaptive_contrast levels): edges and texture detail keep
  // their anti-aliasing, flat areas cost one ray. Off = every pixel supersampled.
  bool adaptive = false;
  float adaptive_contrast = 12;
};

class Renderer {
 public:
  Renderer(const CameraModel& camera, const RenderOptions& options);
  // BGR image (CV_8UC3) of `scene` seen by a camera at `enu_from_cam`.
  cv::Mat Render(const Scene& scene, const Rigid3d& enu_from_cam) const;
  const CameraModel& camera() const { return camera_; }

 private:
  CameraModel camera_;
  RenderOptions options_;
  std::vector<Eigen::Vector3d> rays_;  // unit rays in camera coordinates, subsample order
  std::vector<Eigen::Vector3d> centre_rays_;  // adaptive: one per pixel centre
};

}  // namespace geoloc::sim
