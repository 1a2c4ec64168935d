// Seed 002's markers experiment as a synthetic, repeatable run (issue 13 item 5): origin marker
// at the start, target at X 0.532 m, Y 15.70 m, both 0.20 m on the floor; a right-angle walk
// at camera height past both; each keyframe rendered (markers warped into a 640x480 image) and
// detected; VO poses drifted (random-walk scale, rotation and translation errors) under an
// unknown similarity; then multiple line convergence, plane alignment and the local frame.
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
  // the scale seen at every detection and the floor tilt at both markers (vo_path_correction.h).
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
  double max_range_m = 5;           // render a keyframe only when a marker is nearer
  uint64_t seed = 1;
};

struct SeedRunResult {
  bool ok = false;
  std::string reason;               // when !ok
  Eigen::Vector3d target_local = Eigen::Vector3d::Zero();  // estimate, origin-marker frame (m)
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
};

// The target's true position in the origin marker's frame.
Eigen::Vector3d SeedTargetTruth();

// One repetition. The detector must know both markers (ids 0 and 1, 0.20 m, DICT_4X4_50).
SeedRunResult RunSeedScenario(const SeedScenarioOptions& options, const MarkerDetector& detector);

// The detector options the scenario's markers need.
MarkerDetectorOptions SeedDetectorOptions();

}  // namespace geoloc::testing
