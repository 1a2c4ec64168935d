// Parameters of the session fusion engine, one struct per engine (CONVENTIONS.md). Defaults
// are the ones measured in fusion_evaluation_test.cc; `Validate()` rejects unusable values.
#pragma once

#include "absl/status/status.h"

namespace geoloc {

enum class FusionMethod {
  kPaperScale,  // seed 000 sec. 4.2-4.3: eq. (3) ML scale + scale-chosen/reset, SE(3) graph
  kPoseGraph,   // default: robust Sim(3) init + robust Ceres pose graph with per-keyframe scale
};

enum class RobustLoss { kNone, kHuber, kCauchy };

enum class VoEdgeModel {
  kSim3,             // every keyframe carries a log-scale with a random-walk prior (default)
  kSe3SegmentScale,  // one scale per VO segment (the random walk is pinned to ~0)
};

// Seed 000 sec. 4.2: pairs of fix distances d_s (VO units) vs d_g (m), eq. (3), and the
// scale-chosen / scale-reset rule over windows of three consecutive estimates.
struct PaperScaleOptions {
  double r_in = 0.04;      // sigma/mean <= r_in over the last three estimates: scale chosen
  double r_out = 0.02;     // sigma/mean >= r_out once chosen: scale reset (paper's values)
  double sigma_s = 0.05;   // eq. (1) noise of d_s, VO units
  double sigma_g_m = 3.0;  // eq. (1) noise of d_g, metres
  double min_pair_distance_m = 20;  // a new fix pairs with the previous one this far away
  double edge_sigma = 1.0;          // eq. (5) information = identity: 1 rad, 1 m per edge
  absl::Status Validate() const;
};

// How the server turns a keyframe's wire AltitudeObservation into the fusion's HeightObservation
// (server/pose_convert.cc). The barometric height is WGS84 ellipsoidal by the protocol (the
// client applies its geoid / take-off calibration); the AGL (rangefinder, vertical) is added
// to the map's DEM height under the current estimate (the keyframe's GNSS, else the newest
// fused pose), and only where the map has a DEM there. The fused sigma is
//   barometric:  barometric_sigma_m
//   AGL:         sqrt(agl_sigma_m^2 + dem_sigma_m^2 + (slope * horizontal sigma)^2)
// with the DEM slope at that place and the horizontal sigma of the place (GNSS sigma, else the
// fused pose's, plus agl_motion_sigma_m for the step since). With both, both are fused.
struct AltitudeInputOptions {
  bool use_barometric = true;
  // Barometer against the ellipsoid after the client's calibration: a few decimetres of noise
  // plus a slowly drifting offset (weather, about 1 m per hour); 1.5 m covers both, and keeps
  // a biased GNSS height (3 m sigma) from pulling the vertical.
  double barometric_sigma_m = 1.5;
  bool use_agl = true;
  double agl_sigma_m = 0.3;  // rangefinder noise
  double dem_sigma_m = 1.0;  // DEM height error (SRTM-class terrain DEMs: metres)
  // Horizontal uncertainty of the newest fused pose as the place of this keyframe (it is the
  // previous keyframe's): about one keyframe step.
  double agl_motion_sigma_m = 5;
  absl::Status Validate() const;
};

struct FusionOptions {
  FusionMethod method = FusionMethod::kPoseGraph;
  VoEdgeModel vo_edge_model = VoEdgeModel::kSim3;

  // Robust loss on fix / GNSS priors, on the whitened residual (units of sigma).
  RobustLoss robust_loss = RobustLoss::kCauchy;
  double robust_loss_scale = 3.0;
  // A fix whose whitened position residual exceeds this after a full optimization (or whose
  // Mahalanobis distance to the prediction exceeds it in the sliding window) is not used.
  double outlier_gate_sigma = 5.0;

