// The fly command: read the directory, connect, StartSession, paced SendKeyframe with the
// update queue drained in between, EndSession, then write results and judge the outcome.
#include "client/fly_command.h"

#include <chrono>
#include <cmath>
#include <mutex>
#include <optional>
#include <set>
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "client/flight_directory.h"
#include "client/geoloc_client.h"
#include "client/outputs/live_outputs.h"
#include "client/results_writer.h"

namespace geoloc {
namespace {

constexpr char kProgram[] = "geoloc-client";
constexpr int kMaxResumes = 50;  // per fly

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

// The VO pose of the newest keyframe sent (and the one before, for the velocity), shared by
// the send loop and the output thread.
class LiveVo {
 public:
  void Sent(const v1::Keyframe& keyframe) {
    std::lock_guard<std::mutex> lock(mu_);
    previous_ = latest_;
    latest_ = Entry{keyframe.seq(), Rigid3FromProto(keyframe.vo_from_cam()), keyframe.vo_segment(),
                    keyframe.timestamp_s()};
  }
  // The fix at the newest keyframe's VO pose (quality kNone when there is none), with the
  // velocity from the VO displacement since the keyframe before when both carry from the
  // same base pose.
  NavFix Fix(const GeolocClient& client, int64_t unix_time_us) const {
    NavFix none;
    none.unix_time_us = unix_time_us;
    std::optional<Entry> latest, previous;
    {
      std::lock_guard<std::mutex> lock(mu_);
      latest = latest_;
      previous = previous_;
    }
    if (!latest) return none;
    absl::StatusOr<CurrentPoseWithBase> now = client.CurrentPoseAndBase(latest->seq, latest->vo);
    if (!now.ok()) return none;
    absl::StatusOr<NavFix> fix = MakeNavFix(now->predicted, now->base, latest->seq, unix_time_us);
    if (!fix.ok()) return none;
    if (previous && previous->segment == latest->segment &&
        latest->timestamp_s > previous->timestamp_s) {
      absl::StatusOr<CurrentPoseWithBase> before = client.CurrentPoseAndBase(0, previous->vo);
      if (before.ok() && before->predicted.base_seq == now->predicted.base_seq) {
        fix->velocity_enu_mps =
            Scale(1.0 / (latest->timestamp_s - previous->timestamp_s),
                  Wgs84OffsetEnu(before->predicted.position, now->predicted.position));
      }
    }
    return *fix;
  }

 private:
  struct Entry {
    uint64_t seq = 0;
    Rigid3 vo;
    uint32_t segment = 0;
    double timestamp_s = 0;
  };
  mutable std::mutex mu_;
  std::optional<Entry> latest_, previous_;
};

// The current session client, swapped on a resume; the output thread reads it.
class ClientSlot {
 public:
  void Set(std::shared_ptr<GeolocClient> client) {
    std::lock_guard<std::mutex> lock(mu_);
    client_ = std::move(client);
  }
  std::shared_ptr<GeolocClient> Get() const {
    std::lock_guard<std::mutex> lock(mu_);
    return client_;
  }

 private:
  mutable std::mutex mu_;
  std::shared_ptr<GeolocClient> client_;
};

// Stream endings a resume can cure: the server or the link went away (not a refusal of what
// was sent). A proxy in front of replicas (nginx grpc_pass) resets the client's stream with
// RST_STREAM INTERNAL_ERROR when its replica dies mid-stream, which gRPC reports as INTERNAL
// "Received RST_STREAM with error code 2": the link failed, not the server's logic.
bool Resumable(const absl::Status& s) {
  return absl::IsUnavailable(s) || absl::IsAborted(s) || absl::IsDeadlineExceeded(s) ||
         absl::IsCancelled(s) ||
         (absl::IsInternal(s) && absl::StartsWith(s.message(), "Received RST_STREAM"));
}

// Connects (bounded by `connect_timeout`), wires the object updates to the outputs and starts
// the session; on success the client is in `slot`. Errors as Connect / StartSession.
absl::StatusOr<v1::SessionAccepted> OpenSession(const FlyOptions& options,
                                                ClientOptions client_options,
                                                const v1::SessionStart& start,
                                                std::chrono::milliseconds connect_timeout,
                                                LiveOutputs* outputs, ClientSlot& slot) {
  client_options.connect_timeout = connect_timeout;
  absl::StatusOr<std::unique_ptr<GeolocClient>> client =
      GeolocClient::Connect(options.server, client_options);
  if (!client.ok()) return client.status();
  if (outputs != nullptr) {
    (*client)->SetUpdateCallback([outputs](const v1::FlightUpdate& update) {
      if (update.has_object()) outputs->OnObject(update.object());
    });
  }
  absl::StatusOr<v1::SessionAccepted> accepted = (*client)->StartSession(start);
  slot.Set(std::shared_ptr<GeolocClient>(std::move(*client)));
  return accepted;
}

// Reconnects and resumes with exponential backoff (0.2 s doubling to 5 s) until accepted, a
// refusal a retry cannot change (NOT_FOUND, PERMISSION_DENIED, FAILED_PRECONDITION...), or
// options.resume_timeout_s in all (then DEADLINE_EXCEEDED with the last error).
absl::StatusOr<v1::SessionAccepted> ResumeWithBackoff(const FlyOptions& options,
                                                      const ClientOptions& client_options,
                                                      const v1::SessionStart& start,
                                                      LiveOutputs* outputs, ClientSlot& slot,
                                                      std::ostream& err) {
  using Clock = std::chrono::steady_clock;
  const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                           std::chrono::duration<double>(options.resume_timeout_s));
  auto delay = std::chrono::milliseconds(200);
  absl::Status last = absl::DeadlineExceededError("no attempt");
  for (int attempt = 1;; ++attempt) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    if (left.count() <= 0) break;
    absl::StatusOr<v1::SessionAccepted> accepted = OpenSession(
        options, client_options, start,
        std::min(left, std::max(std::chrono::milliseconds(100), client_options.connect_timeout)),
        outputs, slot);
    if (accepted.ok()) return accepted;
    last = accepted.status();
    if (!Resumable(last)) return last;
    err << kProgram << ": resume attempt " << attempt << ": " << StatusText(last)
        << "; retrying in " << delay.count() << " ms\n";
    std::this_thread::sleep_for(std::min(
        delay, std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now())));
    delay = std::min(delay * 2, std::chrono::milliseconds(5000));
  }
  return absl::DeadlineExceededError(
      absl::StrFormat("not resumed within --resume-timeout-s %.1f s; last error: %s",
                      options.resume_timeout_s, StatusText(last)));
}

