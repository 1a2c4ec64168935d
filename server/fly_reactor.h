// The server side of one Fly stream (gRPC callback API). Reactor callbacks only move messages;
// every Session call runs on the session's SerialQueue in the worker pool, so keyframes are
// processed in order and reactor threads never block. Reads pause while a session has
// max_inflight_keyframes queued (backpressure); the stream finishes only after every queued
// keyframe was persisted and every update written.
//
// Admission: a stream is refused (RESOURCE_EXHAUSTED, trailing metadata retry-after-ms) beyond
// max_sessions or admission.max_streams_per_peer; the watchdog closes it (DEADLINE_EXCEEDED)
// when it sends no SessionStart within admission.start_timeout_s or nothing for
// admission.idle_timeout_s.
//
// Two stages per keyframe: stage 1 (validate, persist, ack) runs on the ingest pool
// (ServingState::ingest_pool), so an ack follows the store's commit within milliseconds however
// busy the workers are; stage 2 (fusion, engines, pose) runs on the worker pool, where sessions
// take turns one keyframe at a time (fair SerialQueue). A keyframe is answered fusion-only and
// marked degraded when it waited longer than admission.max_queue_wait_ms for its turn behind
// other sessions, or when its lateness against the session's capture clock plus the session's
// expected engine time passes admission.pose_deadline_ms. A keyframe that arrived ahead of its
// capture clock (a replay faster than real time) takes its turn behind real-time drones'.
#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <chrono>
#include <string>
#include <deque>
#include <memory>
#include <mutex>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "common/util/thread_pool.h"
#include "geoloc/v1/localization.grpc.pb.h"
#include "server/admission.h"
#include "server/server_options.h"
#include "server/serving_state.h"
#include "server/session.h"

namespace geoloc {

class FlyReactor : public grpc::ServerBidiReactor<v1::FlightMessage, v1::FlightUpdate>,
                   public StreamWatchdog::Watched,
                   public std::enable_shared_from_this<FlyReactor> {
 public:
  // Creates a self-owned reactor (released in OnDone) and returns the pointer gRPC needs.
  static FlyReactor* Create(grpc::CallbackServerContext* context, const MapContext* map,
                            ThreadPool* pool, const ServerOptions& options, ServingState* serving);

  void OnReadDone(bool ok) override ABSL_LOCKS_EXCLUDED(mutex_);
  void OnWriteDone(bool ok) override ABSL_LOCKS_EXCLUDED(mutex_);
  void OnCancel() override ABSL_LOCKS_EXCLUDED(mutex_);
  void OnDone() override ABSL_LOCKS_EXCLUDED(mutex_);
  // Watchdog: closes the stream when its start or idle timeout has passed.
  void CheckTimeouts(std::chrono::steady_clock::time_point now) override ABSL_LOCKS_EXCLUDED(mutex_);

 private:
  FlyReactor(grpc::CallbackServerContext* context, const MapContext* map, ThreadPool* pool,
             const ServerOptions& options, ServingState* serving);
  // Refuses the stream: RESOURCE_EXHAUSTED with a retry-after-ms hint.
  void RefuseLocked(const std::string& why) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  void Begin() ABSL_LOCKS_EXCLUDED(mutex_);
  // Runs `work` on `queue` (in `priority_class`, see SerialQueue) and sends the updates it
  // returns.
  // `heavy`: the turn runs the engines (it counts against the pool's engine lanes).
  void SubmitLocked(SerialQueue* queue, std::function<std::vector<v1::FlightUpdate>()> work,
                    int priority_class = 0, bool heavy = false)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  // Stage 1 of a keyframe (on ingest_queue_): persists and acks it, then queues stage 2.
  void IngestKeyframe(std::shared_ptr<const v1::Keyframe> keyframe,
                      std::chrono::steady_clock::time_point received_at);
  // Stage 2 (on queue_): the turn's degrade decision, then Session::AnswerKeyframe.
  // `planned_degrade`: why stage 1 already decided to answer it fusion-only ("" if it did not).
  std::vector<v1::FlightUpdate> AnswerKeyframe(const v1::Keyframe& keyframe, double due_s,
                                               std::chrono::steady_clock::time_point queued_at,
                                               const std::string& planned_degrade);
  void EnqueueLocked(v1::FlightUpdate update) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  void FailLocked(const grpc::Status& status) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  void ResumeReadingLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  void MaybeFinishLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  // Starts a full fusion optimization on the pool (outside the session's queue, so keyframes
  // keep flowing) when fixes arrived and none is running.
  void MaybeOptimizeLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);

  grpc::CallbackServerContext* context_;
  ThreadPool* pool_;
  const ServerOptions& options_;
  ServingState* serving_;
  const std::string peer_;
  // Counted in serving_->peers and active_sessions (Begin admitted it); undone in OnDone.
  bool counted_ ABSL_GUARDED_BY(mutex_) = false;
  Identity identity_ ABSL_GUARDED_BY(mutex_);  // who opened the stream (auth), set in Begin
  const std::chrono::steady_clock::time_point created_;
  std::shared_ptr<SerialQueue> ingest_queue_;  // SessionStart and stage 1 of each keyframe
  std::shared_ptr<SerialQueue> queue_;         // stage 2 of each keyframe, SessionEnd
  // Touched only by ingest_queue_'s tasks, which run one at a time.
  CaptureClock capture_clock_;
  // The priority class of this session's last keyframe (1: ahead of its capture clock, a
  // replay): its next keyframes' stage 1 takes that class on the ingest pool, so a real-time
  // drone's acks never wait behind the ingest turns of sessions replaying flat out.
  std::atomic<int> ingest_class_{0};
  // Touched only by queue_'s tasks, which run one at a time: when the previous one finished,
  // and the session's engine turn time.
  std::chrono::steady_clock::time_point last_task_end_;
  // The session's engine turn time: learnt on queue_, read at enqueue by stage 1 too.
  std::mutex budget_mutex_;
  TurnBudget turn_budget_;  // guarded by budget_mutex_
  const bool map_has_engines_;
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
  // Last message read or answer written: what the idle timeout measures.
  std::chrono::steady_clock::time_point last_activity_ ABSL_GUARDED_BY(mutex_);
  bool optimizing_ ABSL_GUARDED_BY(mutex_) = false;    // a full optimization is running
  grpc::Status final_status_ ABSL_GUARDED_BY(mutex_);
};

}  // namespace geoloc
