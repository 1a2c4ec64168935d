// Absolute camera pose from image <-> ground correspondences in the map's ENU frame: the
// closed-form pose of a ground-plane homography, PnP (SQPnP + Levenberg-Marquardt with one
// outlier-trimming pass) on ground points with DEM or flat heights, and the pose covariance
// sigma^2 (J^T J)^-1 from the reprojection Jacobian of the inliers.
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/geometry/rigid3.h"
#include "common/localization/ortho_types.h"

namespace geoloc {

struct GroundPoseOptions {
  double outlier_threshold_px = 4.0;  // trimming: residual > max(this, 3 sigma) is dropped
  double min_sigma_px = 0.5;          // floor of the covariance's pixel sigma
  int min_points = 6;
  // Attitude prior (e.g. the autopilot's, through the camera mount): a final Gauss-Newton
  // adds the residual Log(R * prior^-1) / sigma, which keeps tilt and position apart when the
  // ground points cover little of the image; the covariance then includes it.
  std::optional<Eigen::Quaterniond> prior_enu_from_cam;
  double prior_sigma_rad = 0.0087;
};

struct GroundPose {
  Rigid3d enu_from_cam;
  // [east, north, up, rot_east, rot_north, rot_up]: camera centre (m) and a small rotation
  // applied on the left of enu_from_cam (rad).
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  std::vector<int> inliers;  // indices into the input
  double rms_px = 0;         // reprojection RMS of the inliers
  double sigma_px = 0;       // the pixel sigma the covariance uses
};

// Pose of a camera whose undistorted pixels relate to ground points (east, north, ground_up_m)
// by image_from_ground (3x3, (E, N, 1) -> (u, v, 1) up to scale). FAILED_PRECONDITION when the
// homography is singular or puts the ground behind the camera.
absl::StatusOr<Rigid3d> PoseFromGroundHomography(const cv::Matx33d& image_from_ground,
                                                 const cv::Matx33d& K, double ground_up_m);

// Pose from raw (distorted) pixels and their ENU points. INVALID_ARGUMENT for mismatched or
// too few inputs; FAILED_PRECONDITION when PnP fails, fewer than min_points survive trimming,
// or the points end up behind the camera.
absl::StatusOr<GroundPose> EstimateGroundPose(const std::vector<cv::Point2d>& pixels,
                                              const std::vector<Eigen::Vector3d>& points_enu,
                                              const CameraModel& camera,
                                              const GroundPoseOptions& options = {});

// sigma_px^2 (J^T J)^-1 of the reprojection of `points_enu` under `enu_from_cam`; a huge
// diagonal when J^T J is singular.
Eigen::Matrix<double, 6, 6> PoseCovariance(const Rigid3d& enu_from_cam,
                                           const std::vector<Eigen::Vector3d>& points_enu,
                                           const CameraModel& camera, double sigma_px);

}  // namespace geoloc
