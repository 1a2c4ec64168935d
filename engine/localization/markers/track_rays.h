// Points the client asks for, without an ortho registration (issue 13 item 4): the client's
// own detection tracks (its detector + tracker's boxes with track ids) geolocated by the
// multiple line convergence (line_convergence.h) of the rays from the session's answered camera
// poses through each box's centre.
//
// Why the box centre and not its bottom centre: ray convergence needs the same 3-D point in
// every view. The centre of a compact object's box images (nearly) the object's centre from any
// direction, so the rays meet there; the bottom centre is the lowest silhouette point, which
// moves over the object as the viewing direction changes (the near edge from one side, the far
// edge from the other), so its rays do not meet in one point. The estimate is therefore the
// object's centre, its height included (a point marked on the ground: the ground point).
//
// Covariance: the convergence's (ray geometry and residuals: independent per-keyframe errors)
// plus the mean over the keyframes used of the camera position covariance and of the point's
// displacement under the camera's rotation covariance (delta = dtheta x (p - c)), both taken as
// fully correlated along the trajectory (fused-pose errors do not average out), so conservative.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/geometry/rigid3.h"
#include "common/image/camera_model.h"
#include "engine/localization/markers/line_convergence.h"

namespace geoloc {

struct TrackRayOptions {
  // Off: client tracks are geolocated only through ortho registrations (as before).
  bool enabled = true;
  // The convergence (robust IRLS + seeded RANSAC over ray pairs); its min_baseline_angle_deg is
  // the refusal of near-parallel rays (default 3 deg: the depth sigma is about
  // pixel angle / baseline angle of the range).
  LineConvergenceOptions rays = [] {
    LineConvergenceOptions o;
    o.min_baseline_angle_deg = 3;
    o.ransac_threshold = 0.01;  // rad
    return o;
  }();
  int min_keyframes = 3;               // a track is geolocated once this many keyframes saw it
  // Tracks kept per session: a new track beyond this evicts the one seen longest ago (its
  // last answer stays with the client).
  int max_tracks = 256;
  int max_keyframes_per_track = 200;   // oldest sightings dropped beyond this
  double camera_sigma_floor_m = 0.05;  // floor of the camera position sigma per axis
  double rotation_sigma_floor_deg = 0.05;  // floor of the camera rotation sigma per axis
  // TakeIfChanged answers a track again when it moved by more than its last sigma (horizontal,
  // as the ortho path), its sigma fell below update_sigma_ratio of the last one answered or it
  // rests on update_keyframe_ratio times the inlier keyframes of that one (so the answer a
  // client holds uses at least 1 / update_keyframe_ratio of the sightings).
  double update_sigma_ratio = 0.8;
  double update_keyframe_ratio = 2.0;

  // INVALID_ARGUMENT for bad ray options, min_keyframes < 2, non-positive limits or floors,
  // update_sigma_ratio outside (0, 1], update_keyframe_ratio <= 1.
  absl::Status Validate() const;
};

struct TrackRayEstimate {
  uint64_t track_id = 0;
  std::string class_name;
  Eigen::Vector3d enu = Eigen::Vector3d::Zero();         // object centre, m
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  // m^2
  double sigma_m = 0;        // horizontal 1-sigma (sqrt of the largest horizontal eigenvalue)
  int keyframes = 0;         // inlier rays used
  int observations = 0;      // sightings kept for the track
  double baseline_deg = 0;   // largest angle between two inlier rays (conditioning)
};

// The pixel a track's ray goes through: the box centre (see above).
cv::Point2d TrackRayPixel(const DetectionBox& box);

// Per-session accumulator of the rays of client detection tracks. Not thread-safe (one per
// session, driven from its answer queue).
class TrackRayAccumulator {
 public:
  // INVALID_ARGUMENT for bad options.
  static absl::StatusOr<TrackRayAccumulator> Create(const TrackRayOptions& options = {});

  // One keyframe: its answered enu_from_cam, the 6x6 covariance ([east, north, up] in m, then a
  // small rotation in ENU axes in rad), the camera and the keyframe's detection boxes.
  // INVALID_ARGUMENT for a non-finite pose or covariance or a bad camera; boxes with a
  // non-finite or inverted extent are skipped. Returns how many sightings were added.
  absl::StatusOr<int> AddKeyframe(const Rigid3d& enu_from_cam,
                                  const Eigen::Matrix<double, 6, 6>& covariance,
                                  const CameraModel& camera, const std::vector<DetectionBox>& boxes);

  // The estimate of one track: NOT_FOUND for an unknown id, FAILED_PRECONDITION for fewer than
  // min_keyframes sightings or when the convergence refuses (near-parallel rays, point behind
  // the cameras, too few inliers).
  absl::StatusOr<TrackRayEstimate> Estimate(uint64_t track_id) const;

  // The estimate when the track was never answered, moved by more than its last answered sigma,
  // its sigma fell below update_sigma_ratio of that one or its inlier keyframes reached
  // update_keyframe_ratio times that one's; nullopt otherwise (`why`, optional, gets the refusal
  // when there is no estimate).
  std::optional<TrackRayEstimate> TakeIfChanged(uint64_t track_id, absl::Status* why = nullptr);

  std::vector<uint64_t> TrackIds() const;
  int track_count() const { return static_cast<int>(tracks_.size()); }

 private:
  explicit TrackRayAccumulator(TrackRayOptions options) : options_(std::move(options)) {}
  struct Sighting {
    Eigen::Vector3d camera_enu = Eigen::Vector3d::Zero();
    Eigen::Vector3d direction_enu = Eigen::Vector3d::UnitZ();  // unit
    Eigen::Matrix3d position_covariance = Eigen::Matrix3d::Zero();
    Eigen::Matrix3d rotation_covariance = Eigen::Matrix3d::Zero();
  };
  struct Track {
    std::string class_name;
    std::vector<Sighting> sightings;
    std::optional<TrackRayEstimate> answered;
    uint64_t last_keyframe = 0;  // keyframes_ when last seen
  };
  TrackRayOptions options_;
  uint64_t keyframes_ = 0;  // AddKeyframe calls
  std::map<uint64_t, Track> tracks_;
};

}  // namespace geoloc
