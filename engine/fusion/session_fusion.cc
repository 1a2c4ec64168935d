// SessionFusion: keyframe bookkeeping, per-keyframe propagation / sliding window, segment
// initialisation, the full (background-capable) optimization and pose reporting. The paper
// method's scale intervals live in paper_alignment.cc; graphs in pose_graph.cc.
#include "engine/fusion/session_fusion.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace geoloc {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

Rigid3d Compose(const Rigid3d& prev_enu_from_cam, double m_per_vo, const Rigid3d& prev_vo_from_cam,
                const Rigid3d& vo_from_cam) {
  const Rigid3d rel = prev_vo_from_cam.Inverse() * vo_from_cam;
  return Rigid3d(
      (prev_enu_from_cam.rotation * rel.rotation).normalized(),
      prev_enu_from_cam.translation + m_per_vo * (prev_enu_from_cam.rotation * rel.translation));
}

}  // namespace

absl::StatusOr<std::unique_ptr<SessionFusion>> SessionFusion::Create(const FusionOptions& options) {
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  return std::make_unique<SessionFusion>(options);
}

SessionFusion::SessionFusion(const FusionOptions& options)
    : options_(options), scale_walk_sigma_(options.scale_walk_sigma_per_sqrt_100m) {}

PoseGraphConfig SessionFusion::Config() const {
  if (options_.method == FusionMethod::kPaperScale) return PoseGraphConfig::Paper(options_);
  PoseGraphConfig config = PoseGraphConfig::Ours(options_);
  if (options_.vo_edge_model == VoEdgeModel::kSim3) {
    config.scale_walk_sigma_per_sqrt_100m = scale_walk_sigma_;
  }
  return config;
}

double SessionFusion::LearnScaleWalk(const GraphInput& input,
                                     const std::vector<PoseGraphNode>& nodes,
                                     const ChainMarginals& marginals) const {
  if (!options_.learn_scale_walk || options_.method != FusionMethod::kPoseGraph ||
      options_.vo_edge_model != VoEdgeModel::kSim3) {
    return 0;
  }
  // Log-scale change over consecutive VO stretches of about stretch_m metres (long enough that
  // the smoothing of the solution shrinks the changes little, short enough to count many).
  double sum_dl2 = 0, hundreds = 0;
  size_t start = 0;
  double metres = 0;
  for (size_t i = 1; i < nodes.size(); ++i) {
    if (input.nodes[i].link_to_previous != NodeLink::kVo) {
      start = i;
      metres = 0;
      continue;
    }
    const Rigid3d rel = input.nodes[i - 1].vo_from_cam.Inverse() * input.nodes[i].vo_from_cam;
    metres += std::exp(nodes[i - 1].log_scale) * rel.translation.norm();
    if (metres >= options_.scale_walk_learning_stretch_m) {
      const double dl = nodes[i].log_scale - nodes[start].log_scale;
      // EM-style: the expected squared change includes the solution's uncertainty of both ends
      // (their correlation over a stretch is neglected: a slight over-estimate).
      sum_dl2 += dl * dl + marginals.covariance[i](6, 6) + marginals.covariance[start](6, 6);
      hundreds += metres / 100.0;
      start = i;
      metres = 0;
    }
  }
  const double prior = options_.scale_walk_sigma_per_sqrt_100m;
  const double w0 = options_.scale_walk_prior_weight_100m;
  const double sigma = std::sqrt((w0 * prior * prior + sum_dl2) / (w0 + hundreds));
  return std::clamp(sigma, options_.scale_walk_learned_min_factor * prior,
                    options_.scale_walk_learned_max_factor * prior);
}

int SessionFusion::FindKeyframe(uint64_t seq) const {
  auto it = std::lower_bound(keyframes_.begin(), keyframes_.end(), seq,
                             [](const KeyframeRecord& r, uint64_t s) { return r.input.seq < s; });
  if (it == keyframes_.end() || it->input.seq != seq) return -1;
  return static_cast<int>(it - keyframes_.begin());
}

