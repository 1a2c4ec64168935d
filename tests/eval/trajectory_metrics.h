// Keyframe pose metrics against ground truth: fraction localized (per status), horizontal and
// vertical position error, camera heading error and metric-scale error, on the ENU frame of
// the world origin. Used for both the fused trajectory (poses.csv) and live poses.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/geo/geodetic.h"
#include "tests/eval/eval_inputs.h"
#include "tests/eval/json_io.h"
#include "tests/eval/stats.h"

namespace geoloc::eval {

struct PoseErrorRecord {
  int64_t seq = 0;
  PoseStatus status = PoseStatus::kOther;
  double distance_flown_m = 0;  // along the true path up to this keyframe
  Eigen::Vector3d true_enu = Eigen::Vector3d::Zero();
  Eigen::Vector3d estimated_enu = Eigen::Vector3d::Zero();
  double horizontal_m = 0;
  double vertical_m = 0;                    // signed: estimate up - true up
  std::optional<double> heading_error_deg;  // signed, wrapped to (-180, 180]
  std::optional<double> scale_error_pct;    // 100 * (estimated / true - 1)
};

struct ErrorGroup {  // errors of one status subset
  ErrorStats horizontal_m, vertical_abs_m, vertical_signed_m, heading_abs_deg, scale_abs_pct,
      scale_signed_pct;
};

struct TrajectoryMetrics {
  std::string label;    // "fused" or "live"
  size_t num_rows = 0;  // keyframe rows in the results file
  size_t num_truth_frames = 0;
  size_t num_without_truth = 0;                 // rows whose seq is not in groundtruth.csv
  std::map<std::string, size_t> status_counts;  // by status name, every row counted
  double fraction_localized = 0;                // LOCALIZED / rows
  double fraction_with_position = 0;            // rows with a position (LOCALIZED + PREDICTED ...)
  ErrorGroup all, localized, predicted;         // NOT_INITIALIZED rows carry no error
  size_t heading_image_up_count = 0;            // near-nadir keyframes scored on image-up axis
  std::vector<PoseErrorRecord> records;         // one per row with a position and truth
  std::vector<std::string> notes;
};

// The metres-per-VO-unit the flight really had, from vo.csv vs ground truth: least squares
// s = sum(|d_gt||d_vo|) / sum(|d_vo|^2) over consecutive-frame displacements of one VO
// segment, globally and in a window of +-window_frames around each frame.
struct TrueScaleModel {
  double global_scale = 0;
  size_t pairs_used = 0;
  std::map<int64_t, double> local_scale_by_seq;
};
// std::nullopt (with `note` set) when vo.csv matches too few ground-truth frames.
std::optional<TrueScaleModel> ComputeTrueScale(const std::vector<TruthPose>& truth,
                                               const std::vector<VoSample>& vo,
                                               const LocalFrame& frame, int window_frames,
                                               std::string* note);

// Scores `estimates` against `truth` (sorted by seq). `true_scale` may be null.
TrajectoryMetrics EvaluateTrajectory(const std::string& label, const std::vector<TruthPose>& truth,
                                     const std::vector<EstimatedPose>& estimates,
                                     const LocalFrame& frame, const TrueScaleModel* true_scale);

// Client latency statistics (latency_ms column), count 0 when the column is empty.
ErrorStats LatencyStats(const std::vector<EstimatedPose>& poses);

// Cumulative 3D path length of the truth trajectory at each seq.
std::map<int64_t, double> DistanceFlownBySeq(const std::vector<TruthPose>& truth,
                                             const LocalFrame& frame);

Json TrajectoryMetricsToJson(const TrajectoryMetrics& m);

}  // namespace geoloc::eval
