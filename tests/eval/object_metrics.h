// Object geolocation metrics: error of each estimated object against ground truth (mean +-
// std, p95 over objects), per-frame observation error, and seed 001's precision metric: the
// spread of each object's per-frame estimates about its own DBSCAN cluster centre.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/geo/geodetic.h"
#include "tests/eval/eval_inputs.h"
#include "tests/eval/json_io.h"
#include "tests/eval/stats.h"

namespace geoloc::eval {

struct ObjectErrorRow {
  std::string track_id, class_name;
  std::string matched_by;  // "track_id", "nearest" (same class within the gate) or "none"
  std::string truth_track_id;
  bool moving = false;  // moving truth: error against the nearest point of its track
  Eigen::Vector3d estimated_enu = Eigen::Vector3d::Zero();
  Eigen::Vector3d true_enu = Eigen::Vector3d::Zero();
  double horizontal_m = 0, vertical_m = 0;  // vertical signed (estimate - truth)
  std::optional<double> sigma_m;
  std::optional<int> observation_count;
};

struct ObjectSpreadRow {  // seed 001 Table 1, one track
  std::string track_id;
  size_t observations = 0, in_cluster = 0;
  Eigen::Vector2d centre_en = Eigen::Vector2d::Zero();
  ErrorStats distance_m;  // horizontal distances of clustered estimates to the centre
};

struct ObjectMetrics {
  std::vector<ObjectErrorRow> rows;  // one per estimated object
  size_t truth_objects = 0, truth_static = 0, matched_truth = 0, unmatched_estimates = 0;
  ErrorStats static_horizontal_m, static_vertical_abs_m, all_horizontal_m;
  ErrorStats observation_horizontal_m;  // per-frame estimates vs truth at that frame's time
  std::vector<ObjectSpreadRow> spread;
  ErrorStats spread_all_m;  // over all clustered estimates of all tracks
  std::vector<std::string> notes;
};

struct ObjectMetricsOptions {
  double nearest_gate_m = 10.0;  // fallback matching radius when track ids differ
  double dbscan_eps_m = 4.48;    // seed 001: the mean major-axis length of a car
  int dbscan_min_samples = 5;    // scikit-learn default; capped at the track's size
};

// Any of truth/estimates/observations/tracks may be null (the metric is then absent with a note).
ObjectMetrics EvaluateObjects(const std::vector<TruthObject>* truth,
                              const std::vector<TruthTrackSample>* tracks,
                              const std::vector<EstimatedObject>* estimates,
                              const std::vector<ObjectObservation>* observations,
                              const std::vector<TruthPose>& truth_poses, const LocalFrame& frame,
                              const ObjectMetricsOptions& options = {});

// DBSCAN labels (-1 noise, else 0..k-1) of 2D points, Euclidean, scikit-learn semantics.
std::vector<int> Dbscan(const std::vector<Eigen::Vector2d>& points, double eps, int min_samples);

Json ObjectMetricsToJson(const ObjectMetrics& m, bool have_truth, bool have_estimates,
                         bool have_observations);

}  // namespace geoloc::eval
