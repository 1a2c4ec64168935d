// Marker accuracy in seed 002's Table 4 layout: per-axis (X east, Y north, Z up) absolute
// error average, std, RMSE, the horizontal RMSE xy, and the error of each marker's distance
// to the origin marker (the lowest-id true marker that was estimated).
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "common/geo/geodetic.h"
#include "tests/eval/eval_inputs.h"
#include "tests/eval/json_io.h"
#include "tests/eval/stats.h"

namespace geoloc::eval {

struct MarkerErrorRow {
  int marker_id = 0;
  Eigen::Vector3d error_enu = Eigen::Vector3d::Zero();  // estimate - truth, metres
  std::optional<double> distance_error_m;  // | |est - est_origin| - |true - true_origin| |
};

struct MarkerMetrics {
  std::vector<MarkerErrorRow> rows;
  size_t truth_markers = 0, unmatched_estimates = 0;
  std::optional<int> origin_marker_id;
  // Table 4 cells: |error| statistics per axis and of the distance error.
  ErrorStats x_abs_m, y_abs_m, z_abs_m, distance_abs_m;
  double rmse_xy_m = 0;  // sqrt(mean(dx^2 + dy^2))
};

MarkerMetrics EvaluateMarkers(const std::vector<TruthMarker>& truth,
                              const std::vector<EstimatedMarker>& estimates,
                              const LocalFrame& frame);

Json MarkerMetricsToJson(const MarkerMetrics& m);

}  // namespace geoloc::eval
