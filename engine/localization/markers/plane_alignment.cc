// Plane alignment (see plane_alignment.h).
#include "engine/localization/markers/plane_alignment.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/LU>

#include "absl/strings/str_cat.h"

namespace geoloc {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Least-squares plane of the indexed points (smallest eigenvector of the scatter).
Plane RefitPlane(const std::vector<Eigen::Vector3d>& points, const std::vector<int>& index) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int i : index) mean += points[i];
  mean /= static_cast<double>(index.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (int i : index) scatter += (points[i] - mean) * (points[i] - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  Plane plane;
  plane.normal = eig.eigenvectors().col(0).normalized();
  plane.offset = -plane.normal.dot(mean);
  return plane;
}

}  // namespace

absl::Status PlaneFitOptions::Validate() const {
  if (!(inlier_threshold > 0)) return absl::InvalidArgumentError("inlier_threshold must be > 0");
  if (iterations < 1) return absl::InvalidArgumentError("iterations must be >= 1");
  if (min_inliers < 3) return absl::InvalidArgumentError("min_inliers must be >= 3");
  return absl::OkStatus();
}

absl::Status PlaneAlignmentOptions::Validate() const {
  if (!(radius > 0)) return absl::InvalidArgumentError("radius must be > 0");
  if (!(max_correction_deg > 0 && max_correction_deg <= 180)) {
    return absl::InvalidArgumentError("max_correction_deg must be in (0, 180]");
  }
  return plane.Validate();
}

absl::StatusOr<Plane> FitPlaneRansac(const std::vector<Eigen::Vector3d>& points,
                                     const PlaneFitOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  for (const auto& p : points) {
    if (!p.allFinite()) return absl::InvalidArgumentError("non-finite map point");
  }
  const int n = static_cast<int>(points.size());
  if (n < options.min_inliers) {
    return absl::FailedPreconditionError(
        absl::StrCat("only ", n, " points for a plane (min ", options.min_inliers, ")"));
  }
  std::mt19937_64 rng(options.seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  const double th = options.inlier_threshold, th2 = th * th;
  double best_cost = 1e300;
  Eigen::Vector3d best_normal = Eigen::Vector3d::UnitZ();
  double best_offset = 0;
  for (int it = 0; it < options.iterations; ++it) {
    const int i = pick(rng), j = pick(rng), k = pick(rng);
    if (i == j || j == k || i == k) continue;
    const Eigen::Vector3d normal = (points[j] - points[i]).cross(points[k] - points[i]);
    if (normal.norm() < 1e-12) continue;
    const Eigen::Vector3d unit = normal.normalized();
    const double offset = -unit.dot(points[i]);
    double cost = 0;
    for (const auto& p : points) cost += std::min(th2, std::pow(unit.dot(p) + offset, 2));
    if (cost < best_cost) {
      best_cost = cost;
      best_normal = unit;
      best_offset = offset;
    }
  }
  // Inliers of the best hypothesis, refit, inliers again, refit.
  Plane plane;
  plane.normal = best_normal;
  plane.offset = best_offset;
  for (int round = 0; round < 2; ++round) {
    std::vector<int> inliers;
    for (int i = 0; i < n; ++i) {
      if (std::abs(plane.normal.dot(points[i]) + plane.offset) <= th) inliers.push_back(i);
    }
    if (static_cast<int>(inliers.size()) < options.min_inliers) {
      return absl::FailedPreconditionError(absl::StrCat(
          "best plane has ", inliers.size(), " inliers (min ", options.min_inliers, ")"));
    }
    const Eigen::Vector3d previous = plane.normal;
    plane = RefitPlane(points, inliers);
    if (plane.normal.dot(previous) < 0) {
      plane.normal = -plane.normal;
      plane.offset = -plane.offset;
    }
    plane.inliers = inliers;
  }
  double sum = 0;
  for (int i : plane.inliers) sum += std::pow(plane.normal.dot(points[i]) + plane.offset, 2);
  plane.rms = std::sqrt(sum / plane.inliers.size());
  return plane;
}

Eigen::Matrix3d NormalAlignmentRotation(const Eigen::Vector3d& a_in, const Eigen::Vector3d& b_in) {
  const Eigen::Vector3d a = a_in.normalized(), b = b_in.normalized();
  const double dot = std::clamp(a.dot(b), -1.0, 1.0);
  const double cross = a.cross(b).norm();
  if (cross < 1e-12) {
    if (dot > 0) return Eigen::Matrix3d::Identity();
    const Eigen::Vector3d axis = a.unitOrthogonal();
    return Eigen::AngleAxisd(kPi, axis).toRotationMatrix();
  }
  // eq. 15: G rotates in the (u, v) plane by the angle between A and B.
  Eigen::Matrix3d g;
  g << dot, -cross, 0, cross, dot, 0, 0, 0, 1;
  // eq. 16-19: basis u = A, v = the part of B orthogonal to A, w = B x A; F = (u v w)^-1.
  const Eigen::Vector3d u = a;
  const Eigen::Vector3d v = (b - dot * a).normalized();
  const Eigen::Vector3d w = b.cross(a);
  Eigen::Matrix3d basis;
  basis << u, v, w;
  const Eigen::Matrix3d f = basis.inverse();
  // eq. 20.
  return f.inverse() * g * f;
}

absl::StatusOr<PlaneAlignment> AlignMarkerToPlane(const Rigid3d& frame_from_marker,
                                                  const std::vector<Eigen::Vector3d>& map_points,
                                                  const PlaneAlignmentOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  const Eigen::Vector3d centre = frame_from_marker.translation;
  std::vector<Eigen::Vector3d> local;
  for (const auto& p : map_points) {
    if (p.allFinite() && (p - centre).norm() <= options.radius) local.push_back(p);
  }
  PlaneAlignment out;
  out.local_points = static_cast<int>(local.size());
  auto plane = FitPlaneRansac(local, options.plane);
  if (!plane.ok()) return plane.status();
  const Eigen::Vector3d a = frame_from_marker.rotation * Eigen::Vector3d::UnitZ();
  out.plane = *std::move(plane);
  if (out.plane.normal.dot(a) < 0) {
    out.plane.normal = -out.plane.normal;
    out.plane.offset = -out.plane.offset;
  }
  out.correction_deg = std::acos(std::clamp(a.dot(out.plane.normal), -1.0, 1.0)) * 180 / kPi;
  if (out.correction_deg > options.max_correction_deg) {
    return absl::FailedPreconditionError(absl::StrCat(
        "plane normal ", out.correction_deg, " deg off the marker normal (max ",
        options.max_correction_deg, ")"));
  }
  out.u = NormalAlignmentRotation(a, out.plane.normal);
  const Eigen::Matrix3d corrected = out.u * frame_from_marker.rotation.toRotationMatrix();
  out.frame_from_marker = Rigid3d(Eigen::Quaterniond(corrected).normalized(), centre);
  return out;
}

}  // namespace geoloc
