// Metric VO scale between marker sightings from the ground plane (issue 13): a monocular VO on a
// walker or a ground vehicle carries its camera at a near-constant height above the floor
// (the known-camera-height scale of monocular VO on KITTI-like platforms). The markers lie on
// the floor, so each metric detection gives that height in metres (the PnP marker centre
// projected on the floor normal); the VO map points of the floor around any keyframe give it in
// VO units (a seeded RANSAC plane, plane_alignment.h). Their ratio is a log-scale observation at
// every keyframe whose floor the VO mapped, to be smoothed together with the markers' own
// (SmoothLogScale, vo_path_correction.h).
//
// The assumption is the camera height model: it stays within GroundPlaneScaleOptions::
// height_sigma_m (per keyframe, independent: the walking bob) of the reference height measured at
// the markers, plus a slow wander (GroundScaleSmootherOptions::height_sigma, correlated) that
// SmoothLogScaleWithGroundHeight keeps as a state of its own. A height change beyond that model is
// read as a scale change of the same relative size.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "engine/localization/markers/plane_alignment.h"
#include "engine/localization/markers/vo_path_correction.h"

namespace geoloc {

struct GroundPlaneScaleOptions {
  // Map points within this distance of the camera centre (metres at the scale guess) are the
  // candidates for the floor around a keyframe.
  double max_distance_m = 6.0;
  double inlier_threshold_m = 0.03;  // RANSAC point-to-plane threshold, metres at the guess
  int iterations = 200;
  int min_inliers = 20;
  // The floor's normal must be within this of the reference floor normal (the origin marker's
  // plane): a wall or a ramp is refused, not read as a height.
  double max_normal_angle_deg = 15;
  // The camera must be at least this far above the fitted plane (metres at the guess).
  double min_height_m = 0.3;
  // 1-sigma of the true camera height about the reference height (the constancy assumption),
  // taken as independent per keyframe. With SmoothLogScaleWithGroundHeight only the white part
  // (the walking bob): the slow part is its height state.
  double height_sigma_m = 0.05;
  uint64_t seed = 1;

  // INVALID_ARGUMENT for non-positive distances / sigma, iterations < 1, min_inliers < 3 or an
  // angle outside (0, 90].
  absl::Status Validate() const;
};

struct GroundHeight {
  double height_vo = 0;  // camera centre above the fitted floor, VO units
  double sigma_vo = 0;   // 1-sigma of the plane fit at the camera's foot point, VO units
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // floor normal, towards the camera
  double normal_sigma_rad = 0;  // 1-sigma of the normal's tilt (the worse in-plane axis)
  int inliers = 0;
};

// The floor under a keyframe. `reference_normal` (VO frame, unit, pointing up) gates the plane,
// `metres_per_vo_unit_guess` (> 0, e.g. the markers' scale) converts the metric options to VO
// units. INVALID_ARGUMENT for bad options, a non-finite camera or guess; FAILED_PRECONDITION when
// no plane with enough inliers, a normal beyond max_normal_angle_deg or a camera below
// min_height_m (the errors of FitPlaneRansac included).
absl::StatusOr<GroundHeight> MeasureGroundHeight(const Eigen::Vector3d& camera_centre_vo,
                                                 const std::vector<Eigen::Vector3d>& map_points_vo,
                                                 const Eigen::Vector3d& reference_normal,
                                                 double metres_per_vo_unit_guess,
                                                 const GroundPlaneScaleOptions& options = {});

// The least-squares plane's 1-sigma at `at` (its offset there) and its normal's tilt 1-sigma,
// from the residual RMS of `plane` over its inliers in `points` and their in-plane spread.
struct PlaneFitSigmas {
  double offset_at_point = 0;
  double normal_rad = 0;
};
PlaneFitSigmas PlaneSigmas(const std::vector<Eigen::Vector3d>& points, const Plane& plane, const Eigen::Vector3d& at);

// The tilt of the VO frame at a keyframe from its floor (the floor is flat: its normal is the
// reference normal everywhere, within a flatness sigma): the rotation vector of the rotation
// taking `floor_normal` onto `reference_normal` (NormalAlignmentRotation), in the basis
// e1 = reference_normal.unitOrthogonal(), e2 = reference_normal x e1 (no component along the
// reference normal: yaw is not observed).
Eigen::Vector2d FloorTiltVector(const Eigen::Vector3d& floor_normal, const Eigen::Vector3d& reference_normal);
// The rotation of a tilt vector in that basis.
Eigen::Quaterniond FloorTiltRotation(const Eigen::Vector2d& tilt, const Eigen::Vector3d& reference_normal);

// Metric camera height at a detection of a floor marker: the PnP marker centre (camera frame,
// metres) along the floor normal expressed in the camera frame. INVALID_ARGUMENT for non-finite
// input or a zero normal.
absl::StatusOr<double> MetricCameraHeight(const Eigen::Vector3d& marker_in_cam, const Eigen::Vector3d& floor_normal_in_cam);

// log(reference_height_m / height_vo) at `keyframe`, sigma = hypot(height_sigma_m /
// reference_height_m, sigma_vo / height_vo). INVALID_ARGUMENT for a non-positive height.
absl::StatusOr<LogScaleObservation> GroundPlaneLogScale(int keyframe, const GroundHeight& height,
                                                        double reference_height_m,
                                                        const GroundPlaneScaleOptions& options = {});

// The log scale along the path with the camera height's slow wander as a state of its own.
// Unknowns per keyframe: x_k, the log scale (metres per VO unit), a random walk of walk_sigma per
// step; eta_k = log(true height / reference height), a first-order Gauss-Markov process
// (stationary 1-sigma height_sigma, correlation height_correlation_keyframes). A marker
// observation sees x_k; a ground observation (GroundPlaneLogScale, its sigma the white part: the
// walking bob and the plane fit) sees x_k - eta_k. The posterior mean (the minimiser of the sum of
// the squared normalized residuals of the walk, the process and the observations, a sparse
// linear system), with Cauchy reweighting of the observations as SmoothLogScale. So a slow height
// change is kept apart from a scale change by its bounded size and its correlation, and the
// reference height's own error (eta near the markers, where the markers fix x) is carried on.
struct GroundScaleSmootherOptions {
  double walk_sigma = 0.003;                  // log-scale random walk per keyframe step
  double height_sigma = 0.03 / 1.4;           // stationary 1-sigma of eta (relative height)
  double height_correlation_keyframes = 20;   // eta's correlation length (keyframe steps)
  double cauchy_k = 2.5;
  int robust_rounds = 3;
  absl::Status Validate() const;  // INVALID_ARGUMENT for non-positive values
};

struct GroundScaleSmoothing {
  std::vector<double> log_scale;   // x_k
  std::vector<double> log_height;  // eta_k
};

// INVALID_ARGUMENT for bad options, n < 1, no marker observation, an observation outside the
// path or a non-finite / non-positive sigma.
absl::StatusOr<GroundScaleSmoothing> SmoothLogScaleWithGroundHeight(
    int n, const std::vector<LogScaleObservation>& marker_observations,
    const std::vector<LogScaleObservation>& ground_observations, const GroundScaleSmootherOptions& options = {});

}  // namespace geoloc
