// LiveSessions, PeerCounter, StreamWatchdog.
#include "server/admission.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace geoloc {

absl::Status AdmissionOptions::Validate() const {
  auto bad = [](const char* what) { return absl::InvalidArgumentError(what); };
  if (max_unary_inflight < 1) return bad("admission.max_unary_inflight must be >= 1");
  if (max_streams_per_peer < 0) return bad("admission.max_streams_per_peer must be >= 0");
  if (!(start_timeout_s > 0 && start_timeout_s <= 3600)) {
    return bad("admission.start_timeout_s must be in (0, 3600]");
  }
  if (!(idle_timeout_s > 0 && idle_timeout_s <= 86400)) {
    return bad("admission.idle_timeout_s must be in (0, 86400]");
  }
  if (!(max_queue_wait_ms >= 0 && std::isfinite(max_queue_wait_ms))) {
    return bad("admission.max_queue_wait_ms must be >= 0 (0: never degrade)");
  }
  if (!(pose_deadline_ms >= 0 && std::isfinite(pose_deadline_ms))) {
    return bad("admission.pose_deadline_ms must be >= 0 (0: off)");
  }
  if (ingest_threads < 1 || ingest_threads > 64) {
    return bad("admission.ingest_threads must be in [1, 64]");
  }
  if (answer_threads < 0 || answer_threads > 64) {
    return bad("admission.answer_threads must be in [0, 64]");
  }
  if (reserved_engine_lanes < 0 || reserved_engine_lanes > 64) {
    return bad("admission.reserved_engine_lanes must be in [0, 64]");
  }
  if (background_nice < 0 || background_nice > 19) {
    return bad("admission.background_nice must be in [0, 19] (0: off)");
  }
  if (!(resume_ttl_s > 0 && std::isfinite(resume_ttl_s))) {
    return bad("admission.resume_ttl_s must be > 0");
  }
  if (max_concurrent_streams < 1) return bad("admission.max_concurrent_streams must be >= 1");
  if (!(malloc_trim_interval_s >= 0 && std::isfinite(malloc_trim_interval_s))) {
    return bad("admission.malloc_trim_interval_s must be >= 0 (0: never)");
  }
  if (!(keepalive_time_s >= 1 && keepalive_time_s <= 7200)) {
    return bad("admission.keepalive_time_s must be in [1, 7200]");
  }
  if (!(keepalive_timeout_s >= 1 && keepalive_timeout_s <= 600)) {
    return bad("admission.keepalive_timeout_s must be in [1, 600]");
  }
  return absl::OkStatus();
}

double CaptureClock::Due(double timestamp_s, double received_s) {
  if (!anchored_ || timestamp_s < last_timestamp_s_) {
    offset_s_ = received_s - timestamp_s;
    anchored_ = true;
  }
  last_timestamp_s_ = timestamp_s;
  return offset_s_ + timestamp_s;
}

std::string TurnBudget::DegradeReason(const AdmissionOptions& options, double queue_wait_ms,
                                      double lateness_ms) const {
  if (options.max_queue_wait_ms > 0 && queue_wait_ms > options.max_queue_wait_ms) {
    return absl::StrFormat("this keyframe waited %.0f ms for a worker", queue_wait_ms);
  }
  if (options.pose_deadline_ms <= 0) return "";
  const double expected_ms = ExpectedMs();
  const double max_lateness_ms =
      std::max(options.pose_deadline_ms - expected_ms, options.pose_deadline_ms / 2);
  if (lateness_ms <= max_lateness_ms) return "";
  return absl::StrFormat(
      "this keyframe is %.0f ms behind its capture clock and the engines take about %.0f ms: "
      "past admission.pose_deadline_ms %.0f",
      lateness_ms, expected_ms, options.pose_deadline_ms);
}

