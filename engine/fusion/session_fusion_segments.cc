// SessionFusion, second part: VO segment initialisation (robust Sim(3) for the pose graph, the
// scale-chosen intervals for the paper method), the paper's full SE(3) optimization, and the
// FusedPose reporting with the LOCALIZED / PREDICTED / NOT_INITIALIZED rules.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "engine/fusion/session_fusion.h"
#include "engine/fusion/sim3_alignment.h"

namespace geoloc {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
constexpr int kMaxGravitySamples = 100;
constexpr int kMaxBootstrapSolveNodes = 400;
constexpr size_t kMaxInitCorrespondences = 200;
// Keyframes searched back for a GNSS position while a new VO segment is not aligned.
constexpr int kBridgeGnssLookback = 50;

double MaxSigma(const Eigen::Matrix3d& covariance) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(covariance);
  return std::sqrt(std::max(0.0, eig.eigenvalues().maxCoeff()));
}

}  // namespace

void SessionFusion::TryInitialize(int seg) {
  SegmentRecord& segment = segments_[seg];
  if (segment.absolute_count <= segment.attempted_with) return;  // nothing new since last try
  segment.attempted_with = segment.absolute_count;
  if (static_cast<int>(segment.absolute_count) < options_.min_fixes_to_initialize) {
    segment.reason = absl::StrCat("waiting for absolute fixes: ", segment.absolute_count, " of ",
                                  options_.min_fixes_to_initialize);
    return;
  }
  // The newest correspondences (bounded, so a segment that never aligns costs O(1) per call).
  std::vector<AlignmentCorrespondence> corr;
  std::vector<int> corr_fix;  // FixRecord index, -1 for GNSS
  for (int k = segment.last; k >= segment.first && corr.size() < kMaxInitCorrespondences; --k) {
    const KeyframeRecord& r = keyframes_[k];
    for (int f : r.fixes) {
      const Fix& fix = fixes_[f].fix;
      AlignmentCorrespondence c;
      c.point_in_vo = r.input.vo_from_cam.translation;
      c.point_in_enu = fix.position_in_enu;
      c.sigma_m = std::sqrt(std::max(fix.covariance(0, 0), fix.covariance(1, 1)));
      if (fix.enu_from_cam) {
        c.enu_from_vo_rotation = (*fix.enu_from_cam * r.input.vo_from_cam.rotation.inverse());
      }
      corr.push_back(c);
      corr_fix.push_back(f);
    }
    if (options_.use_gnss && options_.initialize_from_gnss && r.input.gnss) {
      AlignmentCorrespondence c;
      c.point_in_vo = r.input.vo_from_cam.translation;
      c.point_in_enu = r.input.gnss->position_in_enu;
      c.sigma_m = r.input.gnss->horizontal_sigma_m;
      corr.push_back(c);
      corr_fix.push_back(-1);
    }
  }
  std::vector<Eigen::Vector3d> down_in_vo;
  if (options_.use_attitude) {
    const int count = segment.last - segment.first + 1;
    const int step = std::max(1, count / kMaxGravitySamples);
    for (int k = segment.first; k <= segment.last; k += step) {
      const KeyframeRecord& r = keyframes_[k];
      if (!r.input.attitude) continue;
      const Eigen::Vector3d down_in_cam =
          r.input.attitude->enu_from_cam.inverse() * Eigen::Vector3d(0, 0, -1);
      down_in_vo.push_back(r.input.vo_from_cam.rotation * down_in_cam);
    }
  }
  RobustAlignmentOptions ransac;
  ransac.max_iterations = options_.init_ransac_iterations;
  ransac.inlier_threshold_m = options_.init_inlier_threshold_m;
  ransac.min_inliers = options_.min_fixes_to_initialize;
  ransac.min_spread_m = options_.init_min_spread_m;
  ransac.min_lateral_spread_m = options_.init_min_lateral_spread_m;
  ransac.allow_unobserved_roll = true;
  ransac.seed = 1 + seg;
  const absl::StatusOr<RobustAlignmentResult> result =
      RobustSim3Alignment(corr, down_in_vo, ransac);
  if (!result.ok()) {
    if (!segment.initialized) segment.reason = std::string(result.status().message());
    return;
  }
  // A provisional (roll-free) segment is re-aligned only once the roll is determined.
  if (segment.initialized && result->roll_unobserved) return;
  segment.roll_unobserved = result->roll_unobserved;
  const bool reinitialize = segment.initialized;
  if (reinitialize) {
    // Re-initialisation: a scheduled snapshot solved with the old roll must not reach the live
    // state; the next full optimization corrects every earlier keyframe (TrajectoryUpdate).
    scheduled_.reset();
    constraints_since_snapshot_ = std::max(constraints_since_snapshot_, 1);
    last_snapshot_size_ = 0;
  }
  for (size_t i = 0; i < corr.size(); ++i) {
    if (corr_fix[i] < 0) continue;
    FixRecord& rec = fixes_[corr_fix[i]];
    rec.judgement = Judgement::kLocal;
    rec.inlier = result->inliers[i];
    if (rec.inlier) {
      ++fixes_used_;
      last_fix_source_ = rec.fix.source;
      AddConstraintTime(seg, keyframes_[rec.keyframe].input.timestamp_s);
    }
  }
  InitializeSegment(seg, result->enu_from_vo);
  if (reinitialize) RebuildConstraintTimes();  // the judgements above were counted again
}