NodeLink SessionFusion::LinkBetween(int a, int b) const {
  if (a < 0 || b != a + 1 || b >= static_cast<int>(keyframes_.size())) return NodeLink::kNone;
  if (!keyframes_[a].has_state || !keyframes_[b].has_state) return NodeLink::kNone;
  return keyframes_[a].segment == keyframes_[b].segment ? NodeLink::kVo : NodeLink::kBridge;
}

SessionFusion::GraphInput SessionFusion::BuildGraphInput(int first, int last,
                                                         bool judged_only) const {
  GraphInput in;
  in.first = first;
  auto add_node = [&](int k) {
    const KeyframeRecord& r = keyframes_[k];
    const bool linked = !in.keyframe_of_node.empty() && in.keyframe_of_node.back() == k - 1;
    PoseGraphNode& node = in.nodes.emplace_back();
    node.vo_from_cam = r.input.vo_from_cam;
    node.timestamp_s = r.input.timestamp_s;
    node.link_to_previous = linked ? LinkBetween(k - 1, k) : NodeLink::kNone;
    if (r.input.attitude) node.attitude.emplace(*r.input.attitude);
    if (r.input.gnss) node.gnss.emplace(*r.input.gnss);
    if (r.input.height) node.height.emplace(*r.input.height);
    node.enu_from_cam = r.enu_from_cam;
    node.log_scale = r.log_scale;
    in.keyframe_of_node.push_back(k);
  };
  in.config = Config();
  const int b = first - 1;
  if (b >= 0 && keyframes_[b].has_covariance && LinkBetween(b, first) != NodeLink::kNone) {
    add_node(b);
    in.boundary = keyframes_[b].filtered_information;
    in.boundary_gradient = keyframes_[b].filtered_gradient;
  }
  for (int k = first; k < last; ++k) {
    if (!keyframes_[k].has_state) continue;
    const int node = static_cast<int>(in.nodes.size());
    add_node(k);
    for (int f : keyframes_[k].fixes) {
      const FixRecord& rec = fixes_[f];
      PoseGraphFix fix;
      fix.node = node;
      fix.position_in_enu = rec.fix.position_in_enu;
      fix.covariance = rec.fix.covariance;
      fix.enu_from_cam = rec.fix.enu_from_cam;
      fix.rotation_sigma_rad = rec.fix.rotation_sigma_rad;
      fix.enabled = !judged_only || rec.judgement == Judgement::kNew || rec.inlier;
      in.fixes.push_back(fix);
      in.fix_record.push_back(f);
    }
  }
  return in;
}

void SessionFusion::WriteBack(const GraphInput& input, const PoseGraph& graph,
                              const ChainMarginals& marginals, bool skip_boundary) {
  for (size_t i = 0; i < input.nodes.size(); ++i) {
    if (i == 0 && input.boundary && skip_boundary) continue;
    KeyframeRecord& r = keyframes_[input.keyframe_of_node[i]];
    r.enu_from_cam = graph.nodes()[i].enu_from_cam;
    if (options_.method == FusionMethod::kPoseGraph) {
      r.log_scale = graph.nodes()[i].log_scale;
      r.metric_scale = std::exp(r.log_scale);
    }
    r.filtered_information = marginals.filtered_information[i];
    r.filtered_gradient = marginals.filtered_gradient[i];
    r.covariance = marginals.covariance[i];
    r.has_covariance = true;
    r.live_stamp = static_cast<int>(keyframes_.size());
  }
}

void SessionFusion::AddConstraintTime(int segment, double t) {
  std::vector<double>& times = segments_[segment].constraint_times;
  times.insert(std::upper_bound(times.begin(), times.end(), t), t);
}

