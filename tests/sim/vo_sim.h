// Monocular VO as it drifts: each segment starts in a random Sim3 frame (unknown scale,
// rotation, origin); relative motions are integrated with a scale that drifts log-linearly with
// distance (configured %/100 m, random sign per segment, plus a random walk), a rotation
// random walk and translation-direction noise. Tracking resets start a new segment.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "common/geometry/rigid3.h"
#include "tests/sim/random.h"

namespace geoloc::sim {

struct VoOptions {
  double scale_drift_pct_per_100m = 2.0;      // deterministic part of the scale drift
  double scale_walk_pct_per_sqrt100m = 0.3;   // random-walk part
  double rotation_walk_deg_per_sqrt100m = 0.5;
  double translation_noise = 0.01;            // per-step direction noise, fraction of the step
  double resets_per_km = 0;                   // expected tracking resets per km
  double min_initial_scale = 0.2, max_initial_scale = 5.0;  // VO units per metre
  absl::Status Validate() const;
};

struct VoSegment {
  int first_frame = 0;
  Sim3d vo_from_enu;       // at the segment's first frame
  double drift_sign = 1;   // +1: scale grows with distance
};

struct VoTrack {
  std::vector<Rigid3d> vo_from_cam;  // per frame, in its segment's VO frame
  std::vector<int> segment;          // 0-based segment per frame
  std::vector<double> scale;         // VO units per true metre at each frame
  std::vector<VoSegment> segments;
  // A world point (ENU) as frame `i` would triangulate it in its VO frame.
  Eigen::Vector3d ToVo(int i, const Rigid3d& enu_from_cam_i, const Eigen::Vector3d& point_enu) const;
};

// Simulated VO for the true poses `enu_from_cam` (one per keyframe).
VoTrack SimulateVo(const std::vector<Rigid3d>& enu_from_cam, const VoOptions& options, Rng& rng);

}  // namespace geoloc::sim
