// Results of one flight as the client saw them, and their files in an output directory:
// poses_live.csv (first KeyframePose per seq, as it came live), poses.csv (final pose per seq
// after TrajectoryUpdate corrections), objects.csv (latest ObjectUpdate per track),
// results.geojson (trajectory LineString, keyframe and object Points) and summary.json.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "client/latency_stats.h"
#include "geoloc/v1/localization.pb.h"

namespace geoloc {

// Column header shared by poses.csv and poses_live.csv.
inline constexpr char kPosesCsvHeader[] =
    "seq,timestamp_s,status,latitude_deg,longitude_deg,height_m,qw,qx,qy,qz,cov_ee,cov_en,"
    "cov_eu,cov_nn,cov_nu,cov_uu,heading_sigma_deg,metric_scale,fix_source,fix_count,acked,"
    "persisted,latency_ms,reason";
inline constexpr char kObjectsCsvHeader[] =
    "track_id,class_name,latitude_deg,longitude_deg,height_m,sigma_m,observation_count";

struct KeyframeResult {
  uint64_t seq = 0;
  std::optional<double> timestamp_s;        // capture time, when this client sent it
  bool acked = false;
  bool persisted = false;
  std::optional<v1::KeyframePose> live_pose;   // first KeyframePose received
  std::optional<v1::KeyframePose> final_pose;  // newest pose incl. trajectory corrections
  std::optional<double> latency_ms;            // send -> first KeyframePose
};

// Accumulates what the server said about one session. Thread-compatible.
class FlightResults {
 public:
  void set_session_id(std::string id) { session_id_ = std::move(id); }
  void AddSent(uint64_t seq, double timestamp_s);
  // Folds one server message in (acks, poses, trajectory corrections, objects, errors).
  void Apply(const v1::FlightUpdate& update);
  void SetLatency(uint64_t seq, double latency_ms);
  // A problem seen by the client itself (send failure, local timeout...).
  void AddError(std::string message) { errors_.push_back(std::move(message)); }
  void set_final_status(absl::Status status) { final_status_ = std::move(status); }

  const std::string& session_id() const { return session_id_; }
  const std::map<uint64_t, KeyframeResult>& keyframes() const { return keyframes_; }
  const std::map<uint64_t, v1::ObjectUpdate>& objects() const { return objects_; }
  const std::vector<std::string>& errors() const { return errors_; }
  const absl::Status& final_status() const { return final_status_; }
  const LatencyStats& latency() const { return latency_; }
  uint64_t keyframes_sent() const { return keyframes_sent_; }
  uint64_t acked_count() const;
  uint64_t persisted_count() const;
  // Final-pose count per status name (LOCALIZED, ...; MISSING for sent seqs without a pose).
  std::map<std::string, uint64_t> StatusCounts() const;
  // True when every sent keyframe was acked with persisted = true.
  bool AllPersisted() const;

 private:
  KeyframeResult& At(uint64_t seq);

  std::string session_id_;
  std::map<uint64_t, KeyframeResult> keyframes_;
  std::map<uint64_t, v1::ObjectUpdate> objects_;
  std::vector<std::string> errors_;
  absl::Status final_status_ = absl::UnknownError("session not finished");
  LatencyStats latency_;
  uint64_t keyframes_sent_ = 0;
};

// "LOCALIZED", "NOT_INITIALIZED", ... (enum name without the POSE_STATUS_ prefix).
std::string PoseStatusName(v1::PoseStatus status);
// "ORTHO", "NONE", ... (without the FIX_SOURCE_ prefix).
std::string FixSourceName(v1::FixSource source);
// Horizontal 1-sigma (semi-major axis of the east/north covariance), metres; nullopt when the
// covariance is missing.
std::optional<double> HorizontalSigmaM(const v1::KeyframePose& pose);

// File contents (each ends with a newline).
std::string PosesCsv(const FlightResults& results, bool live);
std::string ObjectsCsv(const FlightResults& results);
std::string ResultsGeoJson(const FlightResults& results);
std::string SummaryJson(const FlightResults& results);

// Creates `out_dir` if needed and writes the five files.
absl::Status WriteResults(const std::string& out_dir, const FlightResults& results);

}  // namespace geoloc
