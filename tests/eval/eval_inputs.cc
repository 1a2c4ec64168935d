// Loaders for ground truth and client results (see eval_inputs.h for the file contracts).
#include "tests/eval/eval_inputs.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"

namespace geoloc::eval {
namespace fs = std::filesystem;

PoseStatus ParsePoseStatus(const std::string& name) {
  const std::string upper = absl::AsciiStrToUpper(name);
  if (upper == "LOCALIZED") return PoseStatus::kLocalized;
  if (upper == "PREDICTED") return PoseStatus::kPredicted;
  if (upper == "NOT_INITIALIZED") return PoseStatus::kNotInitialized;
  return PoseStatus::kOther;
}

const char* PoseStatusName(PoseStatus status) {
  switch (status) {
    case PoseStatus::kLocalized:
      return "LOCALIZED";
    case PoseStatus::kPredicted:
      return "PREDICTED";
    case PoseStatus::kNotInitialized:
      return "NOT_INITIALIZED";
    case PoseStatus::kOther:
      return "OTHER";
  }
  return "OTHER";
}

namespace {

// Short rows are padded: a writer may leave trailing optional cells out.
absl::StatusOr<CsvTable> ReadTable(const std::string& path) {
  CsvReadOptions options;
  options.pad_short_rows = true;
  return CsvTable::Read(path, options);
}

// The cell as a finite double; nullopt when empty, absent or not a number, so "no value" (the
// position of a NOT_INITIALIZED pose) is never read as zero.
std::optional<double> Number(const CsvTable& t, size_t row, const std::string& column) {
  absl::StatusOr<std::optional<double>> v = t.OptionalDouble(row, column);
  return v.ok() ? *v : std::nullopt;
}

// 1/true/yes/y -> true, 0/false/no/n -> false, else nullopt.
std::optional<bool> ParseBool(const std::string& cell) {
  const std::string v = absl::AsciiStrToLower(absl::StripAsciiWhitespace(cell));
  if (v == "1" || v == "true" || v == "yes" || v == "y") return true;
  if (v == "0" || v == "false" || v == "no" || v == "n") return false;
  return std::nullopt;
}

bool FileExists(const std::string& path) {
  std::error_code ec;
  return fs::is_regular_file(path, ec);
}

std::optional<GeodeticPoint> GeodeticAt(const CsvTable& t, size_t row) {
  auto lat = Number(t, row, "latitude_deg");
  auto lon = Number(t, row, "longitude_deg");
  if (!lat || !lon) return std::nullopt;
  GeodeticPoint p{*lat, *lon, Number(t, row, "height_m").value_or(0.0)};
  if (!ValidateGeodetic(p).ok()) return std::nullopt;
  return p;
}

std::optional<Eigen::Quaterniond> QuaternionAt(const CsvTable& t, size_t row) {
  auto w = Number(t, row, "qw"), x = Number(t, row, "qx"), y = Number(t, row, "qy"),
       z = Number(t, row, "qz");
  if (!w || !x || !y || !z) return std::nullopt;
  Eigen::Quaterniond q(*w, *x, *y, *z);
  if (q.norm() < 0.5 || q.norm() > 1.5) return std::nullopt;
  return q.normalized();
}

}  // namespace

absl::StatusOr<std::vector<TruthPose>> LoadGroundTruth(const std::string& path) {
  GEOLOC_ASSIGN_OR_RETURN(const CsvTable t, ReadTable(path));
  GEOLOC_RETURN_IF_ERROR(t.RequireColumns({"seq", "latitude_deg", "longitude_deg", "height_m"}));
  std::vector<TruthPose> poses;
  for (size_t r = 0; r < t.num_rows(); ++r) {
    TruthPose pose;
    GEOLOC_ASSIGN_OR_RETURN(pose.seq, t.Int64(r, "seq"));
    pose.t = Number(t, r, "t").value_or(static_cast<double>(pose.seq));
    auto position = GeodeticAt(t, r);
    if (!position) {
      return absl::InvalidArgumentError(t.Where(r) + "no valid position");
    }
    pose.position = *position;
    pose.enu_from_cam = QuaternionAt(t, r).value_or(Eigen::Quaterniond::Identity());
    pose.agl_m = Number(t, r, "agl_m");
    poses.push_back(pose);
  }
  std::stable_sort(poses.begin(), poses.end(),
                   [](const TruthPose& a, const TruthPose& b) { return a.seq < b.seq; });
  return poses;
}

absl::StatusOr<std::vector<EstimatedPose>> LoadPoses(const std::string& path) {
  GEOLOC_ASSIGN_OR_RETURN(const CsvTable t, ReadTable(path));
  GEOLOC_RETURN_IF_ERROR(t.RequireColumns({"seq", "status"}));
  std::vector<EstimatedPose> poses;
  for (size_t r = 0; r < t.num_rows(); ++r) {
    EstimatedPose pose;
    GEOLOC_ASSIGN_OR_RETURN(pose.seq, t.Int64(r, "seq"));
    pose.timestamp_s = Number(t, r, "timestamp_s");
    pose.status_name = t.Cell(r, "status");
    pose.status = ParsePoseStatus(pose.status_name);
    if (pose.status != PoseStatus::kNotInitialized) {
      pose.position = GeodeticAt(t, r);
      pose.enu_from_cam = QuaternionAt(t, r);
    }
    pose.metric_scale = Number(t, r, "metric_scale");
    if (pose.metric_scale && *pose.metric_scale <= 0) pose.metric_scale.reset();
    pose.latency_ms = Number(t, r, "latency_ms");
    pose.heading_sigma_deg = Number(t, r, "heading_sigma_deg");
    auto ee = Number(t, r, "cov_ee"), en = Number(t, r, "cov_en"), eu = Number(t, r, "cov_eu"),
         nn = Number(t, r, "cov_nn"), nu = Number(t, r, "cov_nu"), uu = Number(t, r, "cov_uu");
    if (ee && en && eu && nn && nu && uu) {
      Eigen::Matrix3d c;
      c << *ee, *en, *eu, *en, *nn, *nu, *eu, *nu, *uu;
      pose.covariance_enu = c;
    }
    pose.fix_source = t.Cell(r, "fix_source");
    poses.push_back(pose);
  }
  return poses;
}

absl::StatusOr<std::vector<double>> LoadGnssTimes(const std::string& path) {
  GEOLOC_ASSIGN_OR_RETURN(const CsvTable t, ReadTable(path));
  std::vector<double> times;
  for (size_t row = 0; row < t.num_rows(); ++row) {
    const std::optional<double> time = Number(t, row, "t");
    if (!time) return absl::InvalidArgumentError(absl::StrCat(path, ": row ", row + 1, " has no t"));
    times.push_back(*time);
  }
  std::sort(times.begin(), times.end());
  return times;
}

std::vector<std::pair<double, double>> GnssDenialStretches(const std::vector<TruthPose>& truth,
                                                           const std::vector<double>& gnss_times) {
  std::vector<std::pair<double, double>> stretches;
  if (truth.size() < 2 || gnss_times.size() < 2) return stretches;
  // Distance flown at each truth pose, then at any time by linear interpolation.
  const LocalFrame frame(truth.front().position);
  std::vector<double> t(truth.size()), d(truth.size(), 0.0);
  Eigen::Vector3d previous = frame.ToEnu(truth.front().position);
  for (size_t i = 0; i < truth.size(); ++i) {
    const Eigen::Vector3d here = frame.ToEnu(truth[i].position);
    t[i] = truth[i].t;
    if (i > 0) d[i] = d[i - 1] + (here - previous).norm();
    previous = here;
  }
  auto distance_at = [&](double time) {
    if (time <= t.front()) return d.front();
    if (time >= t.back()) return d.back();
    const size_t k = std::upper_bound(t.begin(), t.end(), time) - t.begin();
    const double f = t[k] > t[k - 1] ? (time - t[k - 1]) / (t[k] - t[k - 1]) : 0;
    return d[k - 1] + f * (d[k] - d[k - 1]);
  };
  std::vector<double> gaps;
  for (size_t i = 1; i < gnss_times.size(); ++i) gaps.push_back(gnss_times[i] - gnss_times[i - 1]);
  std::vector<double> sorted = gaps;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double min_gap_s = std::max(5.0, 5 * sorted[sorted.size() / 2]);
  for (size_t i = 0; i < gaps.size(); ++i) {
    if (gaps[i] > min_gap_s) {
      stretches.emplace_back(distance_at(gnss_times[i]), distance_at(gnss_times[i + 1]));
    }
  }
  if (t.back() - gnss_times.back() > min_gap_s) {  // denied to the end
    stretches.emplace_back(distance_at(gnss_times.back()), d.back());
  }
  return stretches;
}

absl::StatusOr<std::vector<VoSample>> LoadVo(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError("cannot open " + path);
  std::vector<std::string> names;  // from a header line, if any
  std::vector<VoSample> samples;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    absl::string_view text = absl::StripAsciiWhitespace(line);
    if (text.empty()) continue;
    bool comment = text.front() == '#';
    if (comment) text.remove_prefix(1);
    std::vector<std::string> tokens =
        absl::StrSplit(text, absl::ByAnyChar(", \t"), absl::SkipEmpty());
    if (tokens.empty()) continue;
    char* end = nullptr;
    std::strtod(tokens[0].c_str(), &end);
    const bool numeric = end == tokens[0].c_str() + tokens[0].size();
    if (comment || !numeric) {
      if (samples.empty() && !numeric) names = tokens;  // header like "t tx ty tz ..."
      continue;
    }
    std::vector<double> v;
    for (const auto& tok : tokens) v.push_back(std::strtod(tok.c_str(), nullptr));
    auto column = [&](std::initializer_list<const char*> candidates, int fallback) -> int {
      for (const char* c : candidates) {
        auto it = std::find(names.begin(), names.end(), c);
        if (it != names.end()) return static_cast<int>(it - names.begin());
      }
      return fallback;
    };
    const int it = column({"t", "timestamp", "timestamp_s", "time"}, 0);
    const int ix = column({"tx", "x"}, 1), iy = column({"ty", "y"}, 2), iz = column({"tz", "z"}, 3);
    const int is = column({"segment", "segment_id", "vo_segment"}, v.size() > 8 ? 8 : -1);
    const int max_index = std::max({it, ix, iy, iz});
    if (static_cast<int>(v.size()) <= max_index) {
      return absl::InvalidArgumentError(absl::StrFormat("%s:%d: too few values", path, line_no));
    }
    VoSample s;
    s.t = v[it];
    s.position = Eigen::Vector3d(v[ix], v[iy], v[iz]);
    s.segment = (is >= 0 && is < static_cast<int>(v.size())) ? static_cast<int>(v[is]) : 0;
    samples.push_back(s);
  }
  return samples;
}