void SessionFusion::InitializeSegment(int seg, const Sim3d& enu_from_vo) {
  SegmentRecord& segment = segments_[seg];
  segment.initialized = true;
  segment.reason.clear();
  for (int k = segment.first; k <= segment.last; ++k) {
    KeyframeRecord& r = keyframes_[k];
    r.has_state = true;
    r.enu_from_cam = enu_from_vo.TransformPose(r.input.vo_from_cam);
    r.log_scale = std::log(enu_from_vo.scale);
    r.metric_scale = enu_from_vo.scale;
  }
  // Bootstrap: refine the segment now when it is short, and give every keyframe a covariance.
  GraphInput input = BuildGraphInput(segment.first, segment.last + 1, true);
  GateNewFixes(&input);
  PoseGraph graph(Config(), input.nodes, input.fixes, input.boundary, input.boundary_gradient);
  if (input.nodes.size() <= kMaxBootstrapSolveNodes) graph.Solve(options_.full_max_iterations);
  WriteBack(input, graph, graph.Marginals(), true);
  pending_full_ = true;
  window_dirty_ = false;
}

void SessionFusion::PaperSetUnoptimized(int k, const PaperInterval& interval, int index) {
  KeyframeRecord& r = keyframes_[k];
  r.enu_from_cam = interval.enu_from_vo.TransformPose(r.input.vo_from_cam);
  r.metric_scale = interval.enu_from_vo.scale;
  r.log_scale = 0;
  r.paper_interval = index;
  r.has_state = true;
}

void SessionFusion::RecomputePaperSegment(int seg) {
  SegmentRecord& segment = segments_[seg];
  std::vector<PaperFixSample> samples;
  for (int k = segment.first; k <= segment.last; ++k) {
    const KeyframeRecord& r = keyframes_[k];
    for (int f : r.fixes) {
      const Fix& fix = fixes_[f].fix;
      PaperFixSample s;
      s.keyframe = k;
      s.point_in_vo = r.input.vo_from_cam.translation;
      s.point_in_enu = fix.position_in_enu;
      if (fix.enu_from_cam)
        s.enu_from_vo_rotation = *fix.enu_from_cam * r.input.vo_from_cam.rotation.inverse();
      samples.push_back(s);
    }
  }
  segment.paper_intervals = ComputePaperIntervals(std::move(samples), options_.paper);
  if (segment.paper_intervals.empty()) {
    segment.reason = "paper method: no absolute scale chosen yet (needs 3 consistent pairs)";
    return;
  }
  if (segment.initialized) return;
  segment.initialized = true;
  segment.reason.clear();
  for (int k = segment.first; k <= segment.last; ++k) {
    const PaperInterval* iv = PaperIntervalFor(segment.paper_intervals, k);
    PaperSetUnoptimized(k, *iv, static_cast<int>(iv - segment.paper_intervals.data()));
  }
  GraphInput input = BuildGraphInput(segment.first, segment.last + 1, true);
  PoseGraph graph(Config(), input.nodes, input.fixes, input.boundary, input.boundary_gradient);
  WriteBack(input, graph, graph.Marginals(), true);
}

