// Scale intervals and alignments of seed 000 sec. 4.2-4.3 from a segment's fixes.
#include "engine/fusion/paper_alignment.h"

#include <algorithm>
#include <tuple>

#include "engine/fusion/paper_scale_estimator.h"
#include "engine/fusion/sim3_alignment.h"

namespace geoloc {

std::vector<PaperInterval> ComputePaperIntervals(std::vector<PaperFixSample> samples,
                                                 const PaperScaleOptions& options) {
  std::sort(samples.begin(), samples.end(), [](const PaperFixSample& a, const PaperFixSample& b) {
    return std::make_tuple(a.keyframe, a.point_in_enu.x(), a.point_in_enu.y(), a.point_in_enu.z()) <
           std::make_tuple(b.keyframe, b.point_in_enu.x(), b.point_in_enu.y(), b.point_in_enu.z());
  });
  std::vector<PaperInterval> intervals;
  PaperScaleEstimator estimator(options);
  int anchor = -1;
  int resets = 0;
  std::vector<int> since_reset;  // fixes used in pairs since the last reset
  for (int i = 0; i < static_cast<int>(samples.size()); ++i) {
    const PaperFixSample& s = samples[i];
    if (anchor < 0) {
      anchor = i;
      since_reset = {i};
      continue;
    }
    const double d_g = (s.point_in_enu - samples[anchor].point_in_enu).norm();
    if (d_g < options.min_pair_distance_m) continue;
    const double d_s = (s.point_in_vo - samples[anchor].point_in_vo).norm();
    const PaperScaleEstimator::Event event = estimator.AddPair(d_s, d_g);
    anchor = i;
    since_reset.push_back(i);
    if (event == PaperScaleEstimator::Event::kReset) {
      ++resets;
      since_reset = {i};
      continue;
    }
    if (event != PaperScaleEstimator::Event::kChosen) continue;
    const double lambda = estimator.chosen_scale();
    const double m_per_vo = 1.0 / lambda;
    Eigen::Quaterniond rotation;
    if (s.enu_from_vo_rotation) {
      rotation = *s.enu_from_vo_rotation;  // T_gj from the fix orientation
    } else {
      std::vector<Eigen::Vector3d> src, dst;
      for (int j : since_reset) {
        src.push_back(samples[j].point_in_vo);
        dst.push_back(samples[j].point_in_enu);
      }
      absl::StatusOr<Sim3d> fit = src.size() >= 3 ? UmeyamaAlignment(src, dst)
                                                  : absl::StatusOr<Sim3d>(absl::UnknownError(""));
      if (fit.ok()) {
        rotation = fit->rotation;
      } else if (!intervals.empty()) {
        rotation = intervals.back().enu_from_vo.rotation;
      } else {
        continue;
      }
    }
    PaperInterval interval;
    interval.chosen_keyframe = s.keyframe;
    interval.lambda = lambda;
    interval.resets_before = resets;
    interval.enu_from_vo =
        Sim3d(m_per_vo, rotation, s.point_in_enu - m_per_vo * (rotation * s.point_in_vo));
    intervals.push_back(interval);
  }
  return intervals;
}

const PaperInterval* PaperIntervalFor(const std::vector<PaperInterval>& intervals, int keyframe) {
  if (intervals.empty()) return nullptr;
  const PaperInterval* found = &intervals.front();
  for (const PaperInterval& iv : intervals) {
    if (iv.chosen_keyframe <= keyframe) found = &iv;
  }
  return found;
}

}  // namespace geoloc