void SessionFusion::RebuildConstraintTimes() {
  for (SegmentRecord& s : segments_) s.constraint_times.clear();
  fixes_used_ = 0;
  for (const FixRecord& f : fixes_) {
    if (f.judgement == Judgement::kNew || !f.inlier) continue;
    ++fixes_used_;
    const KeyframeRecord& r = keyframes_[f.keyframe];
    segments_[r.segment].constraint_times.push_back(r.input.timestamp_s);
  }
  if (options_.use_gnss) {
    for (const KeyframeRecord& r : keyframes_) {
      if (r.input.gnss) segments_[r.segment].constraint_times.push_back(r.input.timestamp_s);
    }
  }
  for (SegmentRecord& s : segments_)
    std::sort(s.constraint_times.begin(), s.constraint_times.end());
}

void SessionFusion::GateNewFixes(GraphInput* input) {
  const double gate2 = options_.outlier_gate_sigma * options_.outlier_gate_sigma;
  for (size_t j = 0; j < input->fixes.size(); ++j) {
    FixRecord& rec = fixes_[input->fix_record[j]];
    if (rec.judgement != Judgement::kNew) continue;
    const KeyframeRecord& kf = keyframes_[rec.keyframe];
    bool inlier = true;
    if (kf.has_covariance) {
      const Eigen::Vector3d r = kf.enu_from_cam.translation - rec.fix.position_in_enu;
      const Eigen::Matrix3d s = kf.covariance.block<3, 3>(3, 3) + rec.fix.covariance;
      inlier = r.dot(s.ldlt().solve(r)) <= gate2;
    }
    rec.judgement = Judgement::kLocal;
    rec.inlier = inlier;
    input->fixes[j].enabled = inlier;
    if (inlier) {
      ++fixes_used_;
      last_fix_source_ = rec.fix.source;
      AddConstraintTime(kf.segment, kf.input.timestamp_s);
    }
  }
  // Consensus: fixes in the window that all disagree with the prediction by the same offset
  // mean the prediction drifted (e.g. after a long fix-free stretch), not that they are gross
  // outliers (those scatter); accept every such fix that agrees with another one.
  std::vector<size_t> rejected;
  for (size_t j = 0; j < input->fixes.size(); ++j) {
    const FixRecord& rec = fixes_[input->fix_record[j]];
    if (rec.judgement == Judgement::kLocal && !rec.inlier) rejected.push_back(j);
  }
  auto offset = [&](size_t j) {
    const FixRecord& rec = fixes_[input->fix_record[j]];
    return Eigen::Vector3d(rec.fix.position_in_enu -
                           keyframes_[rec.keyframe].enu_from_cam.translation);
  };
  std::vector<size_t> accept;
  for (size_t a : rejected) {
    for (size_t b : rejected) {
      if (a == b) continue;
      const Eigen::Vector3d d = offset(a) - offset(b);
      const Eigen::Matrix3d s = fixes_[input->fix_record[a]].fix.covariance +
                                fixes_[input->fix_record[b]].fix.covariance +
                                Eigen::Matrix3d::Identity();  // VO drift between them, ~1 m
      if (d.dot(s.ldlt().solve(d)) <= gate2) {
        accept.push_back(a);
        break;
      }
    }
  }
  for (size_t j : accept) {
    FixRecord& rec = fixes_[input->fix_record[j]];
    rec.inlier = true;
    input->fixes[j].enabled = true;
    ++fixes_used_;
    last_fix_source_ = rec.fix.source;
    AddConstraintTime(keyframes_[rec.keyframe].segment, keyframes_[rec.keyframe].input.timestamp_s);
  }
}

void SessionFusion::PropagateTo(int k) {
  KeyframeRecord& r = keyframes_[k];
  const KeyframeRecord& prev = keyframes_[k - 1];
  const double m_per_vo =
      options_.method == FusionMethod::kPoseGraph ? std::exp(prev.log_scale) : prev.metric_scale;
  r.enu_from_cam =
      Compose(prev.enu_from_cam, m_per_vo, prev.input.vo_from_cam, r.input.vo_from_cam);
  r.log_scale = prev.log_scale;
  r.metric_scale = m_per_vo;
  r.paper_interval = prev.paper_interval;
  r.has_state = true;
  r.live_stamp = static_cast<int>(keyframes_.size());
}

