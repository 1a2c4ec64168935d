// Object geolocation (seed 001): the ground-contact point of each detection through an ortho
// registration (ray from the registered camera onto DEM / flat ground; the image-to-ground
// homography as fallback), per track a DBSCAN (eps 4.48 m, a car's length) keeping the largest
// cluster, and a robust centre with covariance and PCA axes. Also the object-to-drone baseline
// (ODL, OpenAthena-style): the same ray cast from the GNSS position and attitude prior.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "common/geometry/rigid3.h"
#include "engine/localization/ortho_types.h"
#include "engine/localization/terrain.h"

namespace geoloc {

enum class GroundContact {
  kAuto,          // centre for near-nadir views, bottom centre otherwise
  kBottomCentre,  // oblique views: the box's lower edge touches the ground
  kCentre,        // nadir views: the object's centre is above its ground footprint centre
};

struct ObjectGeolocatorOptions {
  GroundContact contact = GroundContact::kAuto;
  double nadir_tilt_deg = 30;  // kAuto: optical axis within this of straight down
  // The box centre images the object's centre, which stands above its ground point; centre
  // rays are cast onto the terrain raised by this much: half a car's 1.5 m. On the simulator's
  // 20 degree oblique survey (700 m world, 170 static cars) the object mean error was 0.302 m
  // at 0, 0.198 m at 0.4 and 0.165 m at 0.8 (an earlier engine's registrations scored best at 0).
  double centre_height_m = 0.75;
  double dbscan_eps_m = 4.48;             // seed 001: average car length
  int dbscan_min_points = 3;              // fewer observations than this: all are kept
  double pixel_sigma_px = 3;              // uncertainty of the contact point in the image
  double min_sigma_m = 0.1;               // floor of the centre's sigma (registration bias)
  int max_observations_per_track = 1000;  // oldest dropped beyond this
  // Each observation's sigma from the registration's full 6-DoF covariance carried through the
  // ray-terrain intersection (position, height and rotation: a tilted ray's ground point moves
  // with the camera height and the rotation), and the centre an inverse-variance weighted mean
  // of the cluster. Off: sigma from the horizontal position covariance, plain mean.
  bool propagate_pose_covariance = true;

  absl::Status Validate() const;
};

// One ground point of one track.
struct ObjectObservation {
  uint64_t track_id = 0;
  std::string class_name;
  Eigen::Vector3d point_enu = Eigen::Vector3d::Zero();
  double sigma_m = 0;  // horizontal 1-sigma of this point
};

struct ObjectEstimate {
  uint64_t track_id = 0;
  std::string class_name;
  Eigen::Vector3d position_enu = Eigen::Vector3d::Zero();    // mean of the largest cluster
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();  // of the centre, m^2
  Eigen::Matrix2d spread = Eigen::Matrix2d::Zero();          // of the cluster's points, m^2
  Eigen::Vector2d major_axis = Eigen::Vector2d::UnitX();     // PCA of the cluster (unit, EN)
  double major_sigma_m = 0, minor_sigma_m = 0;               // sqrt of the PCA eigenvalues
  double sigma_m = 0;          // horizontal 1-sigma of the centre (sqrt max eigenvalue)
  double mean_distance_m = 0;  // mean distance of the cluster's points to the centre
  int observations = 0;        // of the track
  int inliers = 0;             // in the largest cluster
};

// Pixel of the box taken as its ground contact.
cv::Point2d ContactPixel(const DetectionBox& box, GroundContact contact, bool nadir);

// True when the camera's optical axis is within `max_tilt_deg` of straight down.
bool IsNadir(const Rigid3d& enu_from_cam, double max_tilt_deg);

// Ground point (ENU) of raw pixel `pixel` seen from `enu_from_cam`: the ray through the
// undistorted pixel cast onto `terrain`. nullopt above the horizon or off the terrain.
std::optional<Eigen::Vector3d> GroundPointFromPose(const Rigid3d& enu_from_cam,
                                                   const CameraModel& camera,
                                                   const cv::Point2d& pixel,
                                                   const Terrain& terrain);

// Ground point through a successful registration: ray cast from its pose onto `terrain`
// (flat ground at registration.ground_up_m when null), else its ground_from_image homography.
std::optional<Eigen::Vector3d> GroundPointThroughRegistration(const OrthoRegistration& registration,
                                                              const CameraModel& camera,
                                                              const cv::Point2d& pixel,
                                                              const Terrain* terrain);

// Ground point (ENU) under the object in `box` seen from `enu_from_cam` (a registration's pose
// for OML, the GNSS position + attitude prior for the ODL baseline): the contact pixel's ray
// onto the terrain, raised by centre_height_m for centre contacts (then lowered back).
std::optional<Eigen::Vector3d> ObjectGroundPoint(const Rigid3d& enu_from_cam,
                                                 const CameraModel& camera, const DetectionBox& box,
                                                 const Terrain& terrain,
                                                 const ObjectGeolocatorOptions& options);

// DBSCAN (Ester et al. 1996) on 2D points: a cluster id >= 0 per point, -1 for noise. A point
// with at least min_points neighbours within eps (itself included) is a core point.
std::vector<int> Dbscan(const std::vector<Eigen::Vector2d>& points, double eps, int min_points);

// Accumulates observations per track and estimates each track's position. Not thread-safe
// (one per session, driven from the session's serial queue).
class ObjectGeolocator {
 public:
  explicit ObjectGeolocator(const ObjectGeolocatorOptions& options = {}) : options_(options) {}

  void Add(const ObjectObservation& observation);
  // Adds the ground points of `detections` seen through `registration` (failed ones add none);
  // returns how many were added.
  int AddDetections(const OrthoRegistration& registration, const CameraModel& camera,
                    const std::vector<DetectionBox>& detections, const Terrain* terrain);
  std::optional<ObjectEstimate> Estimate(uint64_t track_id) const;
  std::vector<ObjectEstimate> EstimateAll() const;
  // Estimate of `track_id` when it moved by more than its sigma (or was never taken) since the
  // last time this returned it; nullopt otherwise.
  std::optional<ObjectEstimate> TakeIfChanged(uint64_t track_id);
  std::vector<uint64_t> TrackIds() const;

 private:
  // Variance per horizontal axis of `ground` (the detection's ground point through
  // `registration`) from the registration's pose covariance; nullopt when a perturbed ray
  // misses the terrain.
  std::optional<double> PoseVarianceOfGroundPoint(const OrthoRegistration& registration,
                                                  const CameraModel& camera,
                                                  const DetectionBox& box, const Terrain& terrain,
                                                  const Eigen::Vector3d& ground) const;
  struct Track {
    std::string class_name;
    std::vector<ObjectObservation> observations;
    std::optional<Eigen::Vector3d> reported;
  };
  ObjectGeolocatorOptions options_;
  std::map<uint64_t, Track> tracks_;
};

}  // namespace geoloc
