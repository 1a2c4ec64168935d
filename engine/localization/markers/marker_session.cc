// Per-session marker accumulator (see marker_session.h).
#include "engine/localization/markers/marker_session.h"

#include <cmath>

#include <opencv2/calib3d.hpp>

#include "absl/strings/str_cat.h"

namespace geoloc {

absl::Status MarkerSessionOptions::Validate() const {
  if (absl::Status s = rays.Validate(); !s.ok()) return s;
  if (min_keyframes < 2) return absl::InvalidArgumentError("min_keyframes must be >= 2");
  if (max_markers < 1 || max_keyframes_per_marker < min_keyframes) {
    return absl::InvalidArgumentError("max_markers must be >= 1, max_keyframes_per_marker >= min_keyframes");
  }
  if (!(camera_sigma_floor_m > 0)) return absl::InvalidArgumentError("camera_sigma_floor_m must be > 0");
  if (absl::Status s = client_tracks.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("client_tracks: ", s.message()));
  }
  return absl::OkStatus();
}

absl::StatusOr<MarkerSessionAccumulator> MarkerSessionAccumulator::Create(const MarkerSessionOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  return MarkerSessionAccumulator(options);
}

absl::Status MarkerSessionAccumulator::AddKeyframe(const Rigid3d& enu_from_cam,
                                                   const Eigen::Matrix<double, 6, 6>& covariance,
                                                   const CameraModel& camera,
                                                   const std::vector<MarkerDetection>& detections,
                                                   const std::set<int>& surveyed) {
  if (!enu_from_cam.translation.allFinite() || !IsValidRotation(enu_from_cam.rotation) ||
      !covariance.allFinite()) {
    return absl::InvalidArgumentError("keyframe pose or covariance not finite / valid");
  }
  if (absl::Status s = camera.Validate(); !s.ok()) return s;
  const double floor2 = options_.camera_sigma_floor_m * options_.camera_sigma_floor_m;
  Eigen::Matrix3d camera_cov = covariance.topLeftCorner<3, 3>();
  for (int i = 0; i < 3; ++i) camera_cov(i, i) = std::max(camera_cov(i, i), floor2);
  for (const MarkerDetection& d : detections) {
    if (surveyed.count(d.marker_id)) continue;
    auto it = sightings_.find(d.marker_id);
    if (it == sightings_.end()) {
      if (static_cast<int>(sightings_.size()) >= options_.max_markers) continue;
      it = sightings_.emplace(d.marker_id, std::vector<Sighting>{}).first;
    }
    Sighting s;
    s.enu_from_cam = enu_from_cam;
    s.camera_position_covariance = camera_cov;
    if (d.has_pose) {
      s.metric = true;
      s.marker_in_cam = d.pose.cam_from_marker.translation;
      s.marker_covariance = d.pose.covariance.topLeftCorner<3, 3>();
    } else {
      // No size: the bearing through the centre (the diagonals' intersection), undistorted.
      const cv::Point2d& a = d.corners_px[0];
      const cv::Point2d& b = d.corners_px[2];
      const cv::Point2d& c = d.corners_px[1];
      const cv::Point2d& e = d.corners_px[3];
      const cv::Vec3d l1 = cv::Vec3d(a.x, a.y, 1).cross(cv::Vec3d(b.x, b.y, 1));
      const cv::Vec3d l2 = cv::Vec3d(c.x, c.y, 1).cross(cv::Vec3d(e.x, e.y, 1));
      const cv::Vec3d x = l1.cross(l2);
      if (std::abs(x[2]) < 1e-12) continue;
      std::vector<cv::Point2d> centre = {cv::Point2d(x[0] / x[2], x[1] / x[2])}, normalized;
      cv::undistortPoints(centre, normalized, camera.K, camera.dist);
      s.marker_in_cam = Eigen::Vector3d(normalized[0].x, normalized[0].y, 1).normalized();
      s.marker_covariance.setZero();
    }
    if (!s.marker_in_cam.allFinite() || !s.marker_covariance.allFinite()) continue;
    it->second.push_back(s);
    if (static_cast<int>(it->second.size()) > options_.max_keyframes_per_marker) {
      it->second.erase(it->second.begin());
    }
  }
  return absl::OkStatus();
}

std::vector<GeolocatedMarker> MarkerSessionAccumulator::Geolocate(std::map<int, absl::Status>* refused,
                                                                  const std::set<int>* only) const {
  std::vector<GeolocatedMarker> out;
  for (const auto& [id, sightings] : sightings_) {
    if (only != nullptr && only->count(id) == 0) continue;
    if (static_cast<int>(sightings.size()) < options_.min_keyframes) continue;
    // Rays (conditioning, and the refusal of near-parallel geometry).
    std::vector<Ray> rays;
    for (const Sighting& s : sightings) {
      rays.push_back({s.enu_from_cam.translation, s.enu_from_cam.rotation * s.marker_in_cam});
    }
    auto converged = ConvergeRays(rays, options_.rays);
    if (!converged.ok()) {
      if (refused) (*refused)[id] = converged.status();
      continue;
    }
    GeolocatedMarker g;
    g.marker_id = id;
    g.baseline_deg = converged->max_baseline_angle_rad * 180 / M_PI;
    std::vector<MetricDetection> metric;
    Eigen::Matrix3d camera_cov = Eigen::Matrix3d::Zero();
    bool all_metric = true;
    for (const Sighting& s : sightings) {
      metric.push_back({s.enu_from_cam, s.marker_in_cam, s.marker_covariance});
      camera_cov += s.camera_position_covariance / static_cast<double>(sightings.size());
      all_metric &= s.metric;
    }
    if (!all_metric) {  // rays only: the convergence point and its ray-geometry covariance
      g.enu = converged->point;
      g.keyframes = converged->inlier_count;
      g.covariance = converged->covariance + camera_cov;
      out.push_back(g);
      continue;
    }
    MarkerPointFusionOptions fo;
    fo.estimate_scale = false;  // ENU is metric
    fo.vo_sigma = std::sqrt(camera_cov.trace() / 3);
    auto fused = FuseMarkerDetections(metric, fo);
    if (!fused.ok()) {
      if (refused) (*refused)[id] = fused.status();
      continue;
    }
    g.metric = true;
    g.enu = fused->point;
    g.keyframes = fused->inlier_count;
    // The fusion's covariance treats camera errors as independent; add their mean (correlated).
    g.covariance = fused->covariance.topLeftCorner<3, 3>() + camera_cov;
    out.push_back(g);
  }
  return out;
}

}  // namespace geoloc