void SessionFusion::SolveWindow(int min_first) {
  const int n = static_cast<int>(keyframes_.size());
  // The window starts at an absolutely constrained keyframe: normally within a step or two of
  // n - W; after a fix-free stretch it reaches back (at most max_window_extension keyframes) to
  // the last fix before the stretch, so that the first fixes after it can bend the whole
  // stretch instead of fighting a drifted, fixed boundary.
  int first = std::max(0, n - options_.sliding_window_keyframes);
  const int limit = std::max(0, first - options_.max_window_extension);
  for (int k = first - 1; k >= limit; --k) {
    const KeyframeRecord& r = keyframes_[k];
    if (!r.has_state) break;
    bool constrained = options_.use_gnss && r.input.gnss.has_value();
    for (int f : r.fixes) {
      constrained = constrained || (fixes_[f].judgement != Judgement::kNew && fixes_[f].inlier);
    }
    if (constrained) {
      first = k;
      break;
    }
  }
  if (min_first >= 0) first = std::min(first, min_first);
  GraphInput input = BuildGraphInput(first, n, true);
  window_dirty_ = false;
  if (input.nodes.empty()) return;
  GateNewFixes(&input);
  PoseGraph graph(Config(), input.nodes, input.fixes, input.boundary, input.boundary_gradient);
  graph.Solve(options_.window_max_iterations);
  // The boundary node is a soft prior now, so its (slightly) corrected state is written too.
  WriteBack(input, graph, graph.Marginals(), false);
}


absl::StatusOr<FusedPose> SessionFusion::AddKeyframe(const KeyframeInput& keyframe) {
  if (options_.method == FusionMethod::kPoseGraph) {
    // A scheduled full solution due now that nobody solved yet (Optimize() late or never
    // called): solve it here, so the answer does not depend on when Optimize() ran.
    for (;;) {
      {
        std::lock_guard<std::mutex> lock(mu_);
        if (!scheduled_ || scheduled_->solved ||
            scheduled_->apply_at > static_cast<int>(keyframes_.size())) {
          break;
        }
      }
      SolveScheduled();
    }
  }
  std::lock_guard<std::mutex> lock(mu_);
  GEOLOC_RETURN_IF_ERROR(ValidateKeyframeInput(keyframe));
  if (!keyframes_.empty()) {
    const KeyframeInput& last = keyframes_.back().input;
    if (keyframe.seq <= last.seq) {
      return absl::InvalidArgumentError(
          absl::StrCat("keyframe seq ", keyframe.seq, " not after ", last.seq));
    }
    if (keyframe.timestamp_s < last.timestamp_s) {
      return absl::InvalidArgumentError(absl::StrCat("keyframe ", keyframe.seq, ": timestamp ",
                                                     keyframe.timestamp_s, " before ",
                                                     last.timestamp_s));
    }
  }
  const int k = static_cast<int>(keyframes_.size());
  int applied = -1;  // snapshot size of a full solution applied now
  if (options_.method == FusionMethod::kPoseGraph) {
    if (scheduled_ && scheduled_->solved && scheduled_->apply_at <= k) applied = ApplyScheduled();
    MaybeSchedule(k);
  }
  if (segments_.empty() || segments_.back().vo_segment != keyframe.vo_segment) {
    SegmentRecord s;
    s.vo_segment = keyframe.vo_segment;
    s.first = s.last = k;
    s.reason = "waiting for absolute fixes";
    segments_.push_back(std::move(s));
  }
  const int seg = static_cast<int>(segments_.size()) - 1;
  segments_[seg].last = k;
  KeyframeRecord record;
  record.input = keyframe;
  record.segment = seg;
  keyframes_.push_back(std::move(record));
  const bool gnss = options_.use_gnss && keyframe.gnss.has_value();
  if (gnss && options_.initialize_from_gnss) ++segments_[seg].absolute_count;
  if (gnss) {
    ++constraints_since_snapshot_;
    AddConstraintTime(seg, keyframe.timestamp_s);
    if (++gnss_since_full_ >= options_.gnss_full_optimization_interval) {
      gnss_since_full_ = 0;
      pending_full_ = true;
    }
  }

  SegmentRecord& segment = segments_[seg];
  if (!segment.initialized) {
    if (options_.method == FusionMethod::kPoseGraph) TryInitialize(seg);
    return MakePose(k, true);
  }
  if (segment.roll_unobserved && gnss && options_.initialize_from_gnss) {
    TryInitialize(seg);  // the roll may be observable now; re-aligns the whole segment
    if (!segment.roll_unobserved) return MakePose(k, true);
  }
  const bool continues = k > segment.first && keyframes_[k - 1].has_state;
  if (options_.method == FusionMethod::kPaperScale) {
    const int latest = static_cast<int>(segment.paper_intervals.size()) - 1;
    if (continues && keyframes_[k - 1].paper_interval == latest) {
      PropagateTo(k);
    } else {
      PaperSetUnoptimized(k, segment.paper_intervals[latest], latest);
    }
    GraphInput input = BuildGraphInput(k, k + 1, true);
    PoseGraph graph(Config(), input.nodes, input.fixes, input.boundary, input.boundary_gradient);
    WriteBack(input, graph, graph.Marginals(), true);
    return MakePose(k, true);
  }
  if (!continues) return MakePose(k, true);  // cannot happen: initialised segments have states
  PropagateTo(k);
  if (window_dirty_ || gnss || applied >= 0) {
    // After a full solution: re-solve everything after its snapshot on top of it.
    SolveWindow(applied);
  } else {
    GraphInput input = BuildGraphInput(k, k + 1, true);
    PoseGraph graph(Config(), input.nodes, input.fixes, input.boundary, input.boundary_gradient);
    if ((options_.use_attitude && keyframe.attitude) || (options_.use_height && keyframe.height)) {
      graph.Solve(options_.window_max_iterations);
    }
    WriteBack(input, graph, graph.Marginals(), true);
  }
  return MakePose(k, true);
}

