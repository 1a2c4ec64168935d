// geoloc-eval's top level: load a flight's ground truth and a client's results, compute every
// metric that has data, and write metrics.json, report.md, trajectory.png,
// error_over_distance.png and eval.geojson into the output directory.
#pragma once

#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "tests/eval/eval_inputs.h"
#include "tests/eval/marker_metrics.h"
#include "tests/eval/object_metrics.h"
#include "tests/eval/place_recognition_metrics.h"
#include "tests/eval/trajectory_metrics.h"

namespace geoloc::eval {

struct EvalOptions {
  std::string truth_dir;    // simulator flight directory (groundtruth.csv, ...)
  std::string results_dir;  // geoloc-client results directory (poses.csv, ...)
  std::string out_dir;      // default: results_dir/eval
  std::string world_dir;    // default: flight.json "world"
  bool write_plots = true;
  int map_max_side_px = 1400;

  // INVALID_ARGUMENT when truth_dir or results_dir is empty.
  absl::Status Validate() const;
};

struct EvalResult {
  EvalInputs inputs;
  std::optional<TrajectoryMetrics> fused, live;
  std::optional<TrueScaleModel> true_scale;
  std::string true_scale_note;  // why true_scale is absent
  std::optional<ObjectMetrics> objects;
  std::optional<MarkerMetrics> markers;
  std::optional<PlaceRecognitionMetrics> place_recognition;
  ErrorStats latency_ms;
  std::string latency_source;  // file the latencies came from
  std::string out_dir;
  std::vector<std::string> written;  // output file paths
};

// Computes all metrics (no files written).
absl::StatusOr<EvalResult> ComputeEvaluation(const EvalOptions& options);

// ComputeEvaluation, then writes the five outputs. INTERNAL when a file cannot be written.
absl::StatusOr<EvalResult> RunEvaluation(const EvalOptions& options);

}  // namespace geoloc::eval
