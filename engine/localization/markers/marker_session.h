// Per-session marker state (issue 13 item 4, the server's accumulator): every keyframe's fused
// camera pose (ENU) and its marker detections are kept per marker id; a marker that is not a
// surveyed one is geolocated once enough keyframes saw it: by the covariance-weighted fusion of
// its metric detections (PnP centre from each fused camera, marker_point_fusion.h) when its
// size is known, else by the multiple line convergence of the rays camera centre -> marker
// centre (line_convergence.h); either way refused for near-parallel rays (the convergence's
// baseline test). The covariance adds the mean
// camera-position covariance of the keyframes used (fused-pose errors are correlated along a
// trajectory, so they do not average out).
#pragma once

#include <map>
#include <set>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/geometry/rigid3.h"
#include "engine/localization/markers/line_convergence.h"
#include "engine/localization/markers/marker_detector.h"
#include "engine/localization/markers/marker_point_fusion.h"
#include "engine/localization/markers/track_rays.h"

namespace geoloc {

struct MarkerSessionOptions {
  LineConvergenceOptions rays;  // unknown-size markers
  int min_keyframes = 3;        // a marker is geolocated once this many keyframes saw it
  int max_markers = 64;         // ids kept per session (further ids are ignored)
  int max_keyframes_per_marker = 200;  // oldest sightings dropped beyond this
  double camera_sigma_floor_m = 0.05;  // floor of the camera position sigma per axis
  // The client's own detection tracks in keyframes without an ortho registration, by the
  // convergence of their rays through the same fused poses (track_rays.h; the server's
  // objects.rays.*). Carried here so that the session gets them with the marker options.
  TrackRayOptions client_tracks;

  // INVALID_ARGUMENT for bad ray options, min_keyframes < 2, non-positive limits or floor, bad
  // client_tracks.
  absl::Status Validate() const;
};

struct GeolocatedMarker {
  int marker_id = 0;
  Eigen::Vector3d enu = Eigen::Vector3d::Zero();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  // m^2
  int keyframes = 0;            // sightings used (inliers)
  double baseline_deg = 0;      // largest angle between two rays (conditioning)
  bool metric = false;          // from PnP depth (size known), else rays only
};

class MarkerSessionAccumulator {
 public:
  // INVALID_ARGUMENT for bad options.
  static absl::StatusOr<MarkerSessionAccumulator> Create(const MarkerSessionOptions& options = {});

  // One keyframe: enu_from_cam (fused), its 6x6 covariance ([east, north, up, rotation]), the
  // camera (for the bearing of detections without a pose) and its detections; ids in
  // `surveyed` are skipped (they are fixes, not objects). INVALID_ARGUMENT for a non-finite
  // pose or covariance or a bad camera.
  absl::Status AddKeyframe(const Rigid3d& enu_from_cam, const Eigen::Matrix<double, 6, 6>& covariance,
                           const CameraModel& camera,
                           const std::vector<MarkerDetection>& detections,
                           const std::set<int>& surveyed = {});

  // Every marker with >= min_keyframes sightings whose geolocation succeeds, by id (only those
  // in `only` when given); `refused` (optional) gets the ids that failed and why.
  std::vector<GeolocatedMarker> Geolocate(std::map<int, absl::Status>* refused = nullptr,
                                          const std::set<int>* only = nullptr) const;

  int marker_count() const { return static_cast<int>(sightings_.size()); }

 private:
  explicit MarkerSessionAccumulator(MarkerSessionOptions options) : options_(std::move(options)) {}
  struct Sighting {
    Rigid3d enu_from_cam;
    Eigen::Matrix3d camera_position_covariance;
    Eigen::Vector3d marker_in_cam = Eigen::Vector3d::Zero();  // PnP centre (metric) or unit bearing
    Eigen::Matrix3d marker_covariance = Eigen::Matrix3d::Zero();  // PnP translation (metric only)
    bool metric = false;
  };
  MarkerSessionOptions options_;
  std::map<int, std::vector<Sighting>> sightings_;
};

}  // namespace geoloc