absl::StatusOr<FusedPose> SessionFusion::RefreshPose(uint64_t seq) {
  std::lock_guard<std::mutex> lock(mu_);
  const int k = FindKeyframe(seq);
  if (k < 0) return absl::NotFoundError(absl::StrCat("no keyframe with seq ", seq));
  if (options_.method == FusionMethod::kPoseGraph && window_dirty_ &&
      segments_[keyframes_[k].segment].initialized) {
    SolveWindow();
  }
  return MakePose(k, true);
}

absl::Status SessionFusion::AddFix(const Fix& fix) {
  std::lock_guard<std::mutex> lock(mu_);
  GEOLOC_RETURN_IF_ERROR(ValidateFix(fix));
  const int k = FindKeyframe(fix.seq);
  if (k < 0) {
    return absl::InvalidArgumentError(absl::StrCat("fix for unknown keyframe seq ", fix.seq));
  }
  const int index = static_cast<int>(fixes_.size());
  FixRecord rec;
  rec.fix = fix;
  rec.keyframe = k;
  fixes_.push_back(rec);
  keyframes_[k].fixes.push_back(index);
  pending_full_ = true;
  ++constraints_since_snapshot_;
  const int seg = keyframes_[k].segment;
  ++segments_[seg].absolute_count;
  if (options_.method == FusionMethod::kPaperScale) {
    // The paper uses every fix (no outlier handling).
    fixes_[index].judgement = Judgement::kLocal;
    ++fixes_used_;
    last_fix_source_ = fix.source;
    AddConstraintTime(seg, keyframes_[k].input.timestamp_s);
    RecomputePaperSegment(seg);
    return absl::OkStatus();
  }
  if (segments_[seg].initialized) {
    const int n = static_cast<int>(keyframes_.size());
    if (k >= n - options_.sliding_window_keyframes) window_dirty_ = true;
    if (segments_[seg].roll_unobserved) TryInitialize(seg);
  } else {
    TryInitialize(seg);
  }
  return absl::OkStatus();
}

