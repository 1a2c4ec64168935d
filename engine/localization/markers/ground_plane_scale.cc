// Ground-plane VO scale (see ground_plane_scale.h).
#include "engine/localization/markers/ground_plane_scale.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include "absl/strings/str_cat.h"

namespace geoloc {

absl::Status GroundPlaneScaleOptions::Validate() const {
  if (!(max_distance_m > 0) || !(inlier_threshold_m > 0) || !(min_height_m > 0) || !(height_sigma_m > 0)) {
    return absl::InvalidArgumentError(
        "ground plane scale: max_distance_m, inlier_threshold_m, min_height_m and height_sigma_m must be > 0");
  }
  if (iterations < 1 || min_inliers < 3) {
    return absl::InvalidArgumentError("ground plane scale: iterations must be >= 1 and min_inliers >= 3");
  }
  if (!(max_normal_angle_deg > 0 && max_normal_angle_deg <= 90)) {
    return absl::InvalidArgumentError("ground plane scale: max_normal_angle_deg must be in (0, 90]");
  }
  return absl::OkStatus();
}

absl::StatusOr<GroundHeight> MeasureGroundHeight(const Eigen::Vector3d& camera_centre_vo,
                                                 const std::vector<Eigen::Vector3d>& map_points_vo,
                                                 const Eigen::Vector3d& reference_normal,
                                                 double metres_per_vo_unit_guess,
                                                 const GroundPlaneScaleOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (!camera_centre_vo.allFinite() || !reference_normal.allFinite() || reference_normal.norm() < 1e-12 ||
      !(metres_per_vo_unit_guess > 0) || !std::isfinite(metres_per_vo_unit_guess)) {
    return absl::InvalidArgumentError(
        "ground plane scale: the camera, the reference normal and the scale guess must be finite (guess > 0)");
  }
  const double vo_per_metre = 1 / metres_per_vo_unit_guess;
  const Eigen::Vector3d up = reference_normal.normalized();
  std::vector<Eigen::Vector3d> near;
  for (const Eigen::Vector3d& p : map_points_vo) {
    if (!p.allFinite()) return absl::InvalidArgumentError("ground plane scale: non-finite map point");
    // Below the camera (the floor) and within range.
    if ((p - camera_centre_vo).norm() <= options.max_distance_m * vo_per_metre &&
        up.dot(camera_centre_vo - p) > 0) {
      near.push_back(p);
    }
  }
  PlaneFitOptions fit;
  fit.inlier_threshold = options.inlier_threshold_m * vo_per_metre;
  fit.iterations = options.iterations;
  fit.min_inliers = options.min_inliers;
  fit.seed = options.seed;
  auto plane = FitPlaneRansac(near, fit);
  if (!plane.ok()) return plane.status();
  Eigen::Vector3d normal = plane->normal;
  double offset = plane->offset;
  if (normal.dot(up) < 0) normal = -normal, offset = -offset;
  const double angle_deg = std::acos(std::clamp(normal.dot(up), -1.0, 1.0)) * 180 / M_PI;
  if (angle_deg > options.max_normal_angle_deg) {
    return absl::FailedPreconditionError(absl::StrCat("ground plane scale: plane normal ", angle_deg,
                                                      " deg off the reference floor normal (max ",
                                                      options.max_normal_angle_deg, ")"));
  }
  GroundHeight out;
  out.normal = normal;
  out.height_vo = normal.dot(camera_centre_vo) + offset;
  out.inliers = static_cast<int>(plane->inliers.size());
  if (!(out.height_vo >= options.min_height_m * vo_per_metre)) {
    return absl::FailedPreconditionError(absl::StrCat("ground plane scale: camera ",
                                                      out.height_vo * metres_per_vo_unit_guess,
                                                      " m above the plane (min ", options.min_height_m, ")"));
  }
  const PlaneFitSigmas sigmas = PlaneSigmas(near, *plane, camera_centre_vo - out.height_vo * normal);
  out.sigma_vo = sigmas.offset_at_point;
  out.normal_sigma_rad = sigmas.normal_rad;
  return out;
}

PlaneFitSigmas PlaneSigmas(const std::vector<Eigen::Vector3d>& points, const Plane& plane, const Eigen::Vector3d& at) {
  // Standard error of the least-squares plane at `at`: rms^2 (1/N + the in-plane offset of `at`
  // from the inliers' mean over their in-plane scatter); of its normal: rms / sqrt(scatter).
  PlaneFitSigmas out;
  const int n = static_cast<int>(plane.inliers.size());
  if (n < 3) return out;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int i : plane.inliers) mean += points[i];
  mean /= n;
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (int i : plane.inliers) scatter += (points[i] - mean) * (points[i] - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  // The RMS of a fit on N points underestimates the noise by N / (N - 3).
  const double noise = plane.rms * std::sqrt(n / std::max(1.0, n - 3.0));
  double leverage = 1.0 / n;
  for (int axis = 1; axis < 3; ++axis) {  // the two in-plane directions
    const double a = eig.eigenvectors().col(axis).dot(at - mean);
    if (eig.eigenvalues()(axis) > 0) leverage += a * a / eig.eigenvalues()(axis);
  }
  out.offset_at_point = noise * std::sqrt(leverage);
  out.normal_rad = eig.eigenvalues()(1) > 0 ? noise / std::sqrt(eig.eigenvalues()(1)) : M_PI;
  return out;
}

Eigen::Vector2d FloorTiltVector(const Eigen::Vector3d& floor_normal, const Eigen::Vector3d& reference_normal) {
  const Eigen::Vector3d ref = reference_normal.normalized();
  const Eigen::AngleAxisd aa(NormalAlignmentRotation(floor_normal.normalized(), ref));
  const Eigen::Vector3d w = aa.angle() * aa.axis();
  const Eigen::Vector3d e1 = ref.unitOrthogonal(), e2 = ref.cross(e1);
  return Eigen::Vector2d(e1.dot(w), e2.dot(w));
}

Eigen::Quaterniond FloorTiltRotation(const Eigen::Vector2d& tilt, const Eigen::Vector3d& reference_normal) {
  const Eigen::Vector3d ref = reference_normal.normalized();
  const Eigen::Vector3d e1 = ref.unitOrthogonal(), e2 = ref.cross(e1);
  const Eigen::Vector3d w = tilt.x() * e1 + tilt.y() * e2;
  const double a = w.norm();
  if (a < 1e-15) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(a, w / a));
}

