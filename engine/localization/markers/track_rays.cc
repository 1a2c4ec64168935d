// Client detection tracks by ray convergence (see track_rays.h).
#include "engine/localization/markers/track_rays.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

#include "absl/strings/str_cat.h"

namespace geoloc {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

double HorizontalSigma(const Eigen::Matrix3d& covariance) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(covariance.topLeftCorner<2, 2>());
  return std::sqrt(std::max(eig.eigenvalues().maxCoeff(), 0.0));
}

}  // namespace

absl::Status TrackRayOptions::Validate() const {
  if (absl::Status s = rays.Validate(); !s.ok()) return s;
  if (min_keyframes < 2) return absl::InvalidArgumentError("min_keyframes must be >= 2");
  if (max_tracks < 1 || max_keyframes_per_track < min_keyframes) {
    return absl::InvalidArgumentError(
        "max_tracks must be >= 1, max_keyframes_per_track >= min_keyframes");
  }
  if (!(camera_sigma_floor_m > 0) || !(rotation_sigma_floor_deg > 0)) {
    return absl::InvalidArgumentError("camera_sigma_floor_m and rotation_sigma_floor_deg must be > 0");
  }
  if (!(update_sigma_ratio > 0 && update_sigma_ratio <= 1)) {
    return absl::InvalidArgumentError("update_sigma_ratio must be in (0, 1]");
  }
  if (!(update_keyframe_ratio > 1)) {
    return absl::InvalidArgumentError("update_keyframe_ratio must be > 1");
  }
  return absl::OkStatus();
}

cv::Point2d TrackRayPixel(const DetectionBox& box) {
  return {0.5 * (box.x_min_px + box.x_max_px), 0.5 * (box.y_min_px + box.y_max_px)};
}

absl::StatusOr<TrackRayAccumulator> TrackRayAccumulator::Create(const TrackRayOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  return TrackRayAccumulator(options);
}

absl::StatusOr<int> TrackRayAccumulator::AddKeyframe(const Rigid3d& enu_from_cam,
                                                     const Eigen::Matrix<double, 6, 6>& covariance,
                                                     const CameraModel& camera,
                                                     const std::vector<DetectionBox>& boxes) {
  if (!enu_from_cam.translation.allFinite() || !IsValidRotation(enu_from_cam.rotation) ||
      !covariance.allFinite()) {
    return absl::InvalidArgumentError("keyframe pose or covariance not finite / valid");
  }
  if (absl::Status s = camera.Validate(); !s.ok()) return s;
  const double floor2 = options_.camera_sigma_floor_m * options_.camera_sigma_floor_m;
  const double rot_floor = options_.rotation_sigma_floor_deg * kPi / 180;
  Eigen::Matrix3d position_cov = covariance.topLeftCorner<3, 3>();
  Eigen::Matrix3d rotation_cov = covariance.bottomRightCorner<3, 3>();
  for (int i = 0; i < 3; ++i) {
    position_cov(i, i) = std::max(position_cov(i, i), floor2);
    rotation_cov(i, i) = std::max(rotation_cov(i, i), rot_floor * rot_floor);
  }
  int added = 0;
  ++keyframes_;
  for (const DetectionBox& box : boxes) {
    if (!std::isfinite(box.x_min_px) || !std::isfinite(box.x_max_px) ||
        !std::isfinite(box.y_min_px) || !std::isfinite(box.y_max_px) ||
        box.x_min_px > box.x_max_px || box.y_min_px > box.y_max_px) {
      continue;
    }
    auto it = tracks_.find(box.track_id);
    if (it == tracks_.end()) {
      if (static_cast<int>(tracks_.size()) >= options_.max_tracks) {
        auto oldest = tracks_.begin();
        for (auto t = tracks_.begin(); t != tracks_.end(); ++t) {
          if (t->second.last_keyframe < oldest->second.last_keyframe) oldest = t;
        }
        if (oldest->second.last_keyframe == keyframes_) continue;  // all seen in this keyframe
        tracks_.erase(oldest);
      }
      it = tracks_.emplace(box.track_id, Track{}).first;
    }
    const cv::Point2d undistorted = camera.Undistort(TrackRayPixel(box));
    const Eigen::Vector3d in_cam((undistorted.x - camera.K(0, 2)) / camera.K(0, 0),
                                 (undistorted.y - camera.K(1, 2)) / camera.K(1, 1), 1.0);
    Sighting s;
    s.camera_enu = enu_from_cam.translation;
    s.direction_enu = (enu_from_cam.rotation * in_cam).normalized();
    s.position_covariance = position_cov;
    s.rotation_covariance = rotation_cov;
    if (!s.direction_enu.allFinite()) continue;
    Track& track = it->second;
    track.class_name = box.class_name;  // the newest
    track.last_keyframe = keyframes_;
    track.sightings.push_back(s);
    if (static_cast<int>(track.sightings.size()) > options_.max_keyframes_per_track) {
      track.sightings.erase(track.sightings.begin());
    }
    ++added;
  }
  return added;
}