std::vector<FusedPose> SessionFusion::ChangedPoses(const std::vector<int>& keyframes,
                                                   const std::vector<FusedPose>& before) const {
  std::vector<FusedPose> changed;
  const double max_angle = options_.changed_pose_threshold_deg / kRadToDeg;
  for (size_t i = 0; i < before.size() && i < keyframes.size(); ++i) {
    FusedPose now = MakePose(keyframes[i]);
    const FusedPose& old = before[i];
    if (old.state != now.state ||
        (now.enu_from_cam.translation - old.enu_from_cam.translation).norm() >
            options_.changed_pose_threshold_m ||
        now.enu_from_cam.rotation.angularDistance(old.enu_from_cam.rotation) > max_angle) {
      changed.push_back(std::move(now));
    }
  }
  return changed;
}

bool SessionFusion::NeedsOptimize() const {
  std::lock_guard<std::mutex> lock(mu_);
  if (options_.method == FusionMethod::kPaperScale) return pending_full_;
  return (scheduled_ && !scheduled_->solved) || !unreported_.empty();
}

void SessionFusion::MaybeSchedule(int k) {
  if (scheduled_ || constraints_since_snapshot_ == 0) return;
  const int interval =
      std::max(options_.full_optimization_min_interval,
               static_cast<int>(options_.full_optimization_interval_fraction * k));
  if (k - last_snapshot_size_ < interval) return;
  const bool any_initialized = std::any_of(segments_.begin(), segments_.end(),
                                           [](const SegmentRecord& s) { return s.initialized; });
  if (!any_initialized) return;
  FullSolve solve;
  solve.snapshot_size = k;
  solve.apply_at = k + options_.full_optimization_lag_keyframes;
  const int first =
      options_.full_max_keyframes > 0 ? std::max(0, k - options_.full_max_keyframes) : 0;
  solve.input = BuildGraphInput(first, k, /*judged_only=*/false);
  if (solve.input.nodes.empty()) return;
  constraints_since_snapshot_ = 0;
  last_snapshot_size_ = k;
  pending_full_ = false;
  solve.id = ++next_solve_id_;
  scheduled_ = std::move(solve);
}

void SessionFusion::SolveFull(FullSolve* solve, bool feeds_live) const {
  GraphInput& input = solve->input;
  // Robust solve, gate, then rebuild at the solution (edge sigmas follow the solved scales, so
  // the result does not depend on the starting point) and re-solve without the rejected fixes.
  // The first pass uses the prior scale-walk rate, the second the rate measured on the first
  // (FusionOptions::learn_scale_walk): every full solution is a function of its data alone.
  PoseGraphConfig config = input.config;
  if (options_.method == FusionMethod::kPoseGraph && options_.vo_edge_model == VoEdgeModel::kSim3) {
    config.scale_walk_sigma_per_sqrt_100m = options_.scale_walk_sigma_per_sqrt_100m;
  }
  PoseGraph first_pass(config, input.nodes, input.fixes, input.boundary, input.boundary_gradient);
  first_pass.Solve(options_.full_max_iterations);
  const std::vector<double> residuals = first_pass.FixResiduals();
  for (size_t j = 0; j < residuals.size(); ++j) {
    input.fixes[j].enabled = residuals[j] <= options_.outlier_gate_sigma;
  }
  solve->learned_scale_walk = LearnScaleWalk(input, first_pass.nodes(), first_pass.Marginals());
  if (solve->learned_scale_walk > 0) {
    config.scale_walk_sigma_per_sqrt_100m =
        (feeds_live ? options_.scale_walk_live_inflation : 1.0) * solve->learned_scale_walk;
  }
  std::vector<PoseGraphNode> solved = first_pass.nodes();
  if (input.boundary) solved[0] = input.nodes[0];  // the boundary prior is anchored there
  PoseGraph graph(config, std::move(solved), input.fixes, input.boundary,
                  input.boundary_gradient);
  graph.Solve(options_.full_max_iterations);
  solve->marginals = graph.Marginals();
  solve->nodes = graph.nodes();
  solve->fix_enabled.clear();
  for (const PoseGraphFix& f : graph.fixes()) solve->fix_enabled.push_back(f.enabled);
  solve->solved = true;
}