std::vector<FusedPose> SessionFusion::OptimizePaper() {
  // Seed 000 sec. 4.3 on the unoptimized trajectory (every keyframe scaled by its interval's
  // lambda and aligned with its T_gs): SE(3) edges = relative poses of that trajectory with
  // identity information, the fixes as position priors.
  pending_full_ = false;
  const int n = static_cast<int>(keyframes_.size());
  const int first =
      options_.full_max_keyframes > 0 ? std::max(0, n - options_.full_max_keyframes) : 0;
  std::vector<FusedPose> before;
  std::vector<int> before_keyframes;
  for (int k = first; k < n; ++k) {
    KeyframeRecord& r = keyframes_[k];
    if (!r.has_state) continue;
    before.push_back(MakePose(k));
    before_keyframes.push_back(k);
    const SegmentRecord& s = segments_[r.segment];
    const PaperInterval* iv = PaperIntervalFor(s.paper_intervals, k);
    PaperSetUnoptimized(k, *iv, static_cast<int>(iv - s.paper_intervals.data()));
  }
  GraphInput input = BuildGraphInput(first, n, false);
  input.boundary.reset();
  if (!input.nodes.empty() && input.keyframe_of_node[0] < first) {
    input.nodes.erase(input.nodes.begin());
    input.keyframe_of_node.erase(input.keyframe_of_node.begin());
    for (PoseGraphFix& f : input.fixes) --f.node;
  }
  if (!input.nodes.empty()) input.nodes[0].link_to_previous = NodeLink::kNone;
  for (PoseGraphNode& node : input.nodes) node.vo_from_cam = node.enu_from_cam;  // metric edges
  PoseGraph graph(Config(), input.nodes, input.fixes, std::nullopt);
  graph.Solve(options_.full_max_iterations);
  WriteBack(input, graph, graph.Marginals(), false);
  std::vector<FusedPose> changed = ChangedPoses(before_keyframes, before);
  ++full_optimizations_;
  return changed;
}

