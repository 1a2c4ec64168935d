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
#include "engine/localization/ortho_types.h"

namespace geoloc {

struct GroundPoseOptions {
  double outlier_threshold_px = 4.0;  // trimming: residual > max(this, 3 sigma) is dropped
  double min_sigma_px = 0.5;          // floor of the covariance's pixel sigma
  int min_points = 6;
  // Attitude prior (e.g. the gimbal's, through the camera mount): Gauss-Newton adds the error
  // rotation R * prior^-1 split about ENU up into a swing (tilt of the optical axis, sigma
  // prior_sigma_rad) and a twist (heading, sigma prior_yaw_sigma_rad). On flat ground the tilt
  // prior keeps tilt and position apart (a false tilt otherwise buys metres of position).
  // prior_yaw_sigma_rad <= 0 means the tilt sigma; >= pi means heading unknown (no yaw term),
  // so a consumer gimbal's 180-degree-wrong yaw costs nothing. The covariance includes the
  // prior and the tilt-position coupling.
  std::optional<Eigen::Quaterniond> prior_enu_from_cam;
  double prior_sigma_rad = 0.0087;
  double prior_yaw_sigma_rad = 0;
};

struct GroundPose {
  Rigid3d enu_from_cam;
  // [east, north, up, rot_east, rot_north, rot_up]: camera centre (m) and a small rotation
  // applied on the left of enu_from_cam (rad).
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  std::vector<int> inliers;  // indices into the input
  double rms_px = 0;         // reprojection RMS of the inliers
  double sigma_px = 0;       // the pixel sigma the covariance uses
  double reduced_chi2 = 0;   // of the whitened residuals (pixels + prior) at the solution
  double tilt_deviation_rad = 0;  // optical-axis tilt away from the prior's (0 without prior)
  double yaw_deviation_rad = 0;   // heading away from the prior's, [0, pi]
};

// The error rotation `enu_from_cam * prior^-1` split into a swing about a horizontal ENU axis
// (returned as a rotation vector with zero up component: the tilt change of the optical axis)
// and a twist about ENU up (returned as the signed heading change in (-pi, pi]).
void SplitTiltYaw(const Eigen::Quaterniond& enu_from_cam, const Eigen::Quaterniond& prior,
                  Eigen::Vector2d* tilt_rad, double* yaw_rad);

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
