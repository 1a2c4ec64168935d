// Object geolocation (engine/localization/object_geolocator.h).
#include "engine/localization/object_geolocator.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>

namespace geoloc {

absl::Status ObjectGeolocatorOptions::Validate() const {
  if (!(nadir_tilt_deg >= 0 && nadir_tilt_deg <= 90)) {
    return absl::InvalidArgumentError("nadir_tilt_deg must be in [0, 90]");
  }
  if (!(dbscan_eps_m > 0)) return absl::InvalidArgumentError("dbscan_eps_m must be positive");
  if (dbscan_min_points < 1) return absl::InvalidArgumentError("dbscan_min_points must be >= 1");
  if (!(pixel_sigma_px > 0) || !(min_sigma_m >= 0)) {
    return absl::InvalidArgumentError("pixel_sigma_px > 0 and min_sigma_m >= 0 required");
  }
  if (max_observations_per_track < 1) {
    return absl::InvalidArgumentError("max_observations_per_track must be >= 1");
  }
  return absl::OkStatus();
}

cv::Point2d ContactPixel(const DetectionBox& box, GroundContact contact, bool nadir) {
  const double u = 0.5 * (box.x_min_px + box.x_max_px);
  if (contact == GroundContact::kCentre || (contact == GroundContact::kAuto && nadir)) {
    return {u, 0.5 * (box.y_min_px + box.y_max_px)};
  }
  return {u, box.y_max_px};
}

bool IsNadir(const Rigid3d& enu_from_cam, double max_tilt_deg) {
  const double down = -(enu_from_cam.rotation * Eigen::Vector3d::UnitZ()).z();
  return down >= std::cos(max_tilt_deg * M_PI / 180.0);
}

std::optional<Eigen::Vector3d> GroundPointFromPose(const Rigid3d& enu_from_cam,
                                                   const CameraModel& camera,
                                                   const cv::Point2d& pixel,
                                                   const Terrain& terrain) {
  const cv::Point2d u = camera.Undistort(pixel);
  const Eigen::Vector3d ray_cam(
      (u.x - camera.K(0, 2) - camera.K(0, 1) * (u.y - camera.K(1, 2)) / camera.K(1, 1)) /
          camera.K(0, 0),
      (u.y - camera.K(1, 2)) / camera.K(1, 1), 1.0);
  const Eigen::Vector3d ray = enu_from_cam.rotation * ray_cam;
  if (ray.z() >= 0) return std::nullopt;  // at or above the horizon
  return IntersectTerrain(terrain, enu_from_cam.translation, ray);
}

std::optional<Eigen::Vector3d> GroundPointThroughRegistration(const OrthoRegistration& registration,
                                                              const CameraModel& camera,
                                                              const cv::Point2d& pixel,
                                                              const Terrain* terrain) {
  if (!registration.success) return std::nullopt;
  const FlatTerrain flat(registration.ground_up_m);
  std::optional<Eigen::Vector3d> hit = GroundPointFromPose(registration.enu_from_cam, camera, pixel,
                                                           terrain != nullptr ? *terrain : flat);
  if (hit) return hit;
  const cv::Point2d u = camera.Undistort(pixel);
  const cv::Vec3d g = registration.ground_from_image * cv::Vec3d(u.x, u.y, 1);
  if (!(std::abs(g[2]) > 1e-12)) return std::nullopt;
  return Eigen::Vector3d(g[0] / g[2], g[1] / g[2], registration.ground_up_m);
}

namespace {

class RaisedTerrain : public Terrain {
 public:
  RaisedTerrain(const Terrain& base, double offset_m) : base_(base), offset_m_(offset_m) {}
  std::optional<double> UpAt(double east_m, double north_m) const override {
    std::optional<double> up = base_.UpAt(east_m, north_m);
    if (!up) return std::nullopt;
    return *up + offset_m_;
  }

