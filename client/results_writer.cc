// FlightResults accumulation and the CSV / GeoJSON / JSON writers of a flight's results.
#include "client/results_writer.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/util/csv.h"

namespace geoloc {
namespace {

bool HasPosition(const v1::KeyframePose& pose) {
  return pose.status() != v1::POSE_STATUS_NOT_INITIALIZED &&
         pose.status() != v1::POSE_STATUS_UNSPECIFIED && pose.has_position();
}

// printf-formatted double (formats are literals of this file); "" when not finite.
std::string Num(double v, const char* format) {
  if (!std::isfinite(v)) return "";
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

// A JSON number, or null where JSON has none (NaN, infinities).
nlohmann::ordered_json JsonNumber(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr);
}

// `status`: the status column's text instead of p's status (a keyframe without an answer).
std::string PoseRow(const KeyframeResult& k, const v1::KeyframePose& p,
                    const char* status = nullptr) {
  std::vector<std::string> f;
  f.push_back(absl::StrCat(k.seq));
  f.push_back(k.timestamp_s ? Num(*k.timestamp_s, "%.6f") : "");
  f.push_back(status != nullptr ? std::string(status) : PoseStatusName(p.status()));
  const bool has_position = HasPosition(p);
  f.push_back(has_position ? Num(p.position().latitude_deg(), "%.9f") : "");
  f.push_back(has_position ? Num(p.position().longitude_deg(), "%.9f") : "");
  f.push_back(has_position ? Num(p.position().height_m(), "%.4f") : "");
  const bool has_rotation = has_position && p.has_enu_from_cam();
  for (double q : {p.enu_from_cam().w(), p.enu_from_cam().x(), p.enu_from_cam().y(),
                   p.enu_from_cam().z()}) {
    f.push_back(has_rotation ? Num(q, "%.9f") : "");
  }
  const auto& cov = p.position_covariance_enu().values();
  const bool has_cov = has_position && cov.size() == 9;
  for (int i : {0, 1, 2, 4, 5, 8}) f.push_back(has_cov ? Num(cov[i], "%.6g") : "");
  f.push_back(has_position ? Num(p.heading_sigma_deg(), "%.4f") : "");
  f.push_back(Num(p.metric_scale(), "%.9g"));
  f.push_back(FixSourceName(p.last_fix_source()));
  f.push_back(absl::StrCat(p.fix_count()));
  f.push_back(k.acked ? "1" : "0");
  f.push_back(k.persisted ? "1" : "0");
  f.push_back(k.latency_ms ? Num(*k.latency_ms, "%.3f") : "");
  f.push_back(p.reason());
  return CsvLine(f);
}

// Invalid UTF-8 (say in a server's message) is replaced rather than aborting the dump.
std::string Dump(const nlohmann::ordered_json& j, int indent) {
  return j.dump(indent, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
}

// GeoJSON position: longitude, latitude, height (full double precision).
nlohmann::ordered_json Coordinates(const v1::GeodeticPosition& p) {
  return {JsonNumber(p.longitude_deg()), JsonNumber(p.latitude_deg()), JsonNumber(p.height_m())};
}

nlohmann::ordered_json Feature(nlohmann::ordered_json geometry, nlohmann::ordered_json properties) {
  return {{"type", "Feature"},
          {"geometry", std::move(geometry)},
          {"properties", std::move(properties)}};
}

}  // namespace

std::string PoseStatusName(v1::PoseStatus status) {
  const std::string& name = v1::PoseStatus_Name(status);
  if (name.empty()) return absl::StrCat(static_cast<int>(status));
  return absl::StartsWith(name, "POSE_STATUS_") ? name.substr(12) : name;
}

std::string FixSourceName(v1::FixSource source) {
  const std::string& name = v1::FixSource_Name(source);
  if (name.empty()) return absl::StrCat(static_cast<int>(source));
  return absl::StartsWith(name, "FIX_SOURCE_") ? name.substr(11) : name;
}

std::optional<double> HorizontalSigmaM(const v1::KeyframePose& pose) {
  const auto& c = pose.position_covariance_enu().values();
  if (c.size() != 9) return std::nullopt;
  // Largest eigenvalue of [[ee, en], [en, nn]].
  const double mean = 0.5 * (c[0] + c[4]);
  const double half_diff = 0.5 * (c[0] - c[4]);
  const double lambda = mean + std::sqrt(half_diff * half_diff + c[1] * c[1]);
  if (!std::isfinite(lambda) || lambda < 0) return std::nullopt;
  return std::sqrt(lambda);
}

KeyframeResult& FlightResults::At(uint64_t seq) {
  KeyframeResult& k = keyframes_[seq];
  k.seq = seq;
  return k;
}

void FlightResults::AddSent(uint64_t seq, double timestamp_s) {
  At(seq).timestamp_s = timestamp_s;
  ++keyframes_sent_;
}

void FlightResults::SetLatency(uint64_t seq, double latency_ms) {
  At(seq).latency_ms = latency_ms;
  latency_.Add(seq, latency_ms);
}

void FlightResults::Apply(const v1::FlightUpdate& update) {
  switch (update.msg_case()) {
    case v1::FlightUpdate::kAccepted:
      session_id_ = update.accepted().session_id();
      break;
    case v1::FlightUpdate::kAck: {
      KeyframeResult& k = At(update.ack().seq());
      k.acked = true;
      k.persisted = k.persisted || update.ack().persisted();
      break;
    }
    case v1::FlightUpdate::kPose: {
      KeyframeResult& k = At(update.pose().seq());
      if (!k.live_pose) k.live_pose = update.pose();
      k.final_pose = update.pose();
      break;
    }
    case v1::FlightUpdate::kTrajectory:
      for (const v1::KeyframePose& pose : update.trajectory().poses()) {
        At(pose.seq()).final_pose = pose;
      }
      break;
    case v1::FlightUpdate::kObject:
      objects_[update.object().track_id()] = update.object();
      break;
    case v1::FlightUpdate::kError: {
      const v1::Error& e = update.error();
      errors_.push_back(absl::StrCat(e.seq() > 0 ? absl::StrCat("seq ", e.seq(), ": ") : "",
                                     e.code().empty() ? "" : absl::StrCat(e.code(), ": "),
                                     e.message()));
      break;
    }
    default:
      break;
  }
}

uint64_t FlightResults::acked_count() const {
  uint64_t n = 0;
  for (const auto& [seq, k] : keyframes_) n += k.acked ? 1 : 0;
  return n;
}

uint64_t FlightResults::persisted_count() const {
  uint64_t n = 0;
  for (const auto& [seq, k] : keyframes_) n += k.persisted ? 1 : 0;
  return n;
}

std::map<std::string, uint64_t> FlightResults::StatusCounts() const {
  std::map<std::string, uint64_t> counts;
  for (const auto& [seq, k] : keyframes_) {
    if (k.final_pose) {
      ++counts[PoseStatusName(k.final_pose->status())];
    } else if (k.timestamp_s) {
      ++counts["MISSING"];
    }
  }
  return counts;
}

bool FlightResults::AllPersisted() const {
  for (const auto& [seq, k] : keyframes_) {
    if (k.timestamp_s && !(k.acked && k.persisted)) return false;
  }
  return true;
}

std::string PosesCsv(const FlightResults& results, bool live) {
  std::string out = absl::StrCat(kPosesCsvHeader, "\n");
  for (const auto& [seq, k] : results.keyframes()) {
    const std::optional<v1::KeyframePose>& pose = live ? k.live_pose : k.final_pose;
    if (pose) {
      out += PoseRow(k, *pose);
    } else if (k.timestamp_s || k.acked) {
      // Sent (or known stored) but never answered: e.g. the server stored it and died before
      // its pose, and the resumed session's answers began after it. Listed, so every sent
      // keyframe has its row and its ack.
      v1::KeyframePose none;
      none.set_reason(k.acked ? "no pose received for this keyframe (it is stored)"
                              : "no pose received for this keyframe");
      out += PoseRow(k, none, "MISSING");  // as summary.json's status_counts say
    }
  }
  return out;
}

std::string ObjectsCsv(const FlightResults& results) {
  std::string out = absl::StrCat(kObjectsCsvHeader, "\n");
  for (const auto& [track, o] : results.objects()) {
    out += CsvLine({absl::StrCat(o.track_id()), o.class_name(),
                    Num(o.position().latitude_deg(), "%.9f"),
                    Num(o.position().longitude_deg(), "%.9f"), Num(o.position().height_m(), "%.4f"),
                    Num(o.sigma_m(), "%.4f"), absl::StrCat(o.observation_count())});
  }
  return out;
}

std::string ResultsGeoJson(const FlightResults& results) {
  std::vector<nlohmann::ordered_json> features;
  nlohmann::ordered_json line = nlohmann::ordered_json::array();
  for (const auto& [seq, k] : results.keyframes()) {
    if (k.final_pose && HasPosition(*k.final_pose)) {
      line.push_back(Coordinates(k.final_pose->position()));
    }
  }
  if (line.size() >= 2) {
    features.push_back(Feature({{"type", "LineString"}, {"coordinates", std::move(line)}},
                               {{"kind", "trajectory"}}));
  }
  for (const auto& [seq, k] : results.keyframes()) {
    if (!k.final_pose || !HasPosition(*k.final_pose)) continue;
    const std::optional<double> sigma = HorizontalSigmaM(*k.final_pose);
    features.push_back(
        Feature({{"type", "Point"}, {"coordinates", Coordinates(k.final_pose->position())}},
                {{"kind", "keyframe"},
                 {"seq", seq},
                 {"status", PoseStatusName(k.final_pose->status())},
                 {"sigma_m", sigma ? JsonNumber(*sigma) : nullptr}}));
  }
  for (const auto& [track, o] : results.objects()) {
    features.push_back(Feature({{"type", "Point"}, {"coordinates", Coordinates(o.position())}},
                               {{"kind", "object"},
                                {"track_id", o.track_id()},
                                {"class_name", o.class_name()},
                                {"sigma_m", JsonNumber(o.sigma_m())},
                                {"observation_count", o.observation_count()}}));
  }
  // One feature per line: valid JSON that still diffs and greps well.
  std::string out = "{\"type\":\"FeatureCollection\",\"features\":[\n";
  for (size_t i = 0; i < features.size(); ++i) {
    absl::StrAppend(&out, i > 0 ? ",\n" : "", Dump(features[i], -1));
  }
  return out + "\n]}\n";
}

std::string SummaryJson(const FlightResults& results) {
  nlohmann::ordered_json counts = nlohmann::ordered_json::object();
  for (const auto& [name, n] : results.StatusCounts()) counts[name] = n;
  const LatencyStats& lat = results.latency();
  const absl::Status& final_status = results.final_status();
  const nlohmann::ordered_json summary = {{"session_id", results.session_id()},
                                          {"keyframes_sent", results.keyframes_sent()},
                                          {"acks", results.acked_count()},
                                          {"persisted", results.persisted_count()},
                                          {"status_counts", std::move(counts)},
                                          {"errors", results.errors()},
                                          {"final_status",
                                           {{"code", absl::StatusCodeToString(final_status.code())},
                                            {"message", std::string(final_status.message())}}},
                                          {"latency_ms",
                                           {{"count", lat.count()},
                                            {"median", JsonNumber(lat.Median())},
                                            {"p95", JsonNumber(lat.Percentile(95))},
                                            {"max", JsonNumber(lat.Max())}}}};
  return Dump(summary, 2) + "\n";
}

absl::Status WriteResults(const std::string& out_dir, const FlightResults& results) {
  const std::filesystem::path dir(out_dir);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", out_dir, ": ", ec.message()));
  for (const auto& [name, contents] :
       std::vector<std::pair<std::string, std::string>>{
           {"poses_live.csv", PosesCsv(results, /*live=*/true)},
           {"poses.csv", PosesCsv(results, /*live=*/false)},
           {"objects.csv", ObjectsCsv(results)},
           {"results.geojson", ResultsGeoJson(results)},
           {"summary.json", SummaryJson(results)}}) {
    if (absl::Status s = WriteTextFile((dir / name).string(), contents); !s.ok()) return s;
  }
  return absl::OkStatus();
}

}  // namespace geoloc
