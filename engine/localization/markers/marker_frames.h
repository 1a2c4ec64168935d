// Marker frames (issue 13 item 4): the local metric frame the origin marker defines over the
// VO frame (VO scale from metric detections), the similarity from that local frame to the
// map's ENU from two or more surveyed markers (heading + scale + translation, closed form),
// a camera fix in ENU from one surveyed-marker detection, and unknown points geolocated in ENU,
// all with covariances.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"
#include "common/geometry/rigid3.h"
#include "common/map/reference_store.h"
#include "engine/localization/markers/marker_detector.h"

namespace geoloc {

struct VoScale {
  double metres_per_vo_unit = 0;  // median of the samples
  double sigma = 0;               // robust spread of the median (1.4826 MAD / sqrt(n))
  int samples = 0;
};

// Robust VO scale from per-detection ratios (VoScaleFromDetection). INVALID_ARGUMENT when no
// ratio is positive and finite.
absl::StatusOr<VoScale> RobustVoScale(const std::vector<double>& ratios);

// local_from_vo: the origin marker's frame (origin at its centre, its axes), metric.
// INVALID_ARGUMENT for a non-positive scale or an invalid rotation.
absl::StatusOr<Sim3d> LocalFromVo(const Rigid3d& vo_from_origin_marker, double metres_per_vo_unit);

// A marker's pose in the map's ENU frame from its record (WGS84 centre + enu_from_marker_q).
// INVALID_ARGUMENT for a bad position or quaternion.
absl::StatusOr<Rigid3d> EnuFromMarker(const MarkerRecord& record, const LocalFrame& enu_frame);

struct EnuFromLocal {
  Sim3d enu_from_local;
  // [log scale, heading (rad, about up), t_east, t_north, t_up]: sigma^2 (J^T J)^-1, sigma from
  // the residuals (>= min_sigma_m).
  Eigen::Matrix<double, 5, 5> covariance = Eigen::Matrix<double, 5, 5>::Zero();
  std::vector<double> residuals_m;  // per marker, |enu_from_local * local - enu|
  double rms_m = 0;
  double sigma_m = 0;
};

// Similarity ENU <- local from markers seen in the local frame (their converged positions) and
// surveyed in ENU. The local frame's z is up (the origin marker lies flat after plane
// alignment), so only scale, heading and translation are estimated (closed form: 2-D Umeyama on
// east/north, then up). min_sigma_m floors the residual sigma (e.g. the survey accuracy).
// INVALID_ARGUMENT for mismatched sizes, fewer than 2 markers or non-finite points;
// FAILED_PRECONDITION when the markers coincide horizontally.
absl::StatusOr<EnuFromLocal> EstimateEnuFromLocal(const std::vector<Eigen::Vector3d>& local,
                                                  const std::vector<Eigen::Vector3d>& enu,
                                                  double min_sigma_m = 0.02);

struct EnuPoint {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  // m^2
};

// An unknown marker (or any point) from the local frame to ENU, its covariance from the local
// covariance and the similarity's.
EnuPoint GeolocateLocalPoint(const EnuFromLocal& transform, const Eigen::Vector3d& local,
                             const Eigen::Matrix3d& local_covariance);

struct CameraFix {
  Rigid3d enu_from_cam;
  // [east, north, up, rot_east, rot_north, rot_up]: camera centre (m) and a small rotation on
  // the left of enu_from_cam (rad), as GroundPose.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
};

// The camera pose in ENU from one detection of a surveyed marker: enu_from_marker *
// (cam_from_marker)^-1, the covariance from the detection's and the survey's
// (marker_position_sigma_m on each axis, marker_rotation_sigma_rad about each axis).
// INVALID_ARGUMENT when the detection has no pose.
absl::StatusOr<CameraFix> CameraFixFromKnownMarker(const MarkerDetection& detection,
                                                   const Rigid3d& enu_from_marker,
                                                   double marker_position_sigma_m = 0.02,
                                                   double marker_rotation_sigma_rad = 0.01);

}  // namespace geoloc
