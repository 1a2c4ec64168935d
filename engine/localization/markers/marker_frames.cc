// Marker frames (see marker_frames.h).
#include "engine/localization/markers/marker_frames.h"
#include "engine/localization/markers/sample_median.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>
#include <Eigen/LU>

namespace geoloc {
namespace {

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

using markers_internal::SampleMedian;

}  // namespace

absl::StatusOr<VoScale> RobustVoScale(const std::vector<double>& ratios) {
  std::vector<double> valid;
  for (double r : ratios) {
    if (std::isfinite(r) && r > 0) valid.push_back(r);
  }
  if (valid.empty()) return absl::InvalidArgumentError("no positive finite scale ratio");
  VoScale out;
  out.samples = static_cast<int>(valid.size());
  out.metres_per_vo_unit = SampleMedian(valid);
  std::vector<double> dev;
  for (double r : valid) dev.push_back(std::abs(r - out.metres_per_vo_unit));
  out.sigma = 1.4826 * SampleMedian(dev) / std::sqrt(static_cast<double>(valid.size()));
  return out;
}

absl::StatusOr<Sim3d> LocalFromVo(const Rigid3d& vo_from_origin_marker, double metres_per_vo_unit) {
  if (!(metres_per_vo_unit > 0) || !std::isfinite(metres_per_vo_unit)) {
    return absl::InvalidArgumentError("scale must be positive and finite");
  }
  if (!IsValidRotation(vo_from_origin_marker.rotation) ||
      !vo_from_origin_marker.translation.allFinite()) {
    return absl::InvalidArgumentError("invalid origin marker pose");
  }
  // x_local = s * R^T (x_vo - t).
  const Eigen::Quaterniond inv = vo_from_origin_marker.rotation.inverse();
  return Sim3d(metres_per_vo_unit, inv,
               -metres_per_vo_unit * (inv * vo_from_origin_marker.translation));
}

absl::StatusOr<Rigid3d> EnuFromMarker(const MarkerRecord& record, const LocalFrame& enu_frame) {
  const GeodeticPoint position{record.latitude_deg, record.longitude_deg, record.height_m};
  if (absl::Status s = ValidateGeodetic(position); !s.ok()) return s;
  const Eigen::Quaterniond q(record.enu_from_marker_q[0], record.enu_from_marker_q[1],
                             record.enu_from_marker_q[2], record.enu_from_marker_q[3]);
  if (!IsValidRotation(q)) return absl::InvalidArgumentError("marker quaternion is not a rotation");
  return Rigid3d(q.normalized(), enu_frame.ToEnu(position));
}

absl::StatusOr<EnuFromLocal> EstimateEnuFromLocal(const std::vector<Eigen::Vector3d>& local,
                                                  const std::vector<Eigen::Vector3d>& enu,
                                                  double min_sigma_m) {
  if (local.size() != enu.size()) return absl::InvalidArgumentError("point counts differ");
  if (local.size() < 2) return absl::InvalidArgumentError("need at least 2 markers");
  const int n = static_cast<int>(local.size());
  for (int i = 0; i < n; ++i) {
    if (!local[i].allFinite() || !enu[i].allFinite()) {
      return absl::InvalidArgumentError("non-finite marker position");
    }
  }
  // 2-D Umeyama on (x, y) -> (east, north): complex-number form z_e = s e^{i theta} z_l + t.
  Eigen::Vector3d mean_l = Eigen::Vector3d::Zero(), mean_e = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    mean_l += local[i];
    mean_e += enu[i];
  }
  mean_l /= n;
  mean_e /= n;
  double a = 0, b = 0, var_l = 0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d l = (local[i] - mean_l).head<2>(), e = (enu[i] - mean_e).head<2>();
    a += l.dot(e);                       // Re(conj(l) e)
    b += l.x() * e.y() - l.y() * e.x();  // Im(conj(l) e)
    var_l += l.squaredNorm();
  }
  if (var_l < 1e-12) return absl::FailedPreconditionError("markers coincide horizontally");
  const double heading = std::atan2(b, a);
  const double scale = std::hypot(a, b) / var_l;
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(heading, Eigen::Vector3d::UnitZ()));
  EnuFromLocal out;
  out.enu_from_local = Sim3d(scale, rotation, mean_e - scale * (rotation * mean_l));
  // Up: least squares of e_z = s l_z + t_z is the mean (rotation about up keeps z).
  double ssr = 0;
  Eigen::Matrix<double, 5, 5> jtj = Eigen::Matrix<double, 5, 5>::Zero();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d r = out.enu_from_local * local[i] - enu[i];
    out.residuals_m.push_back(r.norm());
    ssr += r.squaredNorm();
    Eigen::Matrix<double, 3, 5> j;
    const Eigen::Vector3d srl = scale * (rotation * local[i]);
    j.col(0) = srl;                                   // d / d log s
    j.col(1) = Eigen::Vector3d::UnitZ().cross(srl);   // d / d heading
    j.rightCols<3>() = Eigen::Matrix3d::Identity();   // d / d t
    jtj += j.transpose() * j;
  }
  out.rms_m = std::sqrt(ssr / n);
  const double dof = 3.0 * n - 5.0;
  out.sigma_m = std::max(min_sigma_m, dof > 0 ? std::sqrt(ssr / dof) : 0.0);
  Eigen::FullPivLU<Eigen::Matrix<double, 5, 5>> lu(jtj);
  out.covariance = lu.isInvertible() ? Eigen::Matrix<double, 5, 5>(out.sigma_m * out.sigma_m * lu.inverse())
                                     : Eigen::Matrix<double, 5, 5>(Eigen::Matrix<double, 5, 5>::Identity() * 1e6);
  return out;
}