absl::StatusOr<TrackRayEstimate> TrackRayAccumulator::Estimate(uint64_t track_id) const {
  const auto it = tracks_.find(track_id);
  if (it == tracks_.end()) return absl::NotFoundError(absl::StrCat("no track ", track_id));
  const Track& track = it->second;
  const int n = static_cast<int>(track.sightings.size());
  if (n < options_.min_keyframes) {
    return absl::FailedPreconditionError(absl::StrCat(
        "track ", track_id, " seen in ", n, " keyframes (min_keyframes ", options_.min_keyframes, ")"));
  }
  std::vector<Ray> rays;
  rays.reserve(n);
  for (const Sighting& s : track.sightings) rays.push_back({s.camera_enu, s.direction_enu});
  auto converged = ConvergeRays(rays, options_.rays);
  if (!converged.ok()) {
    return absl::Status(converged.status().code(),
                        absl::StrCat("track ", track_id, ": ", converged.status().message()));
  }
  // The pose errors, as fully correlated: the mean over the inlier keyframes.
  Eigen::Matrix3d pose_cov = Eigen::Matrix3d::Zero();
  for (int i = 0; i < n; ++i) {
    if (!converged->inliers[i]) continue;
    const Sighting& s = track.sightings[i];
    const Eigen::Matrix3d j = -Skew(converged->point - s.camera_enu);  // d point / d rotation
    pose_cov += s.position_covariance + j * s.rotation_covariance * j.transpose();
  }
  pose_cov /= static_cast<double>(converged->inlier_count);
  TrackRayEstimate e;
  e.track_id = track_id;
  e.class_name = track.class_name;
  e.enu = converged->point;
  e.covariance = converged->covariance + pose_cov;
  e.sigma_m = HorizontalSigma(e.covariance);
  e.keyframes = converged->inlier_count;
  e.observations = n;
  e.baseline_deg = converged->max_baseline_angle_rad * 180 / kPi;
  return e;
}

std::optional<TrackRayEstimate> TrackRayAccumulator::TakeIfChanged(uint64_t track_id,
                                                                   absl::Status* why) {
  auto estimate = Estimate(track_id);
  if (!estimate.ok()) {
    if (why != nullptr) *why = estimate.status();
    return std::nullopt;
  }
  if (why != nullptr) *why = absl::OkStatus();
  Track& track = tracks_.at(track_id);
  if (track.answered) {
    const TrackRayEstimate& last = *track.answered;
    const bool moved = (estimate->enu - last.enu).head<2>().norm() > last.sigma_m;
    const bool tightened = estimate->sigma_m < options_.update_sigma_ratio * last.sigma_m;
    const bool more = estimate->keyframes >= options_.update_keyframe_ratio * last.keyframes;
    if (!moved && !tightened && !more) return std::nullopt;
  }
  track.answered = *estimate;
  return *estimate;
}

std::vector<uint64_t> TrackRayAccumulator::TrackIds() const {
  std::vector<uint64_t> ids;
  ids.reserve(tracks_.size());
  for (const auto& [id, track] : tracks_) ids.push_back(id);
  return ids;
}

}  // namespace geoloc
