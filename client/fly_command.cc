// The fly command: read the directory, connect, StartSession, paced SendKeyframe with the
// update queue drained in between, EndSession, then write results and judge the outcome.
#include "client/fly_command.h"

#include <chrono>
#include <cmath>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "client/flight_directory.h"
#include "client/geoloc_client.h"
#include "client/results_writer.h"

namespace geoloc {
namespace {

constexpr char kProgram[] = "geoloc-client";

std::string StatusText(const absl::Status& s) {
  return s.message().empty() ? absl::StatusCodeToString(s.code())
                             : absl::StrCat(absl::StatusCodeToString(s.code()), ": ", s.message());
}

void Drain(GeolocClient& client, FlightResults& results) {
  v1::FlightUpdate update;
  while (client.PopUpdate(&update, std::chrono::milliseconds(0))) results.Apply(update);
}

std::string Summary(const FlyOptions& options, const std::string& out_dir, size_t frames,
                    const FlightResults& r) {
  std::vector<std::string> counts;
  for (const auto& [name, n] : r.StatusCounts()) counts.push_back(absl::StrCat(name, " ", n));
  const LatencyStats& lat = r.latency();
  return absl::StrFormat(
      "Session %s with %s: sent %d of %d keyframes, %d acked, %d persisted; final poses: %s; "
      "%d objects; %d errors; latency ms median %.1f / p95 %.1f / max %.1f; final status %s. "
      "Results in %s.",
      r.session_id().empty() ? "(none)" : r.session_id(), options.server, r.keyframes_sent(),
      frames, r.acked_count(), r.persisted_count(),
      counts.empty() ? "none" : absl::StrJoin(counts, ", "), r.objects().size(),
      r.errors().size(), lat.Median(), lat.Percentile(95), lat.Max(),
      StatusText(r.final_status()), out_dir);
}

}  // namespace

absl::Status FlyOptions::Validate() const {
  if (flight_dir.empty()) return absl::InvalidArgumentError("missing flight directory");
  if (server.empty()) return absl::InvalidArgumentError("missing --server");
  if (drone_id.empty() || drone_id.size() > 128) {
    return absl::InvalidArgumentError("--drone-id must be 1 to 128 bytes");
  }
  if (!std::isfinite(rate_hz) || rate_hz < 0) {
    return absl::InvalidArgumentError("--rate must be >= 0");
  }
  if (!std::isfinite(timeout_s) || timeout_s <= 0) {
    return absl::InvalidArgumentError("--timeout-s must be > 0");
  }
  return absl::OkStatus();
}

int RunFly(const FlyOptions& options, std::ostream& out, std::ostream& err) {
  if (absl::Status s = options.Validate(); !s.ok()) {
    err << kProgram << ": " << s.message() << "\n";
    return 1;
  }
  const std::string out_dir =
      options.out_dir.empty() ? options.flight_dir + "/results" : options.out_dir;
  absl::StatusOr<FlightDirectory> flight = ReadFlightDirectory(options.flight_dir);
  if (!flight.ok()) {
    err << kProgram << ": cannot read flight directory " << options.flight_dir << ": "
        << flight.status().message() << "\n";
    return 1;
  }
  for (const auto& [file, n] : flight->unmatched_rows) {
    err << kProgram << ": warning: " << n << " rows of " << file
        << " match no keyframe time (ignored)\n";
  }

  ClientOptions client_options;
  const auto timeout = std::chrono::milliseconds(static_cast<int64_t>(options.timeout_s * 1000));
  client_options.connect_timeout = timeout;
  client_options.rpc_timeout = timeout;
  client_options.ack_timeout = timeout;
  absl::StatusOr<std::unique_ptr<GeolocClient>> client =
      GeolocClient::Connect(options.server, client_options);
  if (!client.ok()) {
    err << kProgram << ": cannot connect to " << options.server << ": "
        << client.status().message() << "\n";
    return 1;
  }
  v1::SessionStart start;
  start.set_drone_id(options.drone_id);
  *start.mutable_camera() = flight->camera;
  if (flight->body_from_cam) *start.mutable_body_from_cam() = *flight->body_from_cam;
  start.set_store_images(options.store_images);
  absl::StatusOr<v1::SessionAccepted> accepted = (*client)->StartSession(start);
  if (!accepted.ok()) {
    err << kProgram << ": session refused by " << options.server << ": "
        << StatusText(accepted.status()) << "\n";
    return 1;
  }

  FlightResults results;
  results.set_session_id(accepted->session_id());
  const auto t0 = std::chrono::steady_clock::now();
  for (size_t i = 0; i < flight->frames.size(); ++i) {
    if (options.rate_hz > 0) {
      std::this_thread::sleep_until(
          t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                   std::chrono::duration<double>(static_cast<double>(i) / options.rate_hz)));
    }
    const FlightFrame& frame = flight->frames[i];
    absl::StatusOr<v1::Keyframe> keyframe = LoadKeyframe(frame);
    if (!keyframe.ok()) {
      results.AddError(std::string(keyframe.status().message()));
      break;
    }
    const absl::Status sent = (*client)->SendKeyframe(*keyframe);
    if (!sent.ok()) {
      results.AddError(absl::StrCat("send seq ", keyframe->seq(), ": ", StatusText(sent)));
      break;
    }
    results.AddSent(keyframe->seq(), keyframe->timestamp_s());
    Drain(**client, results);
  }
  results.set_final_status((*client)->EndSession());
  Drain(**client, results);
  const SessionStats stats = (*client)->Stats();
  for (const auto& [seq, ms] : stats.latency.by_seq()) results.SetLatency(seq, ms);

  const absl::Status written = WriteResults(out_dir, results);
  out << Summary(options, out_dir, flight->frames.size(), results) << "\n";
  if (!written.ok()) {
    err << kProgram << ": cannot write results: " << written.message() << "\n";
    return 1;
  }
  if (!results.final_status().ok()) {
    err << kProgram << ": fly failed: session ended with " << StatusText(results.final_status())
        << "\n";
    return 1;
  }
  if (results.keyframes_sent() != flight->frames.size() || !results.AllPersisted()) {
    err << kProgram << ": fly failed: " << results.keyframes_sent() << " of "
        << flight->frames.size() << " keyframes sent, " << results.persisted_count() << " acked and persisted"
        << (results.errors().empty() ? "" : absl::StrCat(" (", results.errors().front(), ")"))
        << "\n";
    return 1;
  }
  return 0;
}

}  // namespace geoloc
