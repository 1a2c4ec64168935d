// The evaluator's inputs: a simulator flight directory (ground truth) and a geoloc-client
// results directory, loaded into plain structs. Only groundtruth.csv is required; every other
// file is optional and, when absent or unreadable, leaves a note saying which metric it skips.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"
#include "tests/eval/json_io.h"

namespace geoloc::eval {

struct TruthPose {
  int64_t seq = 0;
  double t = 0;            // seconds, flight clock
  GeodeticPoint position;  // camera centre, WGS84 ellipsoidal height
  Eigen::Quaterniond enu_from_cam = Eigen::Quaterniond::Identity();  // world-origin ENU
  std::optional<double> agl_m;
};

struct TruthObject {
  std::string track_id;
  std::string class_name;
  GeodeticPoint position;
  bool moving = false;
};

struct TruthTrackSample {  // one row of objects_truth_tracks.csv
  double t = 0;
  std::string track_id;
  GeodeticPoint position;
};

struct TruthMarker {
  int marker_id = 0;
  std::string dictionary;
  double size_m = 0;
  GeodeticPoint position;
};

struct VoSample {  // one vo.csv pose: VO-frame camera centre, arbitrary scale
  double t = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  int segment = 0;  // tracking resets start a new segment
};

enum class PoseStatus { kLocalized, kPredicted, kNotInitialized, kOther };
PoseStatus ParsePoseStatus(const std::string& name);
const char* PoseStatusName(PoseStatus status);

struct EstimatedPose {  // one row of poses.csv / poses_live.csv
  int64_t seq = 0;
  std::optional<double> timestamp_s;
  PoseStatus status = PoseStatus::kOther;
  std::string status_name;
  std::optional<GeodeticPoint> position;  // absent when NOT_INITIALIZED
  std::optional<Eigen::Quaterniond> enu_from_cam;
  std::optional<double> metric_scale;  // metres per VO unit
  std::optional<double> latency_ms;
  std::optional<double> heading_sigma_deg;
  std::optional<Eigen::Matrix3d> covariance_enu;  // m^2
  std::string fix_source;
};

struct EstimatedObject {
  std::string track_id;
  std::string class_name;
  GeodeticPoint position;
  std::optional<double> sigma_m;
  std::optional<int> observation_count;
};

struct ObjectObservation {  // one per-frame object estimate (object_observations.csv)
  int64_t seq = 0;
  std::string track_id;
  GeodeticPoint position;
};

struct EstimatedMarker {
  int marker_id = 0;
  GeodeticPoint position;
};

struct PlaceRecognitionRow {
  int64_t seq = 0;
  std::string reference;
  double score = 0;
  bool correct = false;
};

struct OrthoTile {
  std::string path;
};

struct EvalInputs {
  std::string truth_dir, results_dir, world_dir;
  GeodeticPoint origin;       // ENU origin for all errors
  std::string origin_source;  // "world.json" or a fallback explanation

  std::vector<TruthPose> truth_poses;  // sorted by seq
  std::optional<std::vector<TruthObject>> truth_objects;
  std::optional<std::vector<TruthTrackSample>> truth_tracks;
  std::optional<std::vector<TruthMarker>> truth_markers;
  std::optional<std::vector<VoSample>> vo;
  std::optional<std::vector<double>> gnss_times;  // the flight's gnss.csv fix times (column t)
  std::vector<std::string> ortho_paths;  // GeoTIFFs for the plot background

  std::optional<std::vector<EstimatedPose>> fused_poses;  // poses.csv
  std::optional<std::vector<EstimatedPose>> live_poses;   // poses_live.csv
  std::optional<std::vector<EstimatedObject>> objects;
  std::optional<std::vector<ObjectObservation>> observations;
  std::optional<std::vector<EstimatedMarker>> markers;
  std::optional<std::vector<PlaceRecognitionRow>> place_recognition;
  std::optional<Json> summary;

  std::vector<std::string> notes;  // one line per optional input skipped or problem found
};

// Loads everything. `world_dir_override` replaces flight.json's "world" when non-empty.
// NOT_FOUND when groundtruth.csv or the results directory is missing; INVALID_ARGUMENT when
// groundtruth.csv is malformed. Optional files that fail to parse become notes.
absl::StatusOr<EvalInputs> LoadEvalInputs(const std::string& truth_dir,
                                          const std::string& results_dir,
                                          const std::string& world_dir_override);

// Individual loaders (exposed for tests). Each returns NOT_FOUND when the file is absent.
absl::StatusOr<std::vector<TruthPose>> LoadGroundTruth(const std::string& path);
absl::StatusOr<std::vector<EstimatedPose>> LoadPoses(const std::string& path);
absl::StatusOr<std::vector<VoSample>> LoadVo(const std::string& path);
absl::StatusOr<std::vector<PlaceRecognitionRow>> LoadPlaceRecognition(const std::string& path);
// The `t` column of a flight's gnss.csv, sorted.
absl::StatusOr<std::vector<double>> LoadGnssTimes(const std::string& path);

// GNSS denial stretches as ranges of distance flown (m): gaps between consecutive fixes longer
// than 5x the median fix interval (and at least 5 s), from the last fix before to the first
// after (or the end of the flight), the distance taken along the true path. Empty without
// fixes or truth.
std::vector<std::pair<double, double>> GnssDenialStretches(const std::vector<TruthPose>& truth,
                                                           const std::vector<double>& gnss_times);

}  // namespace geoloc::eval
