// Metric correction of a monocular VO path between marker sightings (issue 13; the seed's
// section 2.4 uses one VO scale for the whole path). A monocular VO drifts in scale and in
// rotation as random walks. Marker detections observe both at the keyframes that see a marker:
// the scale as the PnP range over the VO range (VoScaleFromDetection), the tilt as the floor
// normal around a marker (plane alignment, section 2.5) against the reference floor normal at
// the origin. Between two observations the conditional mean of a random walk is the linear
// interpolation (a Brownian bridge), so the per-step log scale and tilt-correction rotation
// vector are interpolated linearly over the keyframe index, held constant beyond the first and
// last observation, and the path is re-integrated step by step:
//   c'_k = c'_{k-1} + s_{k-1/2} C_{k-1/2} (c_k - c_{k-1}),   R'_k = C_k R_k,
// starting from c'_anchor = s_anchor c_anchor. The result is metric; near the anchor keyframe
// it is the VO frame scaled by s_anchor about the VO origin (map points there map as s_anchor x).
#pragma once

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/geometry/rigid3.h"

namespace geoloc {

struct ScaleSample {
  int keyframe = 0;
  double metres_per_vo_unit = 0;  // > 0
};

struct TiltAnchor {
  int keyframe = 0;
  // Rotation applied on the left of vo_from_cam at that keyframe (e.g. the rotation taking the
  // floor normal seen there onto the reference floor normal; identity at the reference).
  Eigen::Quaterniond correction = Eigen::Quaterniond::Identity();
};

struct VoPathCorrectionOptions {
  // Each scale knot is the median log scale of the samples within +- this many keyframes (the
  // per-detection PnP range noise is larger than the VO scale change over a few keyframes).
  int scale_half_window = 5;

  // INVALID_ARGUMENT for a negative window.
  absl::Status Validate() const;
};

struct VoPathCorrection {
  std::vector<Rigid3d> metric_from_cam;     // per keyframe, corrected and metric
  std::vector<double> metres_per_vo_unit;   // per keyframe, the interpolated scale
  std::vector<Eigen::Vector3d> tilt_rad;    // per keyframe, rotation vector of C_k
  double anchor_scale = 0;                  // s_anchor: metric ~= anchor_scale * VO near anchor
};

// One noisy observation of the log VO scale (log metres per VO unit) at a keyframe, e.g. the
// PnP range of a metric detection over its VO range, with its 1-sigma.
struct LogScaleObservation {
  int keyframe = 0;
  double log_scale = 0;
  double sigma = 0.01;  // > 0
};

struct LogScaleSmootherOptions {
  // 1-sigma of the VO's log-scale random walk per keyframe step (the VO's calibrated drift).
  double walk_sigma = 0.003;
  // Robust reweighting: observations whose normalized residual exceeds cauchy_k are
  // down-weighted by the Cauchy weight 1 / (1 + (r / cauchy_k)^2), over this many rounds.
  double cauchy_k = 2.5;
  int robust_rounds = 3;
  absl::Status Validate() const;  // INVALID_ARGUMENT for non-positive values
};

// The posterior mean of the per-keyframe log scale x_0 .. x_{n-1} of a random walk
// (x_k - x_{k-1} ~ N(0, walk_sigma^2)) given the observations: the minimiser of
//   sum_k (x_k - x_{k-1})^2 / walk_sigma^2 + sum_i w_i (x_{k_i} - z_i)^2 / sigma_i^2,
// a tridiagonal system (the Rauch-Tung-Striebel smoother's mean), solved exactly; between
// observed stretches it is the linear Brownian-bridge interpolation, at either end of an
// observed stretch it weighs every observation of the stretch. INVALID_ARGUMENT for bad
// options, n < 1, no observation, one outside the path or a non-finite / non-positive sigma.
absl::StatusOr<std::vector<double>> SmoothLogScale(int n, const std::vector<LogScaleObservation>& observations,
                                                   const LogScaleSmootherOptions& options = {});

// INVALID_ARGUMENT for bad options, an empty path, an anchor outside it, no scale sample, a
// sample or tilt anchor outside the path, a non-positive or non-finite scale, or an invalid
// rotation.
absl::StatusOr<VoPathCorrection> CorrectVoPath(const std::vector<Rigid3d>& vo_from_cam, int anchor,
                                               const std::vector<ScaleSample>& scales,
                                               const std::vector<TiltAnchor>& tilts,
                                               const VoPathCorrectionOptions& options = {});

}  // namespace geoloc
