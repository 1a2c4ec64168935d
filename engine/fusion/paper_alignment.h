// Seed 000 sections 4.2-4.3 over one VO segment: runs the scale-chosen / scale-reset rule over
// its fixes in keyframe order and, each time a scale is chosen at fix j, the alignment
// T_gs = T_gj * T_js^lambda (ENU from VO) from that fix's pose. Recomputed from all fixes, so
// the result does not depend on the order in which fixes arrived.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <vector>

#include "engine/fusion/fusion_options.h"
#include "common/geometry/rigid3.h"

namespace geoloc {

struct PaperFixSample {
  int keyframe = 0;                                        // index in the session
  Eigen::Vector3d point_in_vo = Eigen::Vector3d::Zero();   // camera centre, VO units
  Eigen::Vector3d point_in_enu = Eigen::Vector3d::Zero();  // fix, m
  std::optional<Eigen::Quaterniond> enu_from_vo_rotation;  // from the fix orientation
};

// One "scale chosen" event: from keyframe `chosen_keyframe` on (and before the first event),
// VO maps to ENU with `enu_from_vo` (scale = metres per VO unit = 1 / lambda).
struct PaperInterval {
  int chosen_keyframe = 0;
  double lambda = 0;  // VO units per metre, eq. (3)
  Sim3d enu_from_vo;
  int resets_before = 0;  // scale-resets seen before this choice (diagnostics)
};

// `samples` in any order; they are sorted by (keyframe, position) first. Fixes pair with the
// previous paired fix once they are `min_pair_distance_m` apart. When the choosing fix has no
// orientation, the rotation comes from a Umeyama fit over the fixes since the last reset (a
// deviation: the paper always has the on-board attitude); without enough of them the choice is
// skipped.
std::vector<PaperInterval> ComputePaperIntervals(std::vector<PaperFixSample> samples,
                                                 const PaperScaleOptions& options);

// The interval that applies to keyframe `keyframe` (the latest chosen at or before it, else the
// first); nullptr when there is none.
const PaperInterval* PaperIntervalFor(const std::vector<PaperInterval>& intervals, int keyframe);

}  // namespace geoloc
