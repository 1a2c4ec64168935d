// FlightResults accumulation and the CSV / GeoJSON / JSON writers of a flight's results.
#include "client/results_writer.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"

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

// RFC 4180 quoting when a field holds a comma, quote or line break.
std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

std::string JsonString(const std::string& s) {
  std::string out = "\"";
  for (unsigned char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (c < 0x20) {
          out += absl::StrFormat("\\u%04x", c);
        } else {
          out += static_cast<char>(c);
        }
    }
  }
  return out + "\"";
}

std::string JsonNumber(double v, const char* format) {
  return std::isfinite(v) ? Num(v, format) : "null";
}

std::string PoseRow(const KeyframeResult& k, const v1::KeyframePose& p) {
  std::vector<std::string> f;
  f.push_back(absl::StrCat(k.seq));
  f.push_back(k.timestamp_s ? Num(*k.timestamp_s, "%.6f") : "");
  f.push_back(PoseStatusName(p.status()));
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
  f.push_back(CsvField(p.reason()));
  return absl::StrJoin(f, ",");
}

std::string Coordinates(const v1::GeodeticPosition& p) {
  return absl::StrCat("[", JsonNumber(p.longitude_deg(), "%.9f"), ",",
                      JsonNumber(p.latitude_deg(), "%.9f"), ",", JsonNumber(p.height_m(), "%.4f"),
                      "]");
}

absl::Status WriteFile(const std::filesystem::path& path, const std::string& contents) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << contents;
  out.close();
  if (!out) return absl::InternalError(absl::StrCat("cannot write ", path.string()));
  return absl::OkStatus();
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
    if (pose) absl::StrAppend(&out, PoseRow(k, *pose), "\n");
  }
  return out;
}

std::string ObjectsCsv(const FlightResults& results) {
  std::string out = absl::StrCat(kObjectsCsvHeader, "\n");
  for (const auto& [track, o] : results.objects()) {
    absl::StrAppend(&out, o.track_id(), ",", CsvField(o.class_name()), ",",
                    Num(o.position().latitude_deg(), "%.9f"), ",",
                    Num(o.position().longitude_deg(), "%.9f"), ",",
                    Num(o.position().height_m(), "%.4f"), ",", Num(o.sigma_m(), "%.4f"), ",",
                    o.observation_count(), "\n");
  }
  return out;
}

std::string ResultsGeoJson(const FlightResults& results) {
  std::vector<std::string> features;
  std::vector<std::string> line;
  for (const auto& [seq, k] : results.keyframes()) {
    if (k.final_pose && HasPosition(*k.final_pose)) {
      line.push_back(Coordinates(k.final_pose->position()));
    }
  }
  if (line.size() >= 2) {
    features.push_back(absl::StrCat(
        "{\"type\":\"Feature\",\"geometry\":{\"type\":\"LineString\",\"coordinates\":[",
        absl::StrJoin(line, ","), "]},\"properties\":{\"kind\":\"trajectory\"}}"));
  }
  for (const auto& [seq, k] : results.keyframes()) {
    if (!k.final_pose || !HasPosition(*k.final_pose)) continue;
    const std::optional<double> sigma = HorizontalSigmaM(*k.final_pose);
    features.push_back(absl::StrCat(
        "{\"type\":\"Feature\",\"geometry\":{\"type\":\"Point\",\"coordinates\":",
        Coordinates(k.final_pose->position()), "},\"properties\":{\"kind\":\"keyframe\",\"seq\":",
        seq, ",\"status\":", JsonString(PoseStatusName(k.final_pose->status())),
        ",\"sigma_m\":", sigma ? JsonNumber(*sigma, "%.4f") : "null", "}}"));
  }
  for (const auto& [track, o] : results.objects()) {
    features.push_back(absl::StrCat(
        "{\"type\":\"Feature\",\"geometry\":{\"type\":\"Point\",\"coordinates\":",
        Coordinates(o.position()), "},\"properties\":{\"kind\":\"object\",\"track_id\":",
        o.track_id(), ",\"class_name\":", JsonString(o.class_name()),
        ",\"sigma_m\":", JsonNumber(o.sigma_m(), "%.4f"),
        ",\"observation_count\":", o.observation_count(), "}}"));
  }
  return absl::StrCat("{\"type\":\"FeatureCollection\",\"features\":[\n",
                      absl::StrJoin(features, ",\n"), "\n]}\n");
}

std::string SummaryJson(const FlightResults& results) {
  std::vector<std::string> counts;
  for (const auto& [name, n] : results.StatusCounts()) {
    counts.push_back(absl::StrCat(JsonString(name), ":", n));
  }
  std::vector<std::string> errors;
  for (const std::string& e : results.errors()) errors.push_back(JsonString(e));
  const LatencyStats& lat = results.latency();
  const absl::Status& final_status = results.final_status();
  return absl::StrCat(
      "{\n  \"session_id\": ", JsonString(results.session_id()),
      ",\n  \"keyframes_sent\": ", results.keyframes_sent(),
      ",\n  \"acks\": ", results.acked_count(),
      ",\n  \"persisted\": ", results.persisted_count(),
      ",\n  \"status_counts\": {", absl::StrJoin(counts, ", "), "}",
      ",\n  \"errors\": [", absl::StrJoin(errors, ", "), "]",
      ",\n  \"final_status\": {\"code\": ", JsonString(absl::StatusCodeToString(final_status.code())),
      ", \"message\": ", JsonString(std::string(final_status.message())), "}",
      ",\n  \"latency_ms\": {\"count\": ", lat.count(),
      ", \"median\": ", JsonNumber(lat.Median(), "%.3f"),
      ", \"p95\": ", JsonNumber(lat.Percentile(95), "%.3f"),
      ", \"max\": ", JsonNumber(lat.Max(), "%.3f"), "}\n}\n");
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
    if (absl::Status s = WriteFile(dir / name, contents); !s.ok()) return s;
  }
  return absl::OkStatus();
}

}  // namespace geoloc
