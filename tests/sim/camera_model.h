// Pinhole camera with OpenCV's 5-coefficient distortion (k1, k2, p1, p2, k3), the model the
// client's camera.yaml describes. Axes: x right, y down, z forward; pixel centres at integers.
#pragma once

#include <string>

#include <Eigen/Core>

namespace geoloc::sim {

struct CameraModel {
  int width = 640;
  int height = 480;
  double fx = 512, fy = 512, cx = 319.5, cy = 239.5;
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;

  // A typical small-drone camera: ~64 deg horizontal field of view, mild barrel distortion.
  static CameraModel Default(int width, int height);

  // Normalized undistorted (x/z, y/z) -> normalized distorted coordinates.
  Eigen::Vector2d Distort(const Eigen::Vector2d& xn) const;
  // Inverse of Distort by fixed-point iteration (exact to ~1e-12 for mild distortion).
  Eigen::Vector2d Undistort(const Eigen::Vector2d& xd) const;
  // Pixel of a point in camera coordinates; false when z <= 1e-6 (behind the camera).
  bool Project(const Eigen::Vector3d& point_in_cam, Eigen::Vector2d* pixel) const;
  // Ray direction (x, y, 1) in camera coordinates through pixel (u, v).
  Eigen::Vector3d PixelRay(double u, double v) const;
  // camera.yaml text (width, height, fx, fy, cx, cy, distortion: [k1, k2, p1, p2, k3]).
  std::string ToYaml() const;
  // The camera scaled to a new image size (intrinsics scale, distortion unchanged).
  CameraModel Resized(int new_width, int new_height) const;
};

}  // namespace geoloc::sim
