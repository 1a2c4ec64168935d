// The per-session fusion engine: turns VO keyframes (unknown scale, drift, resets) plus sparse
// absolute fixes (any order, late) and optional GNSS / IMU attitude into a global ENU pose per
// keyframe with covariance and an honest status. Method per FusionOptions: our robust pose
// graph (default) or seed 000's scale mechanism + SE(3) graph, for comparison.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "engine/fusion/chain_covariance.h"
#include "engine/fusion/fusion_options.h"
#include "engine/fusion/fusion_types.h"
#include "engine/fusion/paper_alignment.h"
#include "engine/fusion/pose_graph.h"

namespace geoloc {

struct FusionStats {
  size_t keyframes = 0;
  size_t fixes = 0;
  size_t fixes_used = 0;      // judged inliers
  size_t fixes_rejected = 0;  // judged outliers (gate / RANSAC)
  size_t segments = 0;
  size_t segments_initialized = 0;
  size_t full_optimizations = 0;
  double last_full_optimization_ms = 0;
  // Log-scale random-walk sigma the live state uses now (learnt, FusionOptions).
  double scale_walk_sigma_per_sqrt_100m = 0;
};

// Thread-safe: all methods may be called concurrently; Optimize() solves outside the lock, so
// it can run on a background thread while AddKeyframe/AddFix continue (one Optimize at a time;
// the kPaperScale method, kept for comparison, optimizes under the lock).
// Live vs smoothed: AddKeyframe / RefreshPose answer from the live (causal) state, which takes
// in a full optimization only at a point fixed by keyframe count (FusionOptions
// full_optimization_*), so for keyframes and fixes added in the same order the live answers are
// the same numbers whether Optimize() runs promptly on another thread, late, or never (then
// AddKeyframe solves the due snapshot itself). PoseOf / AllPoses / Optimize's result report the
// newest estimate of each keyframe (smoothed when a full solution is newer than its live state).
// Cost: AddKeyframe is bounded (window of sliding_window_keyframes, reaching back at most
// max_window_extension after a fix-free stretch); Optimize covers the newest full_max_keyframes.
class SessionFusion {
 public:
  // INVALID_ARGUMENT when the options do not validate.
  static absl::StatusOr<std::unique_ptr<SessionFusion>> Create(const FusionOptions& options);
  // `options` must be valid (see Create); invalid options are a programmer error.
  explicit SessionFusion(const FusionOptions& options);

  // Adds the next keyframe and returns its pose right away at bounded cost (propagation, or a
  // sliding-window solve when fixes / GNSS arrived nearby). INVALID_ARGUMENT for a
  // non-increasing seq, a decreasing timestamp or invalid values (the keyframe is not added).
  absl::StatusOr<FusedPose> AddKeyframe(const KeyframeInput& keyframe);

  // Adds an absolute fix for an already-added keyframe, in any order, late allowed. Cheap; the
  // next AddKeyframe (window) and Optimize() use it. INVALID_ARGUMENT for an unknown seq or a
  // bad covariance / orientation.
  absl::Status AddFix(const Fix& fix);

  // Solves the scheduled snapshot when one is waiting, then (when fixes or
  // gnss_full_optimization_interval GNSS priors arrived since the newest snapshot) everything
  // known now (else returns {} at once): robust solve, outlier gating, re-solve at the solution,
  // covariances. Returns the keyframes whose reported pose moved more than
  // changed_pose_threshold_* or whose state changed since they were last returned (for a
  // TrajectoryUpdate), including those a solve inside AddKeyframe corrected.
  std::vector<FusedPose> Optimize();
  // True when a scheduled snapshot waits for its solve or corrected poses wait to be returned.
  bool NeedsOptimize() const;

  // NOT_FOUND for an unknown seq.
  absl::StatusOr<FusedPose> PoseOf(uint64_t seq) const;
  // As PoseOf, after re-solving the sliding window when fixes arrived for its keyframes since
  // the last solve (bounded cost, as AddKeyframe), so a keyframe's answer includes its own fix.
  absl::StatusOr<FusedPose> RefreshPose(uint64_t seq);
  // The newest keyframe's current pose; nullopt before the first keyframe.
  std::optional<FusedPose> LatestPose() const;
  // All keyframes' current poses, in seq order (evaluation, resume).
  std::vector<FusedPose> AllPoses() const;
  size_t size() const;
  FusionStats stats() const;
  const FusionOptions& options() const { return options_; }