FusedPose SessionFusion::MakePose(int k, bool live) const {
  const KeyframeRecord& r = keyframes_[k];
  const SegmentRecord& segment = segments_[r.segment];
  FusedPose p;
  p.seq = r.input.seq;
  p.fix_count = fixes_used_;
  p.last_fix_source = last_fix_source_;
  const bool smoothed = !live && r.smoothed_stamp >= r.live_stamp;
  if (smoothed || r.has_state) {
    p.enu_from_cam = smoothed ? r.smoothed_enu_from_cam : r.enu_from_cam;
    p.metric_scale = smoothed ? r.smoothed_metric_scale : r.metric_scale;
    double sigma = std::numeric_limits<double>::infinity();
    if (smoothed || r.has_covariance) {
      const Matrix7d& covariance = smoothed ? r.smoothed_covariance : r.covariance;
      p.position_covariance = covariance.block<3, 3>(3, 3);
      // The manifold tangent is half the rotation vector (see StatePriorCost): angle = 2 d.
      p.heading_sigma_deg = 2 * std::sqrt(std::max(0.0, covariance(2, 2))) * kRadToDeg;
      sigma = MaxSigma(p.position_covariance);
    }
    const std::vector<double>& times =
        smoothed && segment.smoothed_times_stamp >= 0 ? segment.smoothed_constraint_times
                                                       : segment.constraint_times;
    const double t = r.input.timestamp_s;
    double nearest = std::numeric_limits<double>::infinity();
    auto it = std::lower_bound(times.begin(), times.end(), t);
    if (it != times.end()) nearest = *it - t;
    if (it != times.begin()) nearest = std::min(nearest, t - *(it - 1));
    const bool paper = options_.method == FusionMethod::kPaperScale;
    if (segment.roll_unobserved) {
      p.state = PoseState::kPredicted;
      p.reason = "straight track without gravity: position answered, rotation about the track "
                 "not observable yet";
    } else if (nearest > options_.localized_max_time_from_fix_s) {
      p.state = PoseState::kPredicted;
      p.reason = std::isfinite(nearest)
                     ? absl::StrFormat("no absolute fix within %.0f s (nearest %.0f s)",
                                       options_.localized_max_time_from_fix_s, nearest)
                     : "no absolute fix in this VO segment";
    } else if (!paper && sigma > options_.localized_max_sigma_m) {
      p.state = PoseState::kPredicted;
      p.reason =
          absl::StrFormat("position sigma %.1f m > %.1f m", sigma, options_.localized_max_sigma_m);
    } else {
      p.state = PoseState::kLocalized;
    }
    return p;
  }
  // Not aligned yet: extrapolate from the newest aligned keyframe of an earlier segment.
  for (int s = r.segment - 1; s >= 0; --s) {
    const KeyframeRecord& last = keyframes_[segments_[s].last];
    if (!last.has_state) continue;
    const Rigid3d rel = keyframes_[segment.first].input.vo_from_cam.Inverse() * r.input.vo_from_cam;
    p.state = PoseState::kPredicted;
    p.enu_from_cam = Rigid3d((last.enu_from_cam.rotation * rel.rotation).normalized(),
                             last.enu_from_cam.translation);
    const double dt = r.input.timestamp_s - last.input.timestamp_s;
    const double grow = options_.bridge_max_speed_mps * dt;
    p.position_covariance =
        (last.has_covariance ? Eigen::Matrix3d(last.covariance.block<3, 3>(3, 3))
                             : Eigen::Matrix3d::Zero()) +
        grow * grow * Eigen::Matrix3d::Identity();
    p.heading_sigma_deg = options_.bridge_rotation_sigma_deg;
    p.reason = absl::StrCat("VO reset: new segment not aligned yet (", segment.reason,
                            "); position held at the last aligned keyframe");
    // A GNSS position in the new segment, at or shortly before this keyframe, is closer than
    // the held one (the new VO has no scale yet, so it cannot carry either): answer the newest
    // one when its covariance, grown at the bridge speed since, is the smaller.
    if (options_.use_gnss) {
      const int oldest = std::max(segment.first, k - kBridgeGnssLookback);
      for (int j = k; j >= oldest; --j) {
        const std::optional<GnssObservation>& g = keyframes_[j].input.gnss;
        if (!g) continue;
        const double since = options_.bridge_max_speed_mps *
                             (r.input.timestamp_s - keyframes_[j].input.timestamp_s);
        Eigen::Matrix3d c = Eigen::Vector3d(g->horizontal_sigma_m * g->horizontal_sigma_m,
                                            g->horizontal_sigma_m * g->horizontal_sigma_m,
                                            g->vertical_sigma_m * g->vertical_sigma_m)
                                .asDiagonal();
        c += since * since * Eigen::Matrix3d::Identity();
        if (c.trace() < p.position_covariance.trace()) {
          p.enu_from_cam.translation = g->position_in_enu;
          p.position_covariance = c;
          p.reason = absl::StrCat("VO reset: new segment not aligned yet (", segment.reason,
                                  "); position from the GNSS of keyframe ", keyframes_[j].input.seq);
        }
        break;
      }
    }
    return p;
  }
  p.state = PoseState::kNotInitialized;
  p.reason = segment.reason;
  return p;
}

absl::StatusOr<FusedPose> SessionFusion::PoseOf(uint64_t seq) const {
  std::lock_guard<std::mutex> lock(mu_);
  const int k = FindKeyframe(seq);
  if (k < 0) return absl::NotFoundError(absl::StrCat("no keyframe with seq ", seq));
  return MakePose(k);
}

std::optional<FusedPose> SessionFusion::LatestPose() const {
  std::lock_guard<std::mutex> lock(mu_);
  if (keyframes_.empty()) return std::nullopt;
  return MakePose(static_cast<int>(keyframes_.size()) - 1);
}

std::vector<FusedPose> SessionFusion::AllPoses() const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<FusedPose> out;
  out.reserve(keyframes_.size());
  for (int k = 0; k < static_cast<int>(keyframes_.size()); ++k) out.push_back(MakePose(k));
  return out;
}

size_t SessionFusion::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  return keyframes_.size();
}

FusionStats SessionFusion::stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  FusionStats s;
  s.keyframes = keyframes_.size();
  s.fixes = fixes_.size();
  for (const FixRecord& f : fixes_) {
    if (f.judgement == Judgement::kNew) continue;
    (f.inlier ? s.fixes_used : s.fixes_rejected)++;
  }
  s.segments = segments_.size();
  for (const SegmentRecord& seg : segments_) s.segments_initialized += seg.initialized;
  s.full_optimizations = full_optimizations_;
  s.last_full_optimization_ms = last_full_ms_;
  s.scale_walk_sigma_per_sqrt_100m = scale_walk_sigma_;
  return s;
}

}  // namespace geoloc
