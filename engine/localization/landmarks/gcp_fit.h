// Least-squares fits of image pixels to ground coordinates from ground control points (seed 003
// sec. 2.2-2.3): a general affine (the seed) or a homography, on Hartley-normalised points, with
// the checks the seed asks for (at least three well-spread, non-collinear points, a well
// conditioned system) and the fit's residuals and parameter covariance for error propagation.
#pragma once

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace geoloc {

struct GcpFitOptions {
  bool homography = false;           // 8-dof projective model instead of the 6-dof affine
  double min_spread_ratio = 0.02;    // smallest / largest principal spread of the pixels
  double max_condition_number = 1e4; // of the normalised design matrix
  double max_residual = 0;           // largest residual allowed (target units); 0 = no limit

  absl::Status Validate() const;
};

// A fitted map target = M(source) with its quality figures.
struct GcpFit {
  bool homography = false;
  Eigen::Matrix3d target_from_source = Eigen::Matrix3d::Identity();  // last row 0 0 1 (affine)
  std::vector<double> residuals;  // per point, Euclidean, target units
  double rms = 0, max_residual = 0;
  double sigma = 0;               // residual sigma per axis, sqrt(SSR / (2n - dof)); 0 if exact
  double condition_number = 0;
  double spread_ratio = 0;
  // Affine only: (A^T A)^-1 of the normalised design, for the variance of a mapped point.
  Eigen::Matrix3d normal_inverse = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d source_normaliser = Eigen::Matrix3d::Identity();

  // Maps a source point (affine or projective).
  Eigen::Vector2d Map(const Eigen::Vector2d& source) const;
  // Variance factor f of a mapped point: Var(target axis) = sigma^2 * f (affine; the leverage
  // grows with the distance from the points' centroid). 0 for a homography.
  double Leverage(const Eigen::Vector2d& source) const;
};

// Fits target_from_source. INVALID_ARGUMENT (message naming the failed check and its figure)
// for mismatched sizes, too few points (3 affine, 4 homography), collinear or clustered points,
// an ill-conditioned system or a residual above options.max_residual.
absl::StatusOr<GcpFit> FitGcps(const std::vector<Eigen::Vector2d>& source,
                               const std::vector<Eigen::Vector2d>& target,
                               const GcpFitOptions& options);

}  // namespace geoloc