  // VO noise model (per edge between consecutive keyframes, length d metres).
  double vo_rotation_sigma_deg_per_sqrt_100m = 0.5;
  double vo_rotation_sigma_floor_deg = 0.02;
  double vo_translation_sigma_fraction = 0.02;  // of the step length
  double vo_translation_sigma_floor_m = 0.02;
  double scale_walk_sigma_per_sqrt_100m = 0.03;  // log-scale random walk (kSim3): the prior
  // Scale-drift rate learnt from the session (kSim3, pose graph): each scheduled full solution
  // measures the log-scale change dl of its smoothed trajectory over consecutive stretches of
  // scale_walk_learning_stretch_m (EM style: dl^2 plus the solution's variance of both ends),
  // sigma^2 = (w0 * prior^2 + sum E[dl^2]) / (w0 + metres / 100) with w0 =
  // scale_walk_prior_weight_100m, clamped to [min, max] factor x the prior. The live state uses
  // it from that solution's apply point on (scheduled by keyframe count: replay-speed
  // independent), so in GNSS denial the covariance grows with distance at the rate this VO
  // actually drifts, and the filter follows the scale as fast as it really wanders.
  bool learn_scale_walk = true;
  double scale_walk_learning_stretch_m = 100;
  double scale_walk_prior_weight_100m = 3;
  double scale_walk_learned_min_factor = 0.5;
  double scale_walk_learned_max_factor = 5;
  // The live (causal) graphs use the learnt rate times this: a filter lags behind the scale
  // trends a random walk does not model, and the larger process noise both follows them and
  // keeps the live covariance honest (the smoothed solutions use the learnt rate itself).
  double scale_walk_live_inflation = 2.0;

  // Initialisation of a VO segment (robust Umeyama over its fixes).
  int min_fixes_to_initialize = 3;
  double init_inlier_threshold_m = 10;
  double init_min_spread_m = 10;         // RMS spread of the fixes along the track
  double init_min_lateral_spread_m = 4;  // below: collinear, needs fix rotations or attitude
  int init_ransac_iterations = 300;

  // Incremental operation.
  int sliding_window_keyframes = 20;  // per-keyframe solve over the newest keyframes
  int window_max_iterations = 5;
  int max_window_extension = 300;  // window reaches back to the last fix (bounded)
  int full_max_iterations = 30;
  // Full optimizations are scheduled by keyframe count, never by wall clock, so the live answer
  // is a function of the keyframes / fixes received so far, not of the replay speed: a snapshot
  // of keyframes [0, k) is taken at AddKeyframe(k) when absolute constraints arrived since the
  // last one and max(min_interval, fraction * k) keyframes passed; it is solved by Optimize()
  // (the server's pool) or, if nobody did, by AddKeyframe(k + lag), which applies it to the live
  // state (scale, drift, biases and judged fixes carried forward) before answering.
  int full_optimization_min_interval = 10;
  double full_optimization_interval_fraction = 0.01;
  int full_optimization_lag_keyframes = 3;
  int full_max_keyframes = 4000;           // full optimization covers the newest N; 0 = all
  double changed_pose_threshold_m = 0.05;  // Optimize() reports poses moved further
  double changed_pose_threshold_deg = 0.1;

  // Optional sensors.
  bool use_gnss = true;                      // GNSS as absolute priors (robust loss)
  bool initialize_from_gnss = true;          // GNSS may initialise a segment without fixes
  bool use_attitude = true;                  // IMU tilt (and yaw if given) priors
  bool use_height = true;                    // barometric / AGL height priors (robust loss)
  int gnss_full_optimization_interval = 10;  // new GNSS priors that request an Optimize()

  // VO reset bridge: consecutive keyframes across a reset move at most this fast.
  double bridge_max_speed_mps = 15;
  double bridge_rotation_sigma_deg = 15;

  // Status: LOCALIZED needs an absolute constraint within this time and a small sigma.
  double localized_max_time_from_fix_s = 10;
  double localized_max_sigma_m = 10;

  PaperScaleOptions paper;
  AltitudeInputOptions altitude;  // wire altitude -> height priors (server side)

  absl::Status Validate() const;
};

}  // namespace geoloc
