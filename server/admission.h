// Admission control shared by every stream and call of one server: one writer per session,
// per-peer stream counts, and the watchdog that closes streams that say nothing (a stream that
// never sends SessionStart, or a session idle past its timeout, would otherwise hold a session
// slot forever: 64 such streams used to lock every honest drone out).
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/status.h"

namespace geoloc {

struct AdmissionOptions {
  int max_unary_inflight = 8;          // LocalizeFrame + map calls queued or running at once
  int max_streams_per_peer = 32;       // Fly streams from one client address (0: no limit)
  double start_timeout_s = 10;         // a stream must send SessionStart within this
  double idle_timeout_s = 60;          // a session silent this long is closed (resumable)
  // A keyframe that waited longer than this for its turn is answered fusion-only, marked
  // degraded (the engines are skipped), so latency stays bounded when the fleet is larger than
  // the server; 0 = never degrade.
  double max_queue_wait_ms = 1000;
  // Real-time drones: a keyframe is answered fusion-only (degraded) when the time since it was
  // due on the session's capture clock (the first keyframe's arrival plus the timestamp
  // difference), plus what this session's engine turns take (mean + 2 mean deviations), passes
  // this, so answers keep near the deadline however large the fleet. A recording replayed
  // faster than real time is never late by this measure. 0 = off.
  double pose_deadline_ms = 800;
  // Threads that validate, persist and acknowledge keyframes ahead of the engines' turns, so a
  // keyframe is acked within milliseconds even while the workers are saturated.
  int ingest_threads = 2;
  // Workers beyond worker_threads for the turns that run no engine (fusion-only answers, map
  // calls): engine turns (keyframes and LocalizeFrame) run on at most worker_threads workers at
  // once, so a fusion-only answer never waits for an engine turn to free a worker.
  int answer_threads = 1;
  // Engine lanes kept for real-time keyframes (priority class 0): engine turns of class 1
  // (recordings replayed faster than real time, LocalizeFrame) run on at most
  // max(1, worker_threads - this) workers at once, so a real-time keyframe's engine turn never
  // waits for a long class-1 turn to end. 0: none kept.
  int reserved_engine_lanes = 1;
  // OS nice value (Linux, per thread) at which a worker runs a class-1 engine turn, its own
  // restored after, so real-time turns get the cores first; 0 = off. Needs the right to lower
  // a thread's nice value back (root / CAP_SYS_NICE, or RLIMIT_NICE: ulimit -e 20, systemd
  // LimitNICE=0); without it the server logs a warning and runs them at normal priority.
  int background_nice = 10;
  double resume_ttl_s = 24 * 3600;     // a resume token expires this long after its last keyframe
  int max_concurrent_streams = 100;    // HTTP/2 SETTINGS_MAX_CONCURRENT_STREAMS per connection
  double keepalive_time_s = 30;        // server pings an idle connection this often
  double keepalive_timeout_s = 10;     // and drops it when the ping is not answered in this
  // Free heap pages are handed back to the system this often (glibc malloc_trim): a burst of
  // streams (an HTTP/2 rapid reset) otherwise leaves the process at the burst's peak RSS.
  // 0 = never.
  double malloc_trim_interval_s = 10;

  absl::Status Validate() const;
};

// A session's capture clock: the steady-clock time a keyframe was due, from its timestamp and
// the clock's anchor (the first keyframe's arrival minus its timestamp; re-anchored when
// timestamps go backwards, as after a VO restart). Lateness = now - due: a real-time drone the
// server cannot keep up with falls ever later; a recording replayed faster than real time is
// always early (negative).
class CaptureClock {
 public:
  // The steady-clock second at which the keyframe with `timestamp_s`, which arrived at
  // `received_s`, was due. Call in arrival order.
  double Due(double timestamp_s, double received_s);