void SessionFusion::WriteSmoothed(const FullSolve& solve) {
  // Constraint times as this solution judged its fixes (the live judgements may differ).
  std::vector<std::vector<double>> times(segments_.size());
  for (size_t j = 0; j < solve.input.fix_record.size(); ++j) {
    if (!solve.fix_enabled[j]) continue;
    const KeyframeRecord& r = keyframes_[fixes_[solve.input.fix_record[j]].keyframe];
    times[r.segment].push_back(r.input.timestamp_s);
  }
  for (int k : solve.input.keyframe_of_node) {
    const KeyframeRecord& r = keyframes_[k];
    if (options_.use_gnss && r.input.gnss) times[r.segment].push_back(r.input.timestamp_s);
  }
  for (size_t seg = 0; seg < segments_.size(); ++seg) {
    SegmentRecord& segment = segments_[seg];
    if (times[seg].empty() || segment.smoothed_times_stamp > solve.snapshot_size) continue;
    std::sort(times[seg].begin(), times[seg].end());
    segment.smoothed_constraint_times = std::move(times[seg]);
    segment.smoothed_times_stamp = solve.snapshot_size;
  }
  for (size_t i = 0; i < solve.nodes.size(); ++i) {
    const int k = solve.input.keyframe_of_node[i];
    KeyframeRecord& r = keyframes_[k];
    if (r.smoothed_stamp > solve.snapshot_size) continue;  // a newer solution is in
    if (!r.unreported) {
      unreported_.emplace_back(k, MakePose(k));
      r.unreported = true;
    }
    r.smoothed_stamp = solve.snapshot_size;
    r.smoothed_enu_from_cam = solve.nodes[i].enu_from_cam;
    r.smoothed_metric_scale = options_.method == FusionMethod::kPoseGraph
                                  ? std::exp(solve.nodes[i].log_scale)
                                  : r.metric_scale;
    r.smoothed_covariance = solve.marginals.covariance[i];
  }
}

std::vector<FusedPose> SessionFusion::TakeUnreported() {
  std::vector<int> keyframes;
  std::vector<FusedPose> before;
  std::sort(unreported_.begin(), unreported_.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  for (auto& [k, pose] : unreported_) {
    keyframes_[k].unreported = false;
    keyframes.push_back(k);
    before.push_back(std::move(pose));
  }
  unreported_.clear();
  return ChangedPoses(keyframes, before);
}

void SessionFusion::SolveScheduled() {
  std::lock_guard<std::mutex> optimize_lock(optimize_mu_);
  const auto start = std::chrono::steady_clock::now();
  FullSolve work;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!scheduled_ || scheduled_->solved) return;
    work.input = scheduled_->input;
    work.snapshot_size = scheduled_->snapshot_size;
    work.id = scheduled_->id;
  }
  SolveFull(&work, /*feeds_live=*/true);
  std::lock_guard<std::mutex> lock(mu_);
  if (!scheduled_ || scheduled_->id != work.id) return;  // dropped meanwhile
  scheduled_->nodes = std::move(work.nodes);
  scheduled_->marginals = std::move(work.marginals);
  scheduled_->fix_enabled = std::move(work.fix_enabled);
  scheduled_->learned_scale_walk = work.learned_scale_walk;
  scheduled_->solved = true;
  WriteSmoothed(*scheduled_);
  ++full_optimizations_;
  last_full_ms_ =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

