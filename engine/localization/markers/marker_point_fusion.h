// A marker's position from its metric detections along a VO path (issue 13; extends the seed's
// ray convergence, section 2.4, with the PnP depth that the marker's printed size gives): each
// detection k puts the marker at c_k + lambda R_k t_k (c_k, R_k: the camera in the VO frame;
// t_k: the PnP marker centre in the camera, metres; lambda: VO units per metre), so the
// marker point m and lambda solve the weighted linear least squares
//   min sum_k (c_k + lambda R_k t_k - m)^T W_k (c_k + lambda R_k t_k - m),
//   W_k = (lambda^2 R_k Sigma_k R_k^T + sigma_vo^2 I)^-1
// (Sigma_k: the PnP translation covariance, so the precise bearing and the less precise depth
// are weighted as the detection predicts), iterated for the weights with a Cauchy weight on
// the Mahalanobis distance, then solved again without the detections beyond a chi-square gate. With lambda fixed (a metric path) it is the covariance-weighted mean.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/geometry/rigid3.h"

namespace geoloc {

struct MetricDetection {
  Rigid3d vo_from_cam;
  Eigen::Vector3d marker_in_cam = Eigen::Vector3d::Zero();           // PnP, metres
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity() * 1e-4;  // of marker_in_cam, m^2
};

struct MarkerPointFusionOptions {
  bool estimate_scale = true;  // false: lambda = fixed_vo_per_metre
  double fixed_vo_per_metre = 1;
  double vo_sigma = 0.01;      // VO camera-centre noise, VO units
  int iterations = 5;
  double chi2_gate = 16.27;    // 3 dof, 0.1 %
  int min_detections = 2;

  // INVALID_ARGUMENT for non-positive sigma / scale, iterations < 1, min_detections < 2.
  absl::Status Validate() const;
};

struct MarkerPointFusion {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();        // VO frame
  double vo_per_metre = 0;                                // lambda
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Zero();   // [m, lambda]
  std::vector<bool> inliers;
  int inlier_count = 0;
};

// INVALID_ARGUMENT for bad options, non-finite input or fewer than min_detections;
// FAILED_PRECONDITION when fewer than min_detections pass the gate or the system is singular
// (e.g. estimate_scale with all cameras on one line through the marker).
absl::StatusOr<MarkerPointFusion> FuseMarkerDetections(const std::vector<MetricDetection>& detections,
                                                       const MarkerPointFusionOptions& options = {});

}  // namespace geoloc