absl::StatusOr<double> MetricCameraHeight(const Eigen::Vector3d& marker_in_cam, const Eigen::Vector3d& floor_normal_in_cam) {
  if (!marker_in_cam.allFinite() || !floor_normal_in_cam.allFinite() || floor_normal_in_cam.norm() < 1e-12) {
    return absl::InvalidArgumentError("metric camera height: non-finite marker or zero floor normal");
  }
  return std::abs(floor_normal_in_cam.normalized().dot(marker_in_cam));
}

absl::StatusOr<LogScaleObservation> GroundPlaneLogScale(int keyframe, const GroundHeight& height,
                                                        double reference_height_m,
                                                        const GroundPlaneScaleOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (!(height.height_vo > 0) || !std::isfinite(height.height_vo) || !(reference_height_m > 0) ||
      !std::isfinite(reference_height_m) || !(height.sigma_vo >= 0)) {
    return absl::InvalidArgumentError("ground plane scale: heights must be positive and finite");
  }
  LogScaleObservation o;
  o.keyframe = keyframe;
  o.log_scale = std::log(reference_height_m / height.height_vo);
  o.sigma = std::hypot(options.height_sigma_m / reference_height_m, height.sigma_vo / height.height_vo);
  return o;
}

absl::Status GroundScaleSmootherOptions::Validate() const {
  if (!(walk_sigma > 0) || !(height_sigma > 0) || !(height_correlation_keyframes > 0) || !(cauchy_k > 0) ||
      robust_rounds < 0) {
    return absl::InvalidArgumentError(
        "ground scale smoother: walk_sigma, height_sigma, height_correlation_keyframes and cauchy_k must be > 0, "
        "robust_rounds >= 0");
  }
  return absl::OkStatus();
}