absl::StatusOr<std::vector<PlaceRecognitionRow>> LoadPlaceRecognition(const std::string& path) {
  GEOLOC_ASSIGN_OR_RETURN(const CsvTable t, ReadTable(path));
  GEOLOC_RETURN_IF_ERROR(t.RequireColumns({"seq", "score", "correct"}));
  std::vector<PlaceRecognitionRow> rows;
  for (size_t r = 0; r < t.num_rows(); ++r) {
    PlaceRecognitionRow row;
    GEOLOC_ASSIGN_OR_RETURN(row.seq, t.Int64(r, "seq"));
    row.reference = t.Cell(r, "reference");
    auto score = Number(t, r, "score");
    auto correct = ParseBool(t.Cell(r, "correct"));
    if (!score || !correct) {
      return absl::InvalidArgumentError(t.Where(r) + "needs a score and correct 0/1");
    }
    row.score = *score;
    row.correct = *correct;
    rows.push_back(row);
  }
  return rows;
}

namespace {

absl::StatusOr<std::vector<TruthObject>> LoadTruthObjects(const std::string& path) {
  GEOLOC_ASSIGN_OR_RETURN(const CsvTable t, ReadTable(path));
  GEOLOC_RETURN_IF_ERROR(t.RequireColumns({"track_id", "latitude_deg", "longitude_deg"}));
  std::vector<TruthObject> objects;
  for (size_t r = 0; r < t.num_rows(); ++r) {
    auto p = GeodeticAt(t, r);
    if (!p) continue;
    objects.push_back({t.Cell(r, "track_id"), t.Cell(r, "class_name"), *p,
                       ParseBool(t.Cell(r, "moving")).value_or(false)});
  }
  return objects;
}

absl::StatusOr<std::vector<TruthTrackSample>> LoadTruthTracks(const std::string& path) {
  GEOLOC_ASSIGN_OR_RETURN(const CsvTable t, ReadTable(path));
  GEOLOC_RETURN_IF_ERROR(t.RequireColumns({"t", "track_id", "latitude_deg", "longitude_deg"}));
  std::vector<TruthTrackSample> samples;
  for (size_t r = 0; r < t.num_rows(); ++r) {
    auto p = GeodeticAt(t, r);
    auto time = Number(t, r, "t");
    if (!p || !time) continue;
    samples.push_back({*time, t.Cell(r, "track_id"), *p});
  }
  return samples;
}

absl::StatusOr<std::vector<TruthMarker>> LoadTruthMarkers(const std::string& path) {
  GEOLOC_ASSIGN_OR_RETURN(const CsvTable t, ReadTable(path));
  GEOLOC_RETURN_IF_ERROR(t.RequireColumns({"marker_id", "latitude_deg", "longitude_deg"}));
  std::vector<TruthMarker> markers;
  for (size_t r = 0; r < t.num_rows(); ++r) {
    auto p = GeodeticAt(t, r);
    auto id = Number(t, r, "marker_id");
    if (!p || !id) continue;
    markers.push_back(
        {static_cast<int>(*id), t.Cell(r, "dictionary"), Number(t, r, "size_m").value_or(0.0), *p});
  }
  return markers;
}

absl::StatusOr<std::vector<EstimatedObject>> LoadObjects(const std::string& path) {
  GEOLOC_ASSIGN_OR_RETURN(const CsvTable t, ReadTable(path));
  GEOLOC_RETURN_IF_ERROR(t.RequireColumns({"track_id", "latitude_deg", "longitude_deg"}));
  std::vector<EstimatedObject> objects;
  for (size_t r = 0; r < t.num_rows(); ++r) {
    auto p = GeodeticAt(t, r);
    if (!p) continue;
    EstimatedObject o{t.Cell(r, "track_id"), t.Cell(r, "class_name"), *p, Number(t, r, "sigma_m"),
                      std::nullopt};
    if (auto n = Number(t, r, "observation_count")) o.observation_count = static_cast<int>(*n);
    objects.push_back(o);
  }
  return objects;
}

absl::StatusOr<std::vector<ObjectObservation>> LoadObservations(const std::string& path) {
  GEOLOC_ASSIGN_OR_RETURN(const CsvTable t, ReadTable(path));
  GEOLOC_RETURN_IF_ERROR(t.RequireColumns({"seq", "track_id", "latitude_deg", "longitude_deg"}));
  std::vector<ObjectObservation> observations;
  for (size_t r = 0; r < t.num_rows(); ++r) {
    auto p = GeodeticAt(t, r);
    auto seq = Number(t, r, "seq");
    if (!p || !seq) continue;
    observations.push_back({static_cast<int64_t>(*seq), t.Cell(r, "track_id"), *p});
  }
  return observations;
}

absl::StatusOr<std::vector<EstimatedMarker>> LoadMarkers(const std::string& path) {
  GEOLOC_ASSIGN_OR_RETURN(const CsvTable t, ReadTable(path));
  GEOLOC_RETURN_IF_ERROR(t.RequireColumns({"marker_id", "latitude_deg", "longitude_deg"}));
  std::vector<EstimatedMarker> markers;
  for (size_t r = 0; r < t.num_rows(); ++r) {
    auto p = GeodeticAt(t, r);
    auto id = Number(t, r, "marker_id");
    if (!p || !id) continue;
    markers.push_back({static_cast<int>(*id), *p});
  }
  return markers;
}

// Loads an optional file into `slot`; a missing file or a parse error becomes a note.
template <typename T, typename Loader>
void LoadOptional(const std::string& path, const std::string& skipped_metric, Loader loader,
                  std::optional<T>& slot, std::vector<std::string>& notes) {
  if (!FileExists(path)) {
    const fs::path p(path);
    notes.push_back(absl::StrFormat("%s not found: %s skipped",
                                    (p.parent_path().filename() / p.filename()).string(),
                                    skipped_metric));
    return;
  }
  auto loaded = loader(path);
  if (!loaded.ok()) {
    notes.push_back(absl::StrFormat("%s unreadable (%s): %s skipped", path,
                                    loaded.status().message(), skipped_metric));
    return;
  }
  slot = *std::move(loaded);
}

std::optional<GeodeticPoint> OriginFromWorldJson(const std::string& path) {
  auto json = ReadJsonFile(path);
  if (!json.ok()) return std::nullopt;
  const Json& world = *json;
  if (!world.contains("origin") || !world["origin"].is_object()) return std::nullopt;
  const Json& o = world["origin"];
  auto number = [&](const char* key) -> std::optional<double> {
    if (!o.contains(key) || !o[key].is_number()) return std::nullopt;
    return o[key].get<double>();
  };
  const std::optional<double> lat = number("latitude_deg"), lon = number("longitude_deg");
  if (!lat || !lon) return std::nullopt;
  GeodeticPoint p{*lat, *lon, number("height_m").value_or(0.0)};
  if (!ValidateGeodetic(p).ok()) return std::nullopt;
  return p;
}

}  // namespace

