// Marker point from metric detections (see marker_point_fusion.h).
#include "engine/localization/markers/marker_point_fusion.h"

#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "absl/strings/str_cat.h"

namespace geoloc {

absl::Status MarkerPointFusionOptions::Validate() const {
  if (!(vo_sigma > 0) || !(fixed_vo_per_metre > 0) || !(chi2_gate > 0)) {
    return absl::InvalidArgumentError("vo_sigma, fixed_vo_per_metre and chi2_gate must be > 0");
  }
  if (iterations < 1) return absl::InvalidArgumentError("iterations must be >= 1");
  if (min_detections < 2) return absl::InvalidArgumentError("min_detections must be >= 2");
  return absl::OkStatus();
}

absl::StatusOr<MarkerPointFusion> FuseMarkerDetections(const std::vector<MetricDetection>& detections,
                                                       const MarkerPointFusionOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  const int n = static_cast<int>(detections.size());
  if (n < options.min_detections) {
    return absl::InvalidArgumentError(absl::StrCat("need at least ", options.min_detections,
                                                   " detections, got ", n));
  }
  for (const MetricDetection& d : detections) {
    if (!d.vo_from_cam.translation.allFinite() || !d.marker_in_cam.allFinite() ||
        !d.covariance.allFinite() || !IsValidRotation(d.vo_from_cam.rotation)) {
      return absl::InvalidArgumentError("non-finite detection");
    }
  }
  std::vector<Eigen::Vector3d> c(n), v(n);  // camera centre, metric marker offset in VO axes
  std::vector<Eigen::Matrix3d> cov(n);
  for (int k = 0; k < n; ++k) {
    const Eigen::Matrix3d r = detections[k].vo_from_cam.rotation.toRotationMatrix();
    c[k] = detections[k].vo_from_cam.translation;
    v[k] = r * detections[k].marker_in_cam;
    cov[k] = r * detections[k].covariance * r.transpose();
  }
  MarkerPointFusion out;
  double lambda = options.fixed_vo_per_metre;
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  Eigen::Matrix4d info = Eigen::Matrix4d::Zero();
  std::vector<double> robust(n, 1.0), chi2(n, 0.0);
  std::vector<bool> use(n, true);
  // One weighted solve: x = [m; lambda] (lambda fixed when !estimate_scale); unit weights
  // (first pass) or robust * W_k.
  auto solve = [&](bool unit_weights) -> absl::Status {
    Eigen::Matrix4d a = Eigen::Matrix4d::Zero();
    Eigen::Vector4d b = Eigen::Vector4d::Zero();
    int used = 0;
    for (int k = 0; k < n; ++k) {
      if (!use[k]) continue;
      const Eigen::Matrix3d w =
          unit_weights ? Eigen::Matrix3d::Identity()
                       : Eigen::Matrix3d(robust[k] * (lambda * lambda * cov[k] + options.vo_sigma *
                                                      options.vo_sigma * Eigen::Matrix3d::Identity())
                                                         .inverse());
      // Residual r = c + lambda v - m = J x + c, J = [-I, v].
      Eigen::Matrix<double, 3, 4> j;
      j.leftCols<3>() = -Eigen::Matrix3d::Identity();
      j.col(3) = options.estimate_scale ? v[k] : Eigen::Vector3d::Zero();
      const Eigen::Vector3d rhs = options.estimate_scale ? Eigen::Vector3d(-c[k]) : Eigen::Vector3d(-c[k] - lambda * v[k]);
      a += j.transpose() * w * j;
      b += j.transpose() * w * rhs;
      ++used;
    }
    if (used < options.min_detections) {
      return absl::FailedPreconditionError(absl::StrCat("only ", used, " detections pass the gate"));
    }
    if (options.estimate_scale) {
      Eigen::FullPivLU<Eigen::Matrix4d> lu(a);
      if (!lu.isInvertible()) return absl::FailedPreconditionError("singular marker geometry");
      const Eigen::Vector4d x = lu.solve(b);
      if (!(x(3) > 0)) return absl::FailedPreconditionError("non-positive VO scale");
      m = x.head<3>();
      lambda = x(3);
    } else {
      Eigen::FullPivLU<Eigen::Matrix3d> lu(a.topLeftCorner<3, 3>());
      if (!lu.isInvertible()) return absl::FailedPreconditionError("singular marker geometry");
      m = lu.solve(b.head<3>());
    }
    info = a;
    for (int k = 0; k < n; ++k) {
      const Eigen::Vector3d r = c[k] + lambda * v[k] - m;
      const Eigen::Matrix3d s = lambda * lambda * cov[k] +
                                options.vo_sigma * options.vo_sigma * Eigen::Matrix3d::Identity();
      chi2[k] = r.dot(s.ldlt().solve(r));
    }
    return absl::OkStatus();
  };
  if (absl::Status s = solve(true); !s.ok()) return s;
  // IRLS with a Cauchy weight on the Mahalanobis distance, then the inliers alone.
  for (int it = 0; it < options.iterations; ++it) {
    for (int k = 0; k < n; ++k) robust[k] = 1 / (1 + chi2[k] / options.chi2_gate);
    if (absl::Status s = solve(false); !s.ok()) return s;
  }
  for (int k = 0; k < n; ++k) {
    use[k] = chi2[k] <= options.chi2_gate;
    robust[k] = 1;
  }
  if (absl::Status s = solve(false); !s.ok()) return s;
  out.inliers = use;
  out.point = m;
  out.vo_per_metre = lambda;
  out.inlier_count = 0;
  for (bool b : out.inliers) out.inlier_count += b;
  if (options.estimate_scale) {
    out.covariance = info.inverse();
  } else {
    out.covariance.topLeftCorner<3, 3>() = info.topLeftCorner<3, 3>().inverse();
  }
  return out;
}

}  // namespace geoloc
