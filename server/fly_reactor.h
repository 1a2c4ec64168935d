// The server side of one Fly stream (gRPC callback API). Reactor callbacks only move messages;
// every Session call runs on the session's SerialQueue in the worker pool, so keyframes are
// processed in order and reactor threads never block. Reads pause while a session has
// max_inflight_keyframes queued (backpressure); the stream finishes only after every queued
// keyframe was persisted and every update written.
#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <deque>
#include <memory>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "common/util/thread_pool.h"
#include "geoloc/v1/localization.grpc.pb.h"
#include "server/server_options.h"
#include "server/session.h"

namespace geoloc {

class FlyReactor : public grpc::ServerBidiReactor<v1::FlightMessage, v1::FlightUpdate>,
                   public std::enable_shared_from_this<FlyReactor> {
 public:
  // Creates a self-owned reactor (released in OnDone) and returns the pointer gRPC needs.
  static FlyReactor* Create(const MapContext* map, ThreadPool* pool, const ServerOptions& options,
                            std::atomic<int>* active_sessions);

  void OnReadDone(bool ok) override ABSL_LOCKS_EXCLUDED(mutex_);
  void OnWriteDone(bool ok) override ABSL_LOCKS_EXCLUDED(mutex_);
  void OnCancel() override ABSL_LOCKS_EXCLUDED(mutex_);
  void OnDone() override ABSL_LOCKS_EXCLUDED(mutex_);

 private:
  FlyReactor(const MapContext* map, ThreadPool* pool, const ServerOptions& options,
             std::atomic<int>* active_sessions);
  void Begin() ABSL_LOCKS_EXCLUDED(mutex_);
  void SubmitLocked(std::function<std::vector<v1::FlightUpdate>()> work)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  void EnqueueLocked(v1::FlightUpdate update) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  void FailLocked(const grpc::Status& status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  void ResumeReadingLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  void MaybeFinishLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  // Starts a full fusion optimization on the pool (outside the session's queue, so keyframes
  // keep flowing) when fixes arrived and none is running.
  void MaybeOptimizeLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);

  ThreadPool* pool_;
  const ServerOptions& options_;
  std::atomic<int>* active_sessions_;
  std::shared_ptr<SerialQueue> queue_;
  // Touched by tasks on queue_ (one at a time) and by the optimization task, whose Session calls
  // are thread-safe; the reactor reads its started()/ids only while no task runs for it.
  std::unique_ptr<Session> session_;

  absl::Mutex mutex_;
  std::shared_ptr<FlyReactor> self_ ABSL_GUARDED_BY(mutex_);  // keeps the reactor alive until OnDone
  // Read buffer: gRPC fills it between StartRead and OnReadDone, so it is only touched with
  // mutex_ held outside that window.
  v1::FlightMessage incoming_ ABSL_GUARDED_BY(mutex_);
  std::deque<v1::FlightUpdate> outbox_ ABSL_GUARDED_BY(mutex_);
  bool reading_ ABSL_GUARDED_BY(mutex_) = false;
  bool writing_ ABSL_GUARDED_BY(mutex_) = false;
  bool started_ ABSL_GUARDED_BY(mutex_) = false;       // SessionStart received
  bool end_received_ ABSL_GUARDED_BY(mutex_) = false;  // SessionEnd received or client half-closed
  bool cancelled_ ABSL_GUARDED_BY(mutex_) = false;
  bool finish_requested_ ABSL_GUARDED_BY(mutex_) = false;
  bool finished_ ABSL_GUARDED_BY(mutex_) = false;
  int inflight_ ABSL_GUARDED_BY(mutex_) = 0;           // tasks submitted, not yet done
  bool optimizing_ ABSL_GUARDED_BY(mutex_) = false;    // a full optimization is running
  grpc::Status final_status_ ABSL_GUARDED_BY(mutex_);
};

}  // namespace geoloc