 private:
  const Terrain& base_;
  double offset_m_;
};

}  // namespace

std::optional<Eigen::Vector3d> ObjectGroundPoint(const Rigid3d& enu_from_cam,
                                                 const CameraModel& camera, const DetectionBox& box,
                                                 const Terrain& terrain,
                                                 const ObjectGeolocatorOptions& options) {
  const bool nadir = IsNadir(enu_from_cam, options.nadir_tilt_deg);
  const bool centre = options.contact == GroundContact::kCentre ||
                      (options.contact == GroundContact::kAuto && nadir);
  const cv::Point2d pixel = ContactPixel(box, options.contact, nadir);
  if (!centre || options.centre_height_m == 0) {
    return GroundPointFromPose(enu_from_cam, camera, pixel, terrain);
  }
  const RaisedTerrain raised(terrain, options.centre_height_m);
  std::optional<Eigen::Vector3d> hit = GroundPointFromPose(enu_from_cam, camera, pixel, raised);
  if (hit) hit->z() -= options.centre_height_m;
  return hit;
}

std::vector<int> Dbscan(const std::vector<Eigen::Vector2d>& points, double eps, int min_points) {
  const int n = static_cast<int>(points.size());
  const double eps2 = eps * eps;
  std::vector<std::vector<int>> neighbours(n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      if ((points[i] - points[j]).squaredNorm() <= eps2) neighbours[i].push_back(j);
    }
  }
  std::vector<int> label(n, -2);  // -2 unvisited, -1 noise
  int cluster = 0;
  for (int i = 0; i < n; ++i) {
    if (label[i] != -2) continue;
    if (static_cast<int>(neighbours[i].size()) < min_points) {
      label[i] = -1;
      continue;
    }
    label[i] = cluster;
    std::vector<int> frontier = neighbours[i];
    for (size_t k = 0; k < frontier.size(); ++k) {
      const int j = frontier[k];
      if (label[j] == -1) label[j] = cluster;  // border point
      if (label[j] != -2) continue;
      label[j] = cluster;
      if (static_cast<int>(neighbours[j].size()) >= min_points) {
        frontier.insert(frontier.end(), neighbours[j].begin(), neighbours[j].end());
      }
    }
    ++cluster;
  }
  return label;
}

std::optional<double> ObjectGeolocator::PoseVarianceOfGroundPoint(
    const OrthoRegistration& registration, const CameraModel& camera, const DetectionBox& box,
    const Terrain& terrain, const Eigen::Vector3d& ground) const {
  // Numerical Jacobian of the ground point's (east, north) with respect to the pose's
  // [east, north, up, rot_east, rot_north, rot_up] (rotation a small left perturbation, as in
  // OrthoRegistration::covariance); half the trace of J C J^T is the per-axis variance.
  Eigen::Matrix<double, 2, 6> J;
  constexpr double kStepM = 0.05, kStepRad = 2e-4;
  for (int k = 0; k < 6; ++k) {
    Rigid3d perturbed = registration.enu_from_cam;
    const double step = k < 3 ? kStepM : kStepRad;
    if (k < 3) {
      perturbed.translation[k] += step;
    } else {
      perturbed.rotation =
          Eigen::Quaterniond(Eigen::AngleAxisd(step, Eigen::Vector3d::Unit(k - 3))) *
          perturbed.rotation;
    }
    std::optional<Eigen::Vector3d> moved =
        ObjectGroundPoint(perturbed, camera, box, terrain, options_);
    if (!moved) return std::nullopt;
    J.col(k) = (moved->head<2>() - ground.head<2>()) / step;
  }
  const Eigen::Matrix2d cov = J * registration.covariance * J.transpose();
  if (!cov.allFinite()) return std::nullopt;
  return 0.5 * cov.trace();
}

void ObjectGeolocator::Add(const ObjectObservation& observation) {
  Track& track = tracks_[observation.track_id];
  if (!observation.class_name.empty()) track.class_name = observation.class_name;
  track.observations.push_back(observation);
  if (static_cast<int>(track.observations.size()) > options_.max_observations_per_track) {
    track.observations.erase(track.observations.begin());
  }
}

int ObjectGeolocator::AddDetections(const OrthoRegistration& registration,
                                    const CameraModel& camera,
                                    const std::vector<DetectionBox>& detections,
                                    const Terrain* terrain) {
  if (!registration.success) return 0;
  const Eigen::Matrix2d registration_cov = registration.covariance.topLeftCorner<2, 2>();
  const FlatTerrain flat(registration.ground_up_m);
  const Terrain& ground_model = terrain != nullptr ? *terrain : flat;
  int added = 0;
  for (const DetectionBox& box : detections) {
    std::optional<Eigen::Vector3d> ground =
        ObjectGroundPoint(registration.enu_from_cam, camera, box, ground_model, options_);
    if (!ground) continue;
    const double range = (*ground - registration.enu_from_cam.translation).norm();
    const double pixel_m = options_.pixel_sigma_px * range / camera.K(0, 0);
    ObjectObservation observation;
    observation.track_id = box.track_id;
    observation.class_name = box.class_name;
    observation.point_enu = *ground;
    observation.sigma_m = std::sqrt(pixel_m * pixel_m + 0.5 * registration_cov.trace());
    if (options_.propagate_pose_covariance) {
      if (std::optional<double> pose_var =
              PoseVarianceOfGroundPoint(registration, camera, box, ground_model, *ground)) {
        observation.sigma_m = std::sqrt(pixel_m * pixel_m + *pose_var);
      }
    }
    Add(observation);
    ++added;
  }
  return added;
}