int SessionFusion::ApplyScheduled() {
  const FullSolve& s = *scheduled_;
  const int stamp = s.snapshot_size;
  for (size_t i = 0; i < s.nodes.size(); ++i) {
    KeyframeRecord& r = keyframes_[s.input.keyframe_of_node[i]];
    r.enu_from_cam = s.nodes[i].enu_from_cam;
    r.log_scale = s.nodes[i].log_scale;
    r.metric_scale = std::exp(r.log_scale);
    r.filtered_information = s.marginals.filtered_information[i];
    r.filtered_gradient = s.marginals.filtered_gradient[i];
    r.covariance = s.marginals.covariance[i];
    r.has_covariance = true;
    r.live_stamp = stamp;
  }
  for (size_t j = 0; j < s.input.fix_record.size(); ++j) {
    FixRecord& rec = fixes_[s.input.fix_record[j]];
    rec.judgement = Judgement::kGlobal;
    rec.inlier = s.fix_enabled[j];
    if (rec.inlier) last_fix_source_ = rec.fix.source;
  }
  RebuildConstraintTimes();
  // The drift rate this solution measured: the live graphs use it from now on.
  if (s.learned_scale_walk > 0) {
    scale_walk_sigma_ = options_.scale_walk_live_inflation * s.learned_scale_walk;
  }
  // Keyframes after the snapshot: propagate from the solution (the caller re-solves them).
  for (int k = stamp; k < static_cast<int>(keyframes_.size()); ++k) {
    if (keyframes_[k].has_state && LinkBetween(k - 1, k) == NodeLink::kVo) PropagateTo(k);
  }
  scheduled_.reset();
  return stamp;
}

std::vector<FusedPose> SessionFusion::Optimize() {
  std::lock_guard<std::mutex> optimize_lock(optimize_mu_);
  const auto start = std::chrono::steady_clock::now();
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (options_.method == FusionMethod::kPaperScale) {
      if (!pending_full_) return {};
      return OptimizePaper();
    }
  }
  bool solved = false;
  // 1. The scheduled snapshot (its solution feeds the live state at its apply point).
  std::optional<FullSolve> work;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (scheduled_ && !scheduled_->solved) {
      work.emplace();
      work->input = scheduled_->input;
      work->snapshot_size = scheduled_->snapshot_size;
      work->id = scheduled_->id;
    }
  }
  if (work) SolveFull(&*work, /*feeds_live=*/true);
  if (work && [&] {
        std::lock_guard<std::mutex> lock(mu_);
        return scheduled_ && scheduled_->id == work->id;
      }()) {
    std::lock_guard<std::mutex> lock(mu_);
    scheduled_->nodes = std::move(work->nodes);
    scheduled_->marginals = std::move(work->marginals);
    scheduled_->fix_enabled = std::move(work->fix_enabled);
    scheduled_->learned_scale_walk = work->learned_scale_walk;
    scheduled_->solved = true;
    WriteSmoothed(*scheduled_);
    ++full_optimizations_;
    solved = true;
  }
  // 2. Everything known now, when constraints arrived after the newest snapshot: reported
  // (smoothed) poses only, never the live state, whose inputs must not depend on timing.
  work.reset();
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (pending_full_) {
      pending_full_ = false;
      work.emplace();
      work->snapshot_size = static_cast<int>(keyframes_.size());
      const int first = options_.full_max_keyframes > 0
                            ? std::max(0, work->snapshot_size - options_.full_max_keyframes)
                            : 0;
      work->input = BuildGraphInput(first, work->snapshot_size, /*judged_only=*/false);
      if (work->input.nodes.empty()) work.reset();
    }
  }
  if (work) {
    SolveFull(&*work, /*feeds_live=*/false);
    std::lock_guard<std::mutex> lock(mu_);
    WriteSmoothed(*work);
    ++full_optimizations_;
    solved = true;
  }
  std::lock_guard<std::mutex> lock(mu_);
  if (solved) {
    last_full_ms_ =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  }
  return TakeUnreported();
}

}  // namespace geoloc