std::string TurnBudget::PlanReason(const AdmissionOptions& options, double lateness_ms,
                                    size_t engine_backlog, size_t engine_lanes,
                                    const TurnBudget& server) const {
  if (options.pose_deadline_ms <= 0 || engine_lanes == 0) return "";
  const double expected_ms = known_ ? ExpectedMs() : server.ExpectedMs();
  const double turns_ahead =
      engine_backlog < engine_lanes
          ? 0.0
          : static_cast<double>(engine_backlog - engine_lanes + 1) / engine_lanes;
  if (!server.known() && turns_ahead > 0 && lateness_ms > -options.pose_deadline_ms / 2) {
    // Nothing learnt yet (the server's first engine turns are running): no queue until then,
    // except for keyframes well ahead of their capture clock (a recording replayed fast).
    return absl::StrFormat(
        "%d engine turns are queued or running on %d lanes and none has finished yet: no "
        "engine turn is queued until one has (admission.pose_deadline_ms)",
        engine_backlog, engine_lanes);
  }
  const double wait_ms = turns_ahead * server.MeanMs();
  const double max_lateness_ms =
      std::max(options.pose_deadline_ms - expected_ms, options.pose_deadline_ms / 2);
  if (lateness_ms + wait_ms <= max_lateness_ms) return "";
  return absl::StrFormat(
      "%d engine turns are queued or running on %d lanes (about %.0f ms of wait), this keyframe "
      "is %.0f ms behind its capture clock and the engines take about %.0f ms: past "
      "admission.pose_deadline_ms %.0f",
      engine_backlog, engine_lanes, wait_ms, lateness_ms, expected_ms, options.pose_deadline_ms);
}

void TurnBudget::AddEngineTurn(double took_ms) {
  if (!known_) {
    mean_ms_ = took_ms;
    known_ = true;
    return;
  }
  constexpr double kAlpha = 0.2;
  mean_ms_ += kAlpha * (took_ms - mean_ms_);
  dev_ms_ += kAlpha * (std::abs(took_ms - mean_ms_) - dev_ms_);
}

bool LogThrottle::Allow(uint64_t* suppressed) {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto now = std::chrono::steady_clock::now();
  if (logged_ && now - last_ < period_) {
    ++suppressed_;
    return false;
  }
  *suppressed = suppressed_;
  suppressed_ = 0;
  last_ = now;
  logged_ = true;
  return true;
}

bool LiveSessions::TryClaim(int64_t session_id, std::chrono::milliseconds wait) {
  std::unique_lock<std::mutex> lock(mutex_);
  released_.wait_for(lock, wait, [&] { return live_.count(session_id) == 0; });
  return live_.insert(session_id).second;
}

void LiveSessions::Release(int64_t session_id) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    live_.erase(session_id);
  }
  released_.notify_all();
}

std::string PeerCounter::HostOf(const std::string& peer) {
  // "ipv4:1.2.3.4:5678", "ipv6:[::1]:5678", "unix:/path": drop the port after the last ':'
  // (not for unix sockets, whose "port" would be part of the path).
  if (peer.rfind("unix:", 0) == 0) return peer;
  const size_t colon = peer.rfind(':');
  const size_t scheme = peer.find(':');
  if (colon == std::string::npos || colon == scheme) return peer;
  return peer.substr(0, colon);
}

bool PeerCounter::TryAdd(const std::string& peer, int limit) {
  std::lock_guard<std::mutex> lock(mutex_);
  int& open = open_[HostOf(peer)];
  if (limit > 0 && open >= limit) return false;
  ++open;
  return true;
}

void PeerCounter::Remove(const std::string& peer) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = open_.find(HostOf(peer));
  if (it == open_.end()) return;
  if (--it->second <= 0) open_.erase(it);
}

StreamWatchdog::StreamWatchdog(std::chrono::milliseconds period)
    : period_(period), thread_([this] { Loop(); }) {}

StreamWatchdog::~StreamWatchdog() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void StreamWatchdog::Add(std::weak_ptr<Watched> stream) {
  std::lock_guard<std::mutex> lock(mutex_);
  streams_.push_back(std::move(stream));
}

void StreamWatchdog::Loop() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stopping_) {
    cv_.wait_for(lock, period_, [this] { return stopping_; });
    if (stopping_) break;
    // Take the live ones out of the lock's reach: CheckTimeouts locks the stream, whose own
    // callbacks may call Add (new streams) meanwhile.
    std::vector<std::shared_ptr<Watched>> live;
    std::vector<std::weak_ptr<Watched>> keep;
    for (auto& weak : streams_) {
      if (auto strong = weak.lock()) {
        live.push_back(std::move(strong));
        keep.push_back(std::move(weak));
      }
    }
    streams_.swap(keep);
    lock.unlock();
    const auto now = std::chrono::steady_clock::now();
    for (auto& stream : live) stream->CheckTimeouts(now);
    live.clear();  // may destroy a reactor: outside the lock
    lock.lock();
  }
}

}  // namespace geoloc