absl::StatusOr<GroundScaleSmoothing> SmoothLogScaleWithGroundHeight(
    int n, const std::vector<LogScaleObservation>& marker_observations,
    const std::vector<LogScaleObservation>& ground_observations, const GroundScaleSmootherOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (n < 1) return absl::InvalidArgumentError("ground scale smoother: empty path");
  if (marker_observations.empty()) return absl::InvalidArgumentError("ground scale smoother: no marker observation");
  for (const auto* list : {&marker_observations, &ground_observations}) {
    for (const LogScaleObservation& o : *list) {
      if (o.keyframe < 0 || o.keyframe >= n) {
        return absl::InvalidArgumentError(
            absl::StrCat("ground scale smoother: observation at keyframe ", o.keyframe, " outside the path of ", n));
      }
      if (!std::isfinite(o.log_scale) || !(o.sigma > 0) || !std::isfinite(o.sigma)) {
        return absl::InvalidArgumentError("ground scale smoother: observations need a finite value and sigma > 0");
      }
    }
  }
  // Unknowns interleaved (x_k at 2k, eta_k at 2k + 1): a band matrix.
  const int m = 2 * n;
  const double q_walk = 1 / (options.walk_sigma * options.walk_sigma);
  const double phi = std::exp(-1 / options.height_correlation_keyframes);
  const double q_eta0 = 1 / (options.height_sigma * options.height_sigma);
  const double q_eta = q_eta0 / (1 - phi * phi);
  std::vector<double> w_marker(marker_observations.size(), 1.0), w_ground(ground_observations.size(), 1.0);
  GroundScaleSmoothing out;
  for (int round = 0; round <= options.robust_rounds; ++round) {
    std::vector<Eigen::Triplet<double>> triplets;
    Eigen::VectorXd b = Eigen::VectorXd::Zero(m);
    // Adds w (a . u - z)^2 for a sparse row a given as (index, coefficient) pairs.
    auto add = [&](std::initializer_list<std::pair<int, double>> row, double z, double w) {
      for (const auto& [i, ai] : row) {
        b(i) += w * ai * z;
        for (const auto& [j, aj] : row) triplets.emplace_back(i, j, w * ai * aj);
      }
    };
    add({{1, 1.0}}, 0.0, q_eta0);
    for (int k = 1; k < n; ++k) {
      add({{2 * k, 1.0}, {2 * k - 2, -1.0}}, 0.0, q_walk);
      add({{2 * k + 1, 1.0}, {2 * k - 1, -phi}}, 0.0, q_eta);
    }
    for (size_t i = 0; i < marker_observations.size(); ++i) {
      const LogScaleObservation& o = marker_observations[i];
      add({{2 * o.keyframe, 1.0}}, o.log_scale, w_marker[i] / (o.sigma * o.sigma));
    }
    for (size_t i = 0; i < ground_observations.size(); ++i) {
      const LogScaleObservation& o = ground_observations[i];
      add({{2 * o.keyframe, 1.0}, {2 * o.keyframe + 1, -1.0}}, o.log_scale, w_ground[i] / (o.sigma * o.sigma));
    }
    Eigen::SparseMatrix<double> a(m, m);
    a.setFromTriplets(triplets.begin(), triplets.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(a);
    if (solver.info() != Eigen::Success) return absl::InternalError("ground scale smoother: singular system");
    const Eigen::VectorXd u = solver.solve(b);
    out.log_scale.assign(n, 0.0);
    out.log_height.assign(n, 0.0);
    for (int k = 0; k < n; ++k) out.log_scale[k] = u(2 * k), out.log_height[k] = u(2 * k + 1);
    if (round == options.robust_rounds) break;
    auto cauchy = [&](double residual, double sigma) {
      const double r = residual / (sigma * options.cauchy_k);
      return 1 / (1 + r * r);
    };
    for (size_t i = 0; i < marker_observations.size(); ++i) {
      const LogScaleObservation& o = marker_observations[i];
      w_marker[i] = cauchy(out.log_scale[o.keyframe] - o.log_scale, o.sigma);
    }
    for (size_t i = 0; i < ground_observations.size(); ++i) {
      const LogScaleObservation& o = ground_observations[i];
      w_ground[i] = cauchy(out.log_scale[o.keyframe] - out.log_height[o.keyframe] - o.log_scale, o.sigma);
    }
  }
  return out;
}

}  // namespace geoloc
