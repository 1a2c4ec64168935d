// Evaluation pipeline: inputs -> metrics -> files.
#include "tests/eval/evaluator.h"

#include <filesystem>
#include <fstream>
#include <unordered_map>

#include "absl/strings/str_format.h"
#include "common/util/status_macros.h"
#include "tests/eval/geojson_writer.h"
#include "tests/eval/plots.h"
#include "tests/eval/report.h"

namespace geoloc::eval {
namespace fs = std::filesystem;

absl::Status EvalOptions::Validate() const {
  if (truth_dir.empty()) return absl::InvalidArgumentError("--truth is required");
  if (results_dir.empty()) return absl::InvalidArgumentError("--results is required");
  if (map_max_side_px < 200) return absl::InvalidArgumentError("map_max_side_px must be >= 200");
  return absl::OkStatus();
}

absl::StatusOr<EvalResult> ComputeEvaluation(const EvalOptions& options) {
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  EvalResult r;
  GEOLOC_ASSIGN_OR_RETURN(
      r.inputs, LoadEvalInputs(options.truth_dir, options.results_dir, options.world_dir));
  r.out_dir =
      options.out_dir.empty() ? (fs::path(options.results_dir) / "eval").string() : options.out_dir;
  const EvalInputs& in = r.inputs;
  const LocalFrame frame(in.origin);

  if (in.vo) {
    r.true_scale = ComputeTrueScale(in.truth_poses, *in.vo, frame, 10, &r.true_scale_note);
  } else {
    r.true_scale_note = "no vo.csv in the flight directory";
  }
  const TrueScaleModel* scale = r.true_scale ? &*r.true_scale : nullptr;
  if (in.fused_poses)
    r.fused = EvaluateTrajectory("fused", in.truth_poses, *in.fused_poses, frame, scale);
  if (in.live_poses)
    r.live = EvaluateTrajectory("live", in.truth_poses, *in.live_poses, frame, scale);

  if (in.objects || in.observations) {
    r.objects = EvaluateObjects(
        in.truth_objects ? &*in.truth_objects : nullptr,
        in.truth_tracks ? &*in.truth_tracks : nullptr, in.objects ? &*in.objects : nullptr,
        in.observations ? &*in.observations : nullptr, in.truth_poses, frame);
  }
  if (in.markers && in.truth_markers)
    r.markers = EvaluateMarkers(*in.truth_markers, *in.markers, frame);
  if (in.place_recognition) r.place_recognition = EvaluatePlaceRecognition(*in.place_recognition);

  // Latency: live poses are what the client measured on arrival; fall back to poses.csv.
  if (in.live_poses) {
    r.latency_ms = LatencyStats(*in.live_poses);
    r.latency_source = "poses_live.csv";
  }
  if (r.latency_ms.count == 0 && in.fused_poses) {
    r.latency_ms = LatencyStats(*in.fused_poses);
    r.latency_source = "poses.csv";
  }
  return r;
}

namespace {

absl::Status WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return absl::InternalError("cannot write " + path);
  out << text;
  out.close();
  if (!out) return absl::InternalError("error writing " + path);
  return absl::OkStatus();
}

MapPlotData BuildMapData(const EvalResult& r, const LocalFrame& frame) {
  const EvalInputs& in = r.inputs;
  MapPlotData d;
  for (const TruthPose& p : in.truth_poses)
    d.truth_path_en.push_back(frame.ToEnu(p.position).head<2>());
  if (r.fused)
    d.estimates = r.fused->records;
  else if (r.live)
    d.estimates = r.live->records;
  if (in.truth_objects) {
    for (const TruthObject& o : *in.truth_objects)
      d.truth_objects_en.push_back(frame.ToEnu(o.position).head<2>());
  }
  if (r.objects) {
    for (const ObjectErrorRow& o : r.objects->rows) {
      std::optional<Eigen::Vector2d> truth;
      if (o.matched_by != "none") truth = o.true_enu.head<2>();
      d.objects_en.emplace_back(o.estimated_enu.head<2>(), truth);
    }
  }
  if (in.truth_markers) {
    for (const TruthMarker& m : *in.truth_markers)
      d.truth_markers_en.push_back(frame.ToEnu(m.position).head<2>());
  }
  if (in.markers) {
    for (const EstimatedMarker& m : *in.markers)
      d.estimated_markers_en.push_back(frame.ToEnu(m.position).head<2>());
  }
  d.title = r.fused ? absl::StrFormat("True vs estimated trajectory (%s)",
                                      fs::path(in.results_dir).filename().string())
                    : "True trajectory (no poses.csv)";
  return d;
}

}  // namespace

absl::StatusOr<EvalResult> RunEvaluation(const EvalOptions& options) {
  GEOLOC_ASSIGN_OR_RETURN(EvalResult r, ComputeEvaluation(options));
  std::error_code ec;
  fs::create_directories(r.out_dir, ec);
  if (!fs::is_directory(r.out_dir, ec)) return absl::InternalError("cannot create " + r.out_dir);
  const fs::path out(r.out_dir);
  const LocalFrame frame(r.inputs.origin);

  if (options.write_plots) {
    const MapPlot map = PlotTrajectoryMap(BuildMapData(r, frame), r.inputs.ortho_paths, frame,
                                          options.map_max_side_px);
    GEOLOC_RETURN_IF_ERROR(WritePng((out / "trajectory.png").string(), map.image));
    r.written.push_back((out / "trajectory.png").string());
    if (!r.inputs.ortho_paths.empty() && map.ortho_tiles == 0) {
      r.inputs.notes.push_back(
          "orthophoto tiles could not be drawn under the trajectory (no overlap or no CRS)");
    }
    std::vector<ErrorPlotSeries> series;
    if (r.fused) series.push_back({"fused", r.fused->records, true});
    if (r.live) series.push_back({"live", r.live->records, false});
    const ErrorPlot error_plot = PlotErrorOverDistance(
        series, 1200, 600,
        r.inputs.gnss_times ? GnssDenialStretches(r.inputs.truth_poses, *r.inputs.gnss_times)
                            : std::vector<std::pair<double, double>>{});
    GEOLOC_RETURN_IF_ERROR(WritePng((out / "error_over_distance.png").string(), error_plot.image));
    r.written.push_back((out / "error_over_distance.png").string());
  }
  const Json geojson =
      BuildEvalGeoJson(r.inputs, r.fused ? &*r.fused : nullptr, r.live ? &*r.live : nullptr,
                       r.objects ? &*r.objects : nullptr);
  GEOLOC_RETURN_IF_ERROR(WriteText((out / "eval.geojson").string(), DumpJson(geojson, 1)));
  r.written.push_back((out / "eval.geojson").string());
  r.written.push_back((out / "metrics.json").string());
  r.written.push_back((out / "report.md").string());
  GEOLOC_RETURN_IF_ERROR(
      WriteText((out / "metrics.json").string(), DumpJson(BuildMetricsJson(r), 2)));
  GEOLOC_RETURN_IF_ERROR(WriteText((out / "report.md").string(), BuildReportMarkdown(r)));
  return r;
}

}  // namespace geoloc::eval