 private:
  enum class Judgement { kNew, kLocal, kGlobal };
  struct FixRecord {
    Fix fix;
    int keyframe = 0;
    Judgement judgement = Judgement::kNew;
    bool inlier = true;
  };
  struct KeyframeRecord {
    KeyframeInput input;
    int segment = 0;
    bool has_state = false;
    Rigid3d enu_from_cam;
    double log_scale = 0;     // log(m per VO unit), pose-graph method
    double metric_scale = 0;  // m per VO unit reported
    bool has_covariance = false;
    Matrix7d filtered_information = Matrix7d::Zero();
    Vector7d filtered_gradient = Vector7d::Zero();  // at enu_from_cam / log_scale
    Matrix7d covariance = Matrix7d::Zero();
    std::vector<int> fixes;
    int paper_interval = -1;
    // Knowledge stamps (keyframe count the estimate was computed with): the newer one is
    // reported; the live state alone feeds the live answers.
    int live_stamp = 0;
    int smoothed_stamp = -1;  // < 0: no full solution covers this keyframe
    Rigid3d smoothed_enu_from_cam;
    double smoothed_metric_scale = 0;
    Matrix7d smoothed_covariance = Matrix7d::Zero();
    bool unreported = false;  // in unreported_
  };
  struct SegmentRecord {
    uint32_t vo_segment = 0;
    int first = 0, last = 0;  // keyframe indices, inclusive
    bool initialized = false;
    // Initialised from collinear constraints without gravity: positions are answered, the
    // rotation about the track is not known yet; re-aligned as constraints arrive.
    bool roll_unobserved = false;
    std::string reason;                    // why not initialised
    size_t absolute_count = 0;             // fixes + usable GNSS observations on its keyframes
    size_t attempted_with = 0;             // absolute_count at the last failed attempt
    std::vector<double> constraint_times;  // sorted times of used absolute constraints
    // The same, as judged by the newest full solution (for poses reported from it).
    std::vector<double> smoothed_constraint_times;
    int smoothed_times_stamp = -1;
    std::vector<PaperInterval> paper_intervals;
  };
  // Inputs of one solve over keyframes [first, last), copied so it can run unlocked.
  struct GraphInput {
    int first = 0;
    std::vector<int> keyframe_of_node;
    std::vector<PoseGraphNode> nodes;
    std::vector<PoseGraphFix> fixes;
    std::vector<int> fix_record;  // FixRecord index per graph fix
    std::optional<Matrix7d> boundary;
    Vector7d boundary_gradient = Vector7d::Zero();
    PoseGraphConfig config;  // captured with the snapshot (the learnt rates of that moment)
  };
  // One full optimization: the snapshot (captured under the lock) and its solution.
  struct FullSolve {
    GraphInput input;
    int snapshot_size = 0;  // keyframes [0, snapshot_size) were known
    int apply_at = 0;       // AddKeyframe of this index applies it to the live state
    int id = 0;             // tells a solve whose snapshot was dropped (re-initialisation)
    bool solved = false;
    std::vector<PoseGraphNode> nodes;
    std::vector<bool> fix_enabled;
    ChainMarginals marginals;
    double learned_scale_walk = 0;  // > 0: learnt from this solution (applied with it)
  };

  int FindKeyframe(uint64_t seq) const;
  NodeLink LinkBetween(int a, int b) const;
  GraphInput BuildGraphInput(int first, int last, bool judged_only) const;
  void WriteBack(const GraphInput& input, const PoseGraph& graph, const ChainMarginals& marginals,
                 bool skip_boundary);
  void PropagateTo(int k);
  // `min_first` >= 0: the window starts no later than that keyframe.
  void SolveWindow(int min_first = -1);
  // Robust two-pass full solve of `solve->input` (no lock needed). `feeds_live`: a scheduled
  // snapshot, whose second pass uses the live (inflated) learnt rate.
  void SolveFull(FullSolve* solve, bool feeds_live) const;
  // Writes a solution into the smoothed (reported) states, recording moved poses as unreported.
  void WriteSmoothed(const FullSolve& solve);
  // Solves the scheduled snapshot unless already solved (takes optimize_mu_, then mu_ briefly).
  void SolveScheduled();
  // Applies the solved scheduled snapshot to the live state; returns its snapshot size.
  int ApplyScheduled();
  void MaybeSchedule(int k);
  std::vector<FusedPose> TakeUnreported();
  void GateNewFixes(GraphInput* input);
  void TryInitialize(int segment);
  void InitializeSegment(int segment, const Sim3d& enu_from_vo);
  void RecomputePaperSegment(int segment);
  void PaperSetUnoptimized(int k, const PaperInterval& interval, int interval_index);
  void RebuildConstraintTimes();
  void AddConstraintTime(int segment, double t);
  std::vector<FusedPose> OptimizePaper();
  // `live`: the live state only (the causal answer); else the newest estimate.
  FusedPose MakePose(int k, bool live = false) const;
  // Poses of `keyframes` (index-aligned with `before`) that moved or changed state.
  std::vector<FusedPose> ChangedPoses(const std::vector<int>& keyframes,
                                      const std::vector<FusedPose>& before) const;
  PoseGraphConfig Config() const;
  // The log-scale random-walk rate measured on a solved trajectory (0: not measurable).
  double LearnScaleWalk(const GraphInput& input, const std::vector<PoseGraphNode>& nodes,
                        const ChainMarginals& marginals) const;

  const FusionOptions options_;
  mutable std::mutex mu_;
  std::mutex optimize_mu_;
  std::vector<KeyframeRecord> keyframes_;
  std::vector<FixRecord> fixes_;
  std::vector<SegmentRecord> segments_;
  bool window_dirty_ = false;
  bool pending_full_ = false;  // constraints since the newest snapshot (scheduled or not)
  std::optional<FullSolve> scheduled_;
  int constraints_since_snapshot_ = 0;
  int last_snapshot_size_ = 0;
  int next_solve_id_ = 0;
  std::vector<std::pair<int, FusedPose>> unreported_;  // keyframe, pose when last returned
  int gnss_since_full_ = 0;
  size_t fixes_used_ = 0;
  FixSource last_fix_source_ = FixSource::kNone;
  size_t full_optimizations_ = 0;
  double last_full_ms_ = 0;
  double scale_walk_sigma_ = 0;  // the live state's (learnt) log-scale walk, per sqrt(100 m)
};

}  // namespace geoloc
