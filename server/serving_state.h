// What every stream and call of one geoloc-server shares besides the map and the pool: the
// metrics, the one-writer-per-session registry, per-peer counts and the stream watchdog.
#pragma once

#include <atomic>
#include <chrono>

#include "server/admission.h"
#include "server/auth.h"
#include "server/server_stats.h"

namespace geoloc {
class ThreadPool;
}  // namespace geoloc

namespace geoloc {

struct ServingState {
  ServerMetrics metrics;
  LiveSessions live_sessions;
  PeerCounter peers;
  StreamWatchdog watchdog{std::chrono::milliseconds(250)};
  std::atomic<int> active_sessions{0};
  Authenticator auth;  // set once at start-up, read-only while serving
  // Where Fly streams validate, persist and ack keyframes ahead of the engines' turns (stage 1
  // of Session); null: both stages on the worker pool, one after the other.
  ThreadPool* ingest_pool = nullptr;
};

}  // namespace geoloc