std::optional<ObjectEstimate> ObjectGeolocator::Estimate(uint64_t track_id) const {
  auto it = tracks_.find(track_id);
  if (it == tracks_.end() || it->second.observations.empty()) return std::nullopt;
  const std::vector<ObjectObservation>& obs = it->second.observations;
  std::vector<Eigen::Vector2d> points;
  for (const ObjectObservation& o : obs) points.push_back(o.point_enu.head<2>());
  std::vector<int> members;
  if (static_cast<int>(points.size()) < options_.dbscan_min_points) {
    members.resize(points.size());
    std::iota(members.begin(), members.end(), 0);
  } else {
    const std::vector<int> label =
        Dbscan(points, options_.dbscan_eps_m, options_.dbscan_min_points);
    std::map<int, int> sizes;
    for (int l : label) {
      if (l >= 0) ++sizes[l];
    }
    if (sizes.empty()) {  // all noise: keep everything rather than nothing
      members.resize(points.size());
      std::iota(members.begin(), members.end(), 0);
    } else {
      const int largest = std::max_element(sizes.begin(), sizes.end(), [](auto& a, auto& b) {
                            return a.second < b.second;
                          })->first;
      for (size_t i = 0; i < label.size(); ++i) {
        if (label[i] == largest) members.push_back(static_cast<int>(i));
      }
    }
  }
  ObjectEstimate estimate;
  estimate.track_id = track_id;
  estimate.class_name = it->second.class_name;
  estimate.observations = static_cast<int>(obs.size());
  estimate.inliers = static_cast<int>(members.size());
  const double n = static_cast<double>(members.size());
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  double mean_sigma2 = 0;
  if (options_.propagate_pose_covariance) {
    // Inverse-variance weighted centre; mean_sigma2 is the harmonic mean of the variances.
    double weights = 0;
    for (int i : members) {
      const double w = 1.0 / std::max(obs[i].sigma_m * obs[i].sigma_m, 1e-6);
      mean += w * obs[i].point_enu;
      weights += w;
    }
    mean /= weights;
    mean_sigma2 = n / weights;
  } else {
    for (int i : members) {
      mean += obs[i].point_enu;
      mean_sigma2 += obs[i].sigma_m * obs[i].sigma_m;
    }
    mean /= n;
    mean_sigma2 /= n;
  }
  Eigen::Matrix2d spread = Eigen::Matrix2d::Zero();
  double up_var = 0;
  for (int i : members) {
    const Eigen::Vector2d d = obs[i].point_enu.head<2>() - mean.head<2>();
    spread += d * d.transpose();
    up_var += std::pow(obs[i].point_enu.z() - mean.z(), 2);
    estimate.mean_distance_m += d.norm() / n;
  }
  if (n > 1) {
    spread /= (n - 1);
    up_var /= (n - 1);
  }
  estimate.position_enu = mean;
  estimate.spread = spread;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> pca(spread);
  estimate.major_axis = pca.eigenvectors().col(1).normalized();
  estimate.major_sigma_m = std::sqrt(std::max(0.0, pca.eigenvalues()[1]));
  estimate.minor_sigma_m = std::sqrt(std::max(0.0, pca.eigenvalues()[0]));
  // Centre covariance: the larger of the observed spread and the per-point sigma, averaged
  // over the cluster, plus a floor for what averaging cannot remove (registration bias).
  const double floor2 = options_.min_sigma_m * options_.min_sigma_m;
  Eigen::Matrix2d horizontal = (spread + mean_sigma2 * Eigen::Matrix2d::Identity()) / n;
  horizontal += floor2 * Eigen::Matrix2d::Identity();
  estimate.covariance.setZero();
  estimate.covariance.topLeftCorner<2, 2>() = horizontal;
  estimate.covariance(2, 2) = (up_var + mean_sigma2) / n + floor2;
  estimate.sigma_m = std::sqrt(
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(horizontal).eigenvalues().maxCoeff());
  return estimate;
}

std::vector<ObjectEstimate> ObjectGeolocator::EstimateAll() const {
  std::vector<ObjectEstimate> all;
  for (const auto& [id, track] : tracks_) {
    if (std::optional<ObjectEstimate> e = Estimate(id)) all.push_back(*e);
  }
  return all;
}

std::optional<ObjectEstimate> ObjectGeolocator::TakeIfChanged(uint64_t track_id) {
  std::optional<ObjectEstimate> estimate = Estimate(track_id);
  if (!estimate) return std::nullopt;
  Track& track = tracks_[track_id];
  if (track.reported &&
      (estimate->position_enu - *track.reported).head<2>().norm() <= estimate->sigma_m) {
    return std::nullopt;
  }
  track.reported = estimate->position_enu;
  return estimate;
}

std::vector<uint64_t> ObjectGeolocator::TrackIds() const {
  std::vector<uint64_t> ids;
  for (const auto& [id, track] : tracks_) ids.push_back(id);
  return ids;
}

}  // namespace geoloc