EnuPoint GeolocateLocalPoint(const EnuFromLocal& transform, const Eigen::Vector3d& local,
                             const Eigen::Matrix3d& local_covariance) {
  const Sim3d& sim = transform.enu_from_local;
  EnuPoint out;
  out.point = sim * local;
  const Eigen::Matrix3d sr = sim.scale * sim.rotation.toRotationMatrix();
  Eigen::Matrix<double, 3, 5> j;
  const Eigen::Vector3d srl = sr * local;
  j.col(0) = srl;
  j.col(1) = Eigen::Vector3d::UnitZ().cross(srl);
  j.rightCols<3>() = Eigen::Matrix3d::Identity();
  out.covariance = sr * local_covariance * sr.transpose() + j * transform.covariance * j.transpose();
  return out;
}

absl::StatusOr<CameraFix> CameraFixFromKnownMarker(const MarkerDetection& detection,
                                                   const Rigid3d& enu_from_marker,
                                                   double marker_position_sigma_m,
                                                   double marker_rotation_sigma_rad) {
  if (!detection.has_pose) return absl::InvalidArgumentError("detection has no pose");
  const Rigid3d& cam_from_marker = detection.pose.cam_from_marker;
  CameraFix fix;
  fix.enu_from_cam = enu_from_marker * cam_from_marker.Inverse();
  // Camera centre in the marker frame c = -R^T t; with R' = exp(w) R, t' = t + dt:
  // dc = -R^T dt - R^T [t]x w. Rotation enu_R_cam' = exp(-enu_R_cam w) enu_R_cam.
  const Eigen::Matrix3d rt = cam_from_marker.rotation.toRotationMatrix().transpose();
  const Eigen::Matrix3d r_em = enu_from_marker.rotation.toRotationMatrix();
  const Eigen::Matrix3d r_ec = fix.enu_from_cam.rotation.toRotationMatrix();
  Eigen::Matrix<double, 6, 6> j = Eigen::Matrix<double, 6, 6>::Zero();
  j.topLeftCorner<3, 3>() = -r_em * rt;
  j.topRightCorner<3, 3>() = -r_em * rt * Skew(cam_from_marker.translation);
  j.bottomRightCorner<3, 3>() = -r_ec;
  fix.covariance = j * detection.pose.covariance * j.transpose();
  // Survey: marker position shifts the centre; a marker rotation error (left, in ENU) rotates
  // the camera about the marker centre.
  const Eigen::Vector3d lever = fix.enu_from_cam.translation - enu_from_marker.translation;
  Eigen::Matrix<double, 6, 6> js = Eigen::Matrix<double, 6, 6>::Zero();
  js.topLeftCorner<3, 3>() = Eigen::Matrix3d::Identity();
  js.topRightCorner<3, 3>() = -Skew(lever);
  js.bottomRightCorner<3, 3>() = Eigen::Matrix3d::Identity();
  Eigen::Matrix<double, 6, 6> survey = Eigen::Matrix<double, 6, 6>::Zero();
  survey.topLeftCorner<3, 3>().diagonal().setConstant(marker_position_sigma_m * marker_position_sigma_m);
  survey.bottomRightCorner<3, 3>().diagonal().setConstant(marker_rotation_sigma_rad * marker_rotation_sigma_rad);
  fix.covariance += js * survey * js.transpose();
  return fix;
}

}  // namespace geoloc
