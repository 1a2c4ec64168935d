// Multiple line convergence (seed 002 sec. 2.4, eq. 8-14): the point nearest, in least
// squares, to rays from camera centres through a marker's centre, S p = C with
// S = sum w_i (I - n_i n_i^T), C = sum w_i (I - n_i n_i^T) a_i, made robust by a seeded RANSAC
// over ray pairs and iteratively reweighted least squares (Huber or Cauchy), with a covariance
// from the ray geometry and the residuals, and a refusal when the rays are near-parallel.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace geoloc {

// A ray a + s n, s > 0 (any frame, any unit; n need not be unit length on input).
struct Ray {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
};

enum class RayLoss { kNone, kHuber, kCauchy };

struct LineConvergenceOptions {
  // Residual of ray i: its perpendicular distance d_i (the seed's eq. 8) or, when
  // angular_residuals, d_i / range_i (radians; rays from far cameras then weigh less, as their
  // pixel noise predicts).
  bool angular_residuals = true;
  RayLoss loss = RayLoss::kCauchy;
  // Loss scale: loss_k times the robust (MAD) residual spread, at least min_loss_scale (in the
  // residual's unit: radians, or the frame's unit when !angular_residuals).
  double loss_k = 2.5;
  double min_loss_scale = 1e-3;
  int max_iterations = 30;
  // RANSAC over ray pairs before the reweighting (0 iterations: start from the plain LS point).
  int ransac_iterations = 200;
  double ransac_threshold = 0.01;  // residual unit, as min_loss_scale
  uint64_t seed = 1;
  // Refuse (FAILED_PRECONDITION) when the largest angle between two inlier rays is below this.
  double min_baseline_angle_deg = 2.0;
  int min_rays = 2;
  // Rays with robust weight below this are reported as outliers.
  double outlier_weight = 0.1;
  // Floor of the residual sigma used by the covariance (residual unit).
  double min_sigma = 1e-4;

  // INVALID_ARGUMENT for non-positive scales, iterations < 0, min_rays < 2, angle outside
  // [0, 90).
  absl::Status Validate() const;
};

struct LineConvergence {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  // frame unit^2
  std::vector<double> residuals;  // per input ray, in the residual unit
  std::vector<bool> inliers;      // per input ray
  int inlier_count = 0;
  double sigma = 0;               // residual sigma used by the covariance (residual unit)
  double max_baseline_angle_rad = 0;  // largest angle between two inlier rays
  double min_eigenvalue = 0;      // of S / sum w over the inliers, in [0, 1]: 0 = parallel
  int iterations = 0;
};

// Plain least-squares point of eq. 14 (p = S^+ C, unit weights, perpendicular distances).
// INVALID_ARGUMENT for fewer than 2 rays or a zero / non-finite direction.
absl::StatusOr<Eigen::Vector3d> LeastSquaresRayPoint(const std::vector<Ray>& rays);

// Sum of squared perpendicular distances of `point` to the rays' lines (the seed's eq. 9).
double SumSquaredRayDistances(const std::vector<Ray>& rays, const Eigen::Vector3d& point);

// The robust convergence point. INVALID_ARGUMENT for bad options, non-finite rays or fewer than
// min_rays; FAILED_PRECONDITION when fewer than min_rays inliers remain, the inlier rays are
// near-parallel (below min_baseline_angle_deg) or the point lies behind the inlier cameras.
absl::StatusOr<LineConvergence> ConvergeRays(const std::vector<Ray>& rays,
                                             const LineConvergenceOptions& options = {});

}  // namespace geoloc
