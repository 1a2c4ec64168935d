// What every stream and call of one geoloc-server shares besides the map and the pool: the
// metrics, the one-writer-per-session registry, per-peer counts and the stream watchdog.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <vector>

#include "common/util/thread_pool.h"
#include "server/admission.h"
#include "server/auth.h"
#include "server/server_stats.h"

namespace geoloc {

struct ServingState {
  ServerMetrics metrics;
  LiveSessions live_sessions;
  PeerCounter peers;
  StreamWatchdog watchdog{std::chrono::milliseconds(250)};
  std::atomic<int> active_sessions{0};
  // Every engine turn's time (keyframes and LocalizeFrame): the wait a queued one faces.
  SharedTurnBudget engine_turns;
  Authenticator auth;  // set once at start-up, read-only while serving
  // Where Fly streams validate, persist and ack keyframes ahead of the engines' turns (stage 1
  // of Session); null: both stages on the worker pool, one after the other.
  ThreadPool* ingest_pool = nullptr;
  // Unary calls (LocalizeFrame, map calls) run on these serial lanes of the worker pool, taken
  // in turn: all unary work together is scheduled like max(1, workers - 1) sessions, so a flood
  // of calls takes fair turns beside the Fly sessions instead of filling the pool ahead of them.
  // Empty: straight onto the pool.
  std::vector<std::shared_ptr<SerialQueue>> unary_lanes;
  std::atomic<uint64_t> next_unary_lane{0};
  // One WARNING per second at most for refused unary calls / refused streams.
  LogThrottle unary_refusal_log{std::chrono::seconds(1)};
  LogThrottle stream_refusal_log{std::chrono::seconds(1)};
};

}  // namespace geoloc
