// Seed 002's markers experiment as a synthetic, repeatable run (issue 13 item 5): origin marker
// at the start, target at X 0.532 m, Y 15.70 m, both 0.20 m on the floor; a right-angle walk
// at camera height past both; each keyframe rendered (markers warped into a 640x480 image) and
// detected; VO poses drifted (random-walk scale, rotation and translation errors) under an
// unknown similarity, with simulated floor map points per keyframe; then multiple line
// convergence, plane alignment, the VO path corrected by the markers and the ground plane
// (scale from the camera height, tilt from the floor normal) and the local frame.
#pragma once

#include <cstdint>
#include <string>

#include <Eigen/Core>

#include "engine/localization/markers/marker_detector.h"

namespace geoloc::testing {

struct SeedScenarioOptions {
  bool look_at_floor = false;       // camera pitch: horizon_pitch_deg or floor_pitch_deg down
  double horizon_pitch_deg = 25;
  double floor_pitch_deg = 55;
  double height_m = 1.4;            // camera above the floor
  // The true camera height varies: 3 cm white per keyframe (the walking bob at the keyframes'
  // random phases) plus a slow wander height_wander_m * sin(2 pi s / lambda + phi) over the
  // walked distance s, lambda uniform in [6, 12] m, phi uniform (the carrier's posture; drawn
  // from a stream of its own, so 0 leaves every other draw as before).
  double height_wander_m = 0.04;
  // The floor is not exactly planar: z = floor_undulation_m sin(2 pi y / L1 + p1) +
  // x tan(floor_cross_slope_deg) sin(2 pi y / L2 + p2), L1, L2 uniform in [20, 40] m, phases
  // uniform (own stream); the markers lie on it (tilted with it), the target's truth is its
  // position in the origin marker's frame. Default 0: planar (the seed's plane alignment and
  // every tilt correction here assume it); 0.03 m gives slope changes up to 0.3-0.5 deg.
  double floor_undulation_m = 0;
  double floor_cross_slope_deg = 0;
  double lateral_offset_m = 0.4;    // walk line left of the origin marker
  double step_m = 0.12;             // keyframe spacing
  double attitude_jitter_deg = 1.0; // true attitude wobble per keyframe
  // VO errors per keyframe step (random walks): log-scale, rotation (deg), translation
  // (fraction of the step, per axis).
  double vo_scale_walk = 0.003;
  double vo_rotation_walk_deg = 0.03;
  double vo_translation_noise = 0.01;
  // Feature-depth dependence of the VO noise (monocular VO physics): the scale walk grows with
  // the depth D of the tracked features (new points are triangulated with a relative depth
  // error ~ D / baseline), the rotation walk shrinks with it (a rotation dtheta and a
  // translation D dtheta give the same image motion, so far features pin the rotation). D is
  // where the optical axis meets the floor, height / sin(pitch): 3.3 m at the horizon pitch,
  // 1.7 m at the floor pitch; the walks above are those at vo_reference_depth_m (their
  // geometric mean), so the average noise over both attitudes is unchanged.
  bool depth_dependent_vo_noise = true;
  double vo_reference_depth_m = 2.38;
  double map_point_noise_m = 0.01;  // SLAM map points near the origin and the target markers
  // Estimation: the seed's one VO scale for the whole path (false), or the path corrected by
  // the scale and the floor tilt (vo_path_correction.h; from the markers, and with the options
  // below from the ground plane).
  bool correct_vo_path = true;
  // Path correction's scale: the log scale smoothed over every metric detection of both markers
  // (SmoothLogScale: each detection's PnP range over its VO range, weighted by its PnP range
  // sigma) with this VO scale walk per keyframe (the estimator's calibration: the nominal
  // figure, not the repetition's); false (default, measured slightly better): one knot per
  // marker (its fusion's scale at the mean keyframe of its detections).
  bool smooth_scale = false;
  double estimator_scale_walk = 0.003;
  // Diagnostic (not an estimator): the knots (smooth_scale false) take the true VO scale at
  // their keyframes, to separate the error of the scale seen at the markers from the rest.
  bool oracle_knot_scale = false;
  // Ground-plane scale (ground_plane_scale.h; replaces the knots / smooth_scale): the camera
  // height over the floor, measured in metres at the marker detections (median of the PnP
  // centres along the floor normal) and in VO units at every keyframe from the floor map points
  // that keyframe sees, gives a log-scale observation per keyframe, smoothed with every
  // detection's PnP scale (walk estimator_scale_walk). The height model (the assumption): a slow
  // wander (1-sigma ground_height_sigma_m, correlation length ground_height_correlation_m; a
  // state of the smoother, SmoothLogScaleWithGroundHeight) plus a white part per keyframe
  // (ground_height_white_sigma_m: the bob). ground_height_state false: SmoothLogScale with
  // every ground observation independent, sigma the two parts together.
  bool ground_plane_scale = true;
  bool ground_height_state = true;
  double ground_height_sigma_m = 0.03;
  double ground_height_correlation_m = 2.5;
  double ground_height_white_sigma_m = 0.03;
  // Ground-plane tilt (the same floor planes): the VO's tilt drift observed at every keyframe as
  // its floor normal against the origin's floor normal (FloorTiltVector), both tilt components
  // smoothed as random walks of estimator_rotation_walk_deg per keyframe with the origin (zero)
  // and the target plane's tilt, instead of the tilt interpolated between the two markers only.
  // Assumes the floor planar: its normal within floor_flatness_deg (1-sigma) of the origin's
  // everywhere (as the two-marker tilt correction also assumes; floor_undulation_m tests it).
  bool ground_plane_tilt = true;
  double floor_flatness_deg = 0.1;
  double estimator_rotation_walk_deg = 0.03;
  // The VO's floor map points per keyframe (for the two options above; their own random
  // stream): features uniform over the image, kept where the ray meets the floor within
  // floor_max_distance_m; floor_clutter_fraction of them stop on objects 0.05-1 m above the
  // floor instead; triangulation noise along the ray sigma = floor_depth_noise_per_m * d^2
  // (1.6 cm at 2 m, 10 cm at 5 m) and 1 mm/m across it; in the VO frame with the keyframe's
  // drift and local VO scale.
  int floor_features_per_keyframe = 250;
  double floor_max_distance_m = 8;
  double floor_clutter_fraction = 0.2;
  double floor_depth_noise_per_m = 0.004;
  double max_range_m = 5;           // render a keyframe only when a marker is nearer
  uint64_t seed = 1;
};

struct SeedRunResult {
  bool ok = false;
  std::string reason;               // when !ok
  Eigen::Vector3d target_local = Eigen::Vector3d::Zero();  // estimate, origin-marker frame (m)
  Eigen::Vector3d truth = Eigen::Vector3d::Zero();         // the target, origin-marker frame
  Eigen::Vector3d error = Eigen::Vector3d::Zero();         // estimate - truth
  double distance_error_m = 0;      // |target| estimate - truth distance
  int rendered_frames = 0;
  int origin_rays = 0, target_rays = 0;
  double origin_baseline_deg = 0, target_baseline_deg = 0;
  double plane_correction_deg = 0;
  double scale_error = 0;           // estimated / true metres per VO unit - 1 (at the origin)
  double target_tilt_deg = 0;       // VO tilt drift seen at the target (floor normals)
  // Diagnostic floor: the along-track error the VO scale walk leaves between the last origin
  // detection and the first target detection even when the scale is known exactly at both
  // (true log scale interpolated linearly between them, the Brownian-bridge mean), metres.
  double bridge_error_m = 0;
  int gap_keyframes = 0;            // keyframes between those two detections
  // ground_plane_scale: the reference height (m, estimate - truth of the mean true height), the
  // keyframes with a floor plane, and the RMS error of the smoothed log scale over the gap.
  double reference_height_error_m = 0;
  int ground_keyframes = 0;
  double gap_log_scale_rms = 0;
};

// The target's true position in the origin marker's frame on a planar floor (its xy on any).
Eigen::Vector3d SeedTargetTruth();

// One repetition. The detector must know both markers (ids 0 and 1, 0.20 m, DICT_4X4_50).
SeedRunResult RunSeedScenario(const SeedScenarioOptions& options, const MarkerDetector& detector);

// The detector options the scenario's markers need.
MarkerDetectorOptions SeedDetectorOptions();

}  // namespace geoloc::testing
