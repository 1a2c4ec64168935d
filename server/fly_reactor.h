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
#include <mutex>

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

  void OnReadDone(bool ok) override;
  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

 private:
  FlyReactor(const MapContext* map, ThreadPool* pool, const ServerOptions& options,
             std::atomic<int>* active_sessions);
  void Begin();
  // All below: mutex_ held.
  void SubmitLocked(std::function<std::vector<v1::FlightUpdate>()> work);
  void EnqueueLocked(v1::FlightUpdate update);
  void FailLocked(const grpc::Status& status);
  void ResumeReadingLocked();
  void MaybeFinishLocked();
  // Starts a full fusion optimization on the pool (outside the session's queue, so keyframes
  // keep flowing) when fixes arrived and none is running.
  void MaybeOptimizeLocked();

  ThreadPool* pool_;
  const ServerOptions& options_;
  std::atomic<int>* active_sessions_;
  std::shared_ptr<SerialQueue> queue_;
  std::unique_ptr<Session> session_;  // touched only by tasks on queue_
  std::shared_ptr<FlyReactor> self_;  // keeps the reactor alive until OnDone

  std::mutex mutex_;
  v1::FlightMessage incoming_;
  std::deque<v1::FlightUpdate> outbox_;
  bool reading_ = false;
  bool writing_ = false;
  bool started_ = false;       // SessionStart received
  bool end_received_ = false;  // SessionEnd received or client half-closed
  bool cancelled_ = false;
  bool finish_requested_ = false;
  bool finished_ = false;
  int inflight_ = 0;           // tasks submitted, not yet done
  bool optimizing_ = false;    // a full optimization is running
  grpc::Status final_status_;
};

}  // namespace geoloc
