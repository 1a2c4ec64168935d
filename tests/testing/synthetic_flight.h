// Test support for the fusion engine (library geoloc::fusion_testing, not linked into the
// server): a street-following flight over a block grid with ground truth, monocular VO with
// realistic drift (log-scale drift per 100 m + random walk, rotation random walk, resets),
// fixes with noise / latency / gross outliers / a fix-free gap, IMU tilt, and a KITTI loader.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "engine/fusion/fusion_types.h"
#include "common/geometry/rigid3.h"

namespace geoloc::fusion_testing {

struct VoDriftOptions {
  double scale_drift_pct_per_100m = 2.0;     // deterministic log-scale drift, random sign
  double scale_walk_pct_per_sqrt100m = 0.3;  // random-walk part
  double rotation_walk_deg_per_sqrt100m = 0.5;
  double translation_noise = 0.01;   // per-step direction noise, fraction of the step
  std::vector<int> reset_keyframes;  // a new VO segment starts at each of these
};

struct FixOptions {
  double fraction = 0.3;                    // share of keyframes with a fix
  double sigma_min_m = 1, sigma_max_m = 3;  // horizontal 1-sigma per fix (vertical 1.5x)
  double rotation_sigma_deg = 1.5;          // <= 0: fixes carry no orientation
  double outlier_fraction = 0;              // replaced by gross outliers
  double outlier_min_m = 50, outlier_max_m = 500;
  double gap_start_s = -1, gap_end_s = -1;  // no fixes in [start, end)
  int latency_keyframes = 2;                // fix delivered after this many more keyframes
  double tilt_sigma_deg = 0.5;              // IMU tilt on every keyframe; <= 0: none
};

// GNSS positions carried by the keyframes themselves (KeyframeInput::gnss), e.g. a receiver on
// every n-th keyframe, with an optional denial stretch (jamming) by keyframe index.
struct GnssOptions {
  int every_n = 0;  // 0: no GNSS
  double horizontal_sigma_m = 2, vertical_sigma_m = 3;
  int denial_first = -1, denial_last = -1;  // no GNSS on keyframes [first, last)
};

struct StreetFlightOptions {
  double length_m = 2000;
  double speed_mps = 5;
  double keyframe_interval_s = 0.5;
  double altitude_m = 40;
  double block_min_m = 80, block_max_m = 250;
  double turn_radius_m = 10;
  double wobble_deg = 2;  // roll/pitch oscillation of the camera
  double first_straight_m = 0;  // > 0: the first street is this long (a straight start)
  VoDriftOptions vo;
  FixOptions fixes;
  GnssOptions gnss;
  uint64_t seed = 7;
};

struct TimedFix {
  Fix fix;
  int deliver_after = 0;  // AddFix after AddKeyframe of this keyframe index
  bool outlier = false;
};

struct SyntheticFlight {
  std::vector<Rigid3d> enu_from_cam;      // ground truth per keyframe
  std::vector<double> distance_m;         // along-track distance
  std::vector<double> true_metric_scale;  // metres per VO unit at each keyframe
  std::vector<KeyframeInput> keyframes;
  std::vector<TimedFix> fixes;  // sorted by deliver_after
};

// True street-following path (straight blocks joined by 90 deg turns), nadir camera.
std::vector<Rigid3d> MakeStreetPath(const StreetFlightOptions& options, std::vector<double>* times);

// VO keyframes for ground-truth poses (segments per reset, random Sim3 frames and scales).
void SimulateVo(const std::vector<Rigid3d>& enu_from_cam, const std::vector<double>& times,
                const VoDriftOptions& options, uint64_t seed, SyntheticFlight* flight);

// Fixes and IMU tilt for a flight with ground truth and keyframes.
void SimulateFixes(const FixOptions& options, uint64_t seed, SyntheticFlight* flight);

// GNSS observations on the flight's keyframes (replaces any), noise drawn from `seed`.
void SimulateGnss(const GnssOptions& options, uint64_t seed, SyntheticFlight* flight);

SyntheticFlight MakeStreetFlight(const StreetFlightOptions& options);

// KITTI odometry: ground truth (12 values per line, camera 0 in the first camera frame) and a
// monocular estimate (`with_index`: "frame_idx + 12 values"). The flight uses the estimate as
// VO (real drift), ground truth rotated into ENU (x east, z north, -y up), 10 Hz timestamps.
absl::StatusOr<SyntheticFlight> LoadKittiFlight(const std::string& ground_truth_path,
                                                const std::string& vo_path, int keyframe_step,
                                                const FixOptions& fixes, uint64_t seed);

}  // namespace geoloc::fusion_testing