absl::StatusOr<EvalInputs> LoadEvalInputs(const std::string& truth_dir,
                                          const std::string& results_dir,
                                          const std::string& world_dir_override) {
  EvalInputs in;
  in.truth_dir = truth_dir;
  in.results_dir = results_dir;
  std::error_code ec;
  if (!fs::is_directory(results_dir, ec)) {
    return absl::NotFoundError("results directory not found: " + results_dir);
  }
  const fs::path truth(truth_dir), results(results_dir);
  GEOLOC_ASSIGN_OR_RETURN(in.truth_poses, LoadGroundTruth((truth / "groundtruth.csv").string()));
  if (in.truth_poses.empty()) return absl::InvalidArgumentError("groundtruth.csv has no rows");

  // World directory: --world, else flight.json "world" (relative to the flight directory).
  if (!world_dir_override.empty()) {
    in.world_dir = world_dir_override;
  } else if (auto flight = ReadJsonFile((truth / "flight.json").string()); flight.ok()) {
    if (flight->contains("world") && (*flight)["world"].is_string() &&
        !(*flight)["world"].get<std::string>().empty()) {
      // Relative paths: to the flight directory, else to the working directory (the
      // simulator records --world as given on its command line).
      const fs::path p((*flight)["world"].get<std::string>());
      in.world_dir = (p.is_absolute() ? p : truth / p).lexically_normal().string();
      if (!p.is_absolute() && !fs::is_directory(in.world_dir, ec) && fs::is_directory(p, ec)) {
        in.world_dir = p.lexically_normal().string();
      }
    }
  }
  if (in.world_dir.empty() || !fs::is_directory(in.world_dir, ec)) {
    in.notes.push_back(in.world_dir.empty()
                           ? "no world directory (flight.json 'world' absent, no --world)"
                           : "world directory not found: " + in.world_dir);
    in.world_dir.clear();
  }
  const fs::path world(in.world_dir);
  std::optional<GeodeticPoint> origin;
  if (!in.world_dir.empty()) origin = OriginFromWorldJson((world / "world.json").string());
  if (origin) {
    in.origin = *origin;
    in.origin_source = "world.json origin";
  } else {
    in.origin = in.truth_poses.front().position;
    in.origin_source = "first ground-truth pose (world.json origin unavailable)";
    in.notes.push_back(
        "world.json origin unavailable: ENU anchored at the first ground-truth pose");
  }
  if (!in.world_dir.empty() && fs::is_directory(world / "ortho", ec)) {
    for (const auto& entry : fs::directory_iterator(world / "ortho", ec)) {
      const std::string ext = absl::AsciiStrToLower(entry.path().extension().string());
      if (entry.is_regular_file() && (ext == ".tif" || ext == ".tiff")) {
        in.ortho_paths.push_back(entry.path().string());
      }
    }
    std::sort(in.ortho_paths.begin(), in.ortho_paths.end());
  }
  if (in.ortho_paths.empty())
    in.notes.push_back("no orthophoto GeoTIFF: plots on a plain background");

  LoadOptional((truth / "objects_truth.csv").string(), "object geolocation error", LoadTruthObjects,
               in.truth_objects, in.notes);
  if (FileExists((truth / "objects_truth_tracks.csv").string())) {
    LoadOptional((truth / "objects_truth_tracks.csv").string(), "moving-object truth tracks",
                 LoadTruthTracks, in.truth_tracks, in.notes);
  }
  // Marker truth: the world's surveyed markers.csv, else a markers_truth.csv in the flight.
  std::string markers_truth = (truth / "markers_truth.csv").string();
  if (!in.world_dir.empty() && !FileExists(markers_truth)) {
    markers_truth = (world / "markers.csv").string();
  }
  LoadOptional(markers_truth, "marker truth, marker RMSE", LoadTruthMarkers, in.truth_markers,
               in.notes);
  LoadOptional((truth / "vo.csv").string(), "true VO scale, scale error", LoadVo, in.vo, in.notes);
  LoadOptional((truth / "gnss.csv").string(), "GNSS denial stretches in the error plot",
               LoadGnssTimes, in.gnss_times, in.notes);

  LoadOptional((results / "poses.csv").string(), "fused trajectory metrics", LoadPoses,
               in.fused_poses, in.notes);
  LoadOptional((results / "poses_live.csv").string(), "live trajectory metrics", LoadPoses,
               in.live_poses, in.notes);
  LoadOptional((results / "objects.csv").string(), "object geolocation error", LoadObjects,
               in.objects, in.notes);
  LoadOptional((results / "object_observations.csv").string(),
               "per-frame object error and cluster spread", LoadObservations, in.observations,
               in.notes);
  LoadOptional((results / "markers.csv").string(), "marker RMSE", LoadMarkers, in.markers,
               in.notes);
  LoadOptional((results / "place_recognition.csv").string(), "place-recognition precision/recall",
               LoadPlaceRecognition, in.place_recognition, in.notes);
  if (auto summary = ReadJsonFile((results / "summary.json").string()); summary.ok()) {
    in.summary = *std::move(summary);
  }
  return in;
}

}  // namespace geoloc::eval