 private:
  bool anchored_ = false;
  double offset_s_ = 0, last_timestamp_s_ = 0;
};

// Whether one session's engine turn fits its pose deadline: learns the session's turn time
// (exponential means of the time and of its absolute deviation, from turns that ran the
// engines) and says whether a turn that starts `lateness_ms` late must skip the engines.
class TurnBudget {
 public:
  // The reason the turn must be degraded (answered fusion-only), or "" when it may run the
  // engines. Degraded when it waited more than options.max_queue_wait_ms behind other sessions,
  // or when lateness + expected turn time passes options.pose_deadline_ms. A turn that alone
  // takes more than half the deadline (a slow engine on an idle server) still runs until the
  // lateness itself passes half the deadline, so a slow engine is never locked out.
  std::string DegradeReason(const AdmissionOptions& options, double queue_wait_ms,
                            double lateness_ms) const;
  // At enqueue: the reason this keyframe's engine turn cannot meet the deadline, or "" when it
  // may be queued for the engines. `engine_backlog` engine turns (this server's, queued or
  // running) are ahead of it on `engine_lanes` lanes that run at once, so it waits about
  // (backlog - lanes + 1) / lanes expected turns before its own; the same lateness rule as
  // DegradeReason then applies to lateness + that wait. A keyframe refused here is answered
  // fusion-only at once (it never waits behind the engine turns), instead of reaching its
  // turn late and being degraded then.
  // `server`: every session's engine turns together. The turns ahead are other sessions', so
  // the wait counts the server's mean turn; this session's own turn is its expected time, or
  // the server's before it has run one (a session's first keyframes would otherwise all be
  // admitted, and a fleet starting together would queue seconds of engine turns).
  std::string PlanReason(const AdmissionOptions& options, double lateness_ms,
                         size_t engine_backlog, size_t engine_lanes,
                         const TurnBudget& server) const;
  // Records a turn that ran the engines.
  void AddEngineTurn(double took_ms);
  // Mean + 2 mean deviations of the turns so far; 0 before the first.
  double ExpectedMs() const { return known_ ? mean_ms_ + 2 * dev_ms_ : 0; }
  double MeanMs() const { return known_ ? mean_ms_ : 0; }
  bool known() const { return known_; }

 private:
  bool known_ = false;
  double mean_ms_ = 0, dev_ms_ = 0;
};

// A TurnBudget shared by every stream and call of a server (thread-safe).
class SharedTurnBudget {
 public:
  void AddEngineTurn(double took_ms) {
    std::lock_guard<std::mutex> lock(mutex_);
    budget_.AddEngineTurn(took_ms);
  }
  TurnBudget Snapshot() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return budget_;
  }

 private:
  mutable std::mutex mutex_;
  TurnBudget budget_;
};

// At most one log line per period for a class of events that a flood repeats (a refused call
// per request wrote 48 MB of log in 50 s): Allow() says whether to log now and how many were
// suppressed since the last line.
class LogThrottle {
 public:
  explicit LogThrottle(std::chrono::milliseconds period) : period_(period) {}
  bool Allow(uint64_t* suppressed);

 private:
  const std::chrono::milliseconds period_;
  std::mutex mutex_;
  std::chrono::steady_clock::time_point last_{};
  bool logged_ = false;
  uint64_t suppressed_ = 0;
};

// Session ids (store ids) that a live stream writes. A resume of a live session is refused
// until its stream is gone: one session, one writer.
class LiveSessions {
 public:
  // Claims `session_id`, waiting up to `wait` for a previous writer to release it: a client
  // that cancels its stream and resumes at once finds the old stream's last queued tasks still
  // finishing for a few milliseconds.
  bool TryClaim(int64_t session_id,
                std::chrono::milliseconds wait = std::chrono::milliseconds(0));
  void Release(int64_t session_id);

 private:
  std::mutex mutex_;
  std::condition_variable released_;
  std::set<int64_t> live_;
};

// Open Fly streams per client host ("ipv4:10.0.0.7:51234" -> "ipv4:10.0.0.7").
class PeerCounter {
 public:
  // Counts a stream of `peer` unless it has `limit` already (limit 0: no limit).
  bool TryAdd(const std::string& peer, int limit);
  void Remove(const std::string& peer);
  static std::string HostOf(const std::string& peer);

 private:
  std::mutex mutex_;
  std::map<std::string, int> open_;
};

// Calls CheckTimeouts on every registered stream every `period` on its own thread.
class StreamWatchdog {
 public:
  class Watched {
   public:
    virtual ~Watched() = default;
    virtual void CheckTimeouts(std::chrono::steady_clock::time_point now) = 0;
  };

  explicit StreamWatchdog(std::chrono::milliseconds period);
  ~StreamWatchdog();  // stops the thread
  void Add(std::weak_ptr<Watched> stream);

 private:
  void Loop();
  const std::chrono::milliseconds period_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<std::weak_ptr<Watched>> streams_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace geoloc