std::string OutputsSummary(const LiveOutputs::Counts& n) {
  return absl::StrFormat(
      "Live outputs: %d ticks, %d with a fix; sent %d NMEA sentences, %d MAVLink frames, %d CoT "
      "events; %d send errors%s.",
      n.ticks, n.fixes, n.nmea_sentences, n.mavlink_frames, n.cot_events, n.send_errors,
      n.last_error.empty() ? "" : absl::StrCat(" (last: ", n.last_error, ")"));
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
  if (!std::isfinite(resume_timeout_s) || resume_timeout_s < 0) {
    return absl::InvalidArgumentError("--resume-timeout-s must be >= 0");
  }
  if (outputs.any()) {
    LiveOutputOptions o = outputs;
    o.cot.drone_id = drone_id;
    if (absl::Status s = o.Validate(); !s.ok()) return s;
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

  // The session's client; replaced on a resume, read by the output thread.
  ClientSlot slot;
  LiveVo live_vo;
  std::unique_ptr<LiveOutputs> outputs;
  if (options.outputs.any()) {
    LiveOutputOptions o = options.outputs;
    o.cot.drone_id = options.drone_id;
    absl::StatusOr<std::unique_ptr<LiveOutputs>> opened =
        LiveOutputs::Open(o, [&slot, &live_vo](int64_t unix_time_us) {
          const std::shared_ptr<GeolocClient> c = slot.Get();
          if (c == nullptr) {
            NavFix none;
            none.unix_time_us = unix_time_us;
            return none;
          }
          return live_vo.Fix(*c, unix_time_us);
        });
    if (!opened.ok()) {
      err << kProgram << ": cannot open live outputs: " << opened.status().message() << "\n";
      return 1;
    }
    outputs = *std::move(opened);
  }
  v1::SessionStart start;
  start.set_drone_id(options.drone_id);
  *start.mutable_camera() = flight->camera;
  if (flight->body_from_cam) *start.mutable_body_from_cam() = *flight->body_from_cam;
  start.set_store_images(options.store_images);

  absl::StatusOr<v1::SessionAccepted> accepted = OpenSession(
      options, client_options, start, client_options.connect_timeout, outputs.get(), slot);
  if (!accepted.ok()) {
    err << kProgram << ": "
        << (absl::IsUnavailable(accepted.status()) && slot.Get() == nullptr
                ? absl::StrCat("cannot connect to ", options.server, ": ",
                               accepted.status().message())
                : absl::StrCat("session refused by ", options.server, ": ",
                               StatusText(accepted.status())))
        << "\n";
    return 1;
  }

  FlightResults results;
  results.set_session_id(accepted->session_id());
  if (outputs) {
    outputs->set_session_id(accepted->session_id());
    outputs->Start();
  }
  std::set<uint64_t> added;  // seqs passed to results.AddSent (a resend is not a new keyframe)
  int resumes = 0;
  absl::Status resume_error;  // why the last resume failed, if it did
  uint64_t acks_from_resume = 0;
  // Retires the current client: its answers into the results, its latencies kept.
  auto retire = [&](GeolocClient& c) {
    Drain(c, results);
    const SessionStats stats = c.Stats();  // by_seq() refers into it: keep it alive
    for (const auto& [seq, ms] : stats.latency.by_seq()) results.SetLatency(seq, ms);
  };
  // After a broken stream: reconnect with backoff, resume, and return the index of the first
  // frame to (re)send; nullopt (error recorded) when the session cannot be resumed.
  auto resume = [&](const absl::Status& broken) -> std::optional<size_t> {
    if (!Resumable(broken) || !(options.resume_timeout_s > 0)) return std::nullopt;
    if (resumes >= kMaxResumes) {
      // A server that accepts and drops every resume must not keep the client looping.
      resume_error = absl::ResourceExhaustedError(absl::StrCat(
          "gave up after ", kMaxResumes, " resumes; last break: ", StatusText(broken)));
      results.AddError(std::string(resume_error.message()));
      return std::nullopt;
    }
    retire(*slot.Get());
    v1::SessionStart again = start;
    again.set_resume_token(accepted->resume_token());
    absl::StatusOr<v1::SessionAccepted> resumed =
        ResumeWithBackoff(options, client_options, again, outputs.get(), slot, err);
    if (!resumed.ok()) {
      resume_error = absl::Status(resumed.status().code(),
                                  absl::StrCat("resume after '", StatusText(broken),
                                               "' failed: ", resumed.status().message()));
      results.AddError(std::string(resume_error.message()));
      return std::nullopt;
    }
    if (!resumed->resumed() || resumed->session_id() != accepted->session_id()) {
      resume_error = absl::InternalError(
          absl::StrCat("server did not resume session ", accepted->session_id()));
      results.AddError(std::string(resume_error.message()));
      return std::nullopt;
    }
    ++resumes;
    // The server has every seq <= last_persisted_seq durably: acks lost with the old stream
    // are taken from it; everything after it is sent again.
    // That includes a keyframe whose send failed as the stream broke although the server had
    // read and stored it: it counts as sent (and persisted), not as skipped.
    const uint64_t last = resumed->last_persisted_seq();
    for (const FlightFrame& frame : flight->frames) {
      const uint64_t seq = frame.keyframe.seq();
      if (seq > last || added.count(seq)) continue;
      added.insert(seq);
      results.AddSent(seq, frame.keyframe.timestamp_s());
    }
    for (const auto& [seq, k] : results.keyframes()) {
      if (seq > last || k.persisted || !added.count(seq)) continue;
      v1::FlightUpdate ack;
      ack.mutable_ack()->set_seq(seq);
      ack.mutable_ack()->set_persisted(true);
      results.Apply(ack);
      ++acks_from_resume;
    }
    err << kProgram << ": resumed session " << accepted->session_id() << " after '"
        << StatusText(broken) << "': server has up to seq " << last << "\n";
    size_t next = 0;
    while (next < flight->frames.size() && flight->frames[next].keyframe.seq() <= last) ++next;
    return next;
  };

  const auto t0 = std::chrono::steady_clock::now();
  size_t i = 0;
  bool failed = false;
  while (!failed) {
    for (; i < flight->frames.size(); ++i) {
      if (options.rate_hz > 0) {
        std::this_thread::sleep_until(
            t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                     std::chrono::duration<double>(static_cast<double>(i) / options.rate_hz)));
      }
      const FlightFrame& frame = flight->frames[i];
      absl::StatusOr<v1::Keyframe> keyframe = LoadKeyframe(frame);
      if (!keyframe.ok()) {
        results.AddError(std::string(keyframe.status().message()));
        failed = true;
        break;
      }
      const std::shared_ptr<GeolocClient> client = slot.Get();
      const absl::Status sent = client->SendKeyframe(*keyframe);
      if (!sent.ok()) {
        std::optional<size_t> next = resume(sent);
        if (!next) {
          results.AddError(absl::StrCat("send seq ", keyframe->seq(), ": ", StatusText(sent)));
          failed = true;
          break;
        }
        i = *next - 1;  // the loop's ++i lands on *next
        continue;
      }
      if (added.insert(keyframe->seq()).second) {
        results.AddSent(keyframe->seq(), keyframe->timestamp_s());
      }
      live_vo.Sent(*keyframe);
      Drain(*client, results);
    }
    if (failed) break;
    const absl::Status ended = slot.Get()->EndSession();
    if (!ended.ok()) {
      if (std::optional<size_t> next = resume(ended)) {
        i = *next;
        continue;
      }
    }
    results.set_final_status(resume_error.ok() ? ended : resume_error);
    break;
  }
  if (failed) {
    const absl::Status ended = slot.Get()->EndSession();
    results.set_final_status(resume_error.ok() ? ended : resume_error);
  }
  retire(*slot.Get());
  if (outputs) {
    outputs->Stop();  // after the last answers, so the final tick carries the last pose
    out << OutputsSummary(outputs->counts()) << "\n";
  }
  if (resumes > 0) {
    out << "Resumed " << resumes << " time(s); " << acks_from_resume
        << " acks taken from SessionAccepted.last_persisted_seq.\n";
  }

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
