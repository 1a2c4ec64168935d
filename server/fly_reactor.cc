// FlyReactor: message dispatch, ordered work on the pool, serialized writes, clean finish.
#include "server/fly_reactor.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/logging.h"
#include "server/grpc_status.h"

namespace geoloc {

namespace {
// How long a refused client should wait before retrying (trailing metadata retry-after-ms): a
// session slot frees when a flight ends, typically seconds.
constexpr char kRetryAfterStreamMs[] = "5000";
// A keyframe due on its capture clock more than this after it was queued is ahead of real time.
constexpr double kAheadOfClockS = 0.25;
}  // namespace

FlyReactor* FlyReactor::Create(grpc::CallbackServerContext* context, const MapContext* map,
                               ThreadPool* pool, const ServerOptions& options,
                               ServingState* serving) {
  std::shared_ptr<FlyReactor> reactor(new FlyReactor(context, map, pool, options, serving));
  {
    absl::MutexLock lock(&reactor->mutex_);
    reactor->self_ = reactor;
  }
  reactor->Begin();
  return reactor.get();
}

FlyReactor::FlyReactor(grpc::CallbackServerContext* context, const MapContext* map,
                       ThreadPool* pool, const ServerOptions& options, ServingState* serving)
    : context_(context),
      pool_(pool),
      options_(options),
      serving_(serving),
      peer_(context->peer()),
      created_(std::chrono::steady_clock::now()),
      // Unbounded: this session bounds its own backlog (reads pause at max_inflight_keyframes),
      // so a flood of unary calls filling the pool queue cannot refuse its keyframes.
      ingest_queue_(SerialQueue::Create(
          serving->ingest_pool != nullptr ? serving->ingest_pool : pool, /*bounded=*/false)),
      queue_(SerialQueue::Create(pool, /*bounded=*/false)),
      map_has_engines_(!map->engines.empty()),
      session_(std::make_unique<Session>(
          map, SessionOptions{.allow_store_images = options.store_images,
                              .fusion = options.fusion,
                              .limits = options.limits,
                              .resume_ttl_s = options.admission.resume_ttl_s,
                              .serving = serving,
                              .geolocate_markers = options.geolocate_markers,
                              .markers = options.marker_session})) {}

void FlyReactor::RefuseLocked(const std::string& why) {
  ++serving_->metrics.streams_refused;
  if (uint64_t more = 0; serving_->stream_refusal_log.Allow(&more)) {
    LOG(WARNING) << "refused a Fly stream from " << peer_ << ": " << why << " (RESOURCE_EXHAUSTED)"
                 << (more > 0 ? absl::StrCat("; ", more, " more refused in the last period")
                              : std::string());
  }
  context_->AddTrailingMetadata("retry-after-ms", kRetryAfterStreamMs);
  FailLocked(grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                          absl::StrCat(why, "; retry after ", kRetryAfterStreamMs, " ms")));
}

void FlyReactor::Begin() {
  absl::MutexLock lock(&mutex_);
  last_activity_ = created_;
  auto identity = serving_->auth.Authenticate(*context_);
  if (!identity.ok()) {
    ++serving_->metrics.streams_refused;
    LOG(WARNING) << "refused a Fly stream from " << peer_ << ": " << identity.status().message();
    FailLocked(ToGrpcStatus(identity.status()));
    return;
  }
  identity_ = *identity;
  if (serving_->active_sessions.fetch_add(1) >= options_.max_sessions) {
    serving_->active_sessions.fetch_sub(1);
    RefuseLocked(absl::StrCat("server is at its limit of ", options_.max_sessions,
                              " concurrent sessions"));
    return;
  }
  if (!serving_->peers.TryAdd(peer_, options_.admission.max_streams_per_peer)) {
    serving_->active_sessions.fetch_sub(1);
    RefuseLocked(absl::StrCat("client address ", PeerCounter::HostOf(peer_), " has ",
                              options_.admission.max_streams_per_peer,
                              " Fly streams open already (admission.max_streams_per_peer)"));
    return;
  }
  counted_ = true;
  serving_->watchdog.Add(shared_from_this());
  reading_ = true;
  StartRead(&incoming_);
}

void FlyReactor::CheckTimeouts(std::chrono::steady_clock::time_point now) {
  absl::MutexLock lock(&mutex_);
  if (finish_requested_ || finished_) return;
  const double silent_s = std::chrono::duration<double>(now - last_activity_).count();
  if (!started_ && silent_s > options_.admission.start_timeout_s) {
    ++serving_->metrics.streams_timed_out;
    FailLocked(grpc::Status(
        grpc::StatusCode::DEADLINE_EXCEEDED,
        absl::StrFormat("no SessionStart within %.0f s of opening the stream "
                        "(admission.start_timeout_s)",
                        options_.admission.start_timeout_s)));
  } else if (started_ && inflight_ == 0 && silent_s > options_.admission.idle_timeout_s) {
    ++serving_->metrics.streams_timed_out;
    FailLocked(grpc::Status(
        grpc::StatusCode::DEADLINE_EXCEEDED,
        absl::StrFormat("session sent nothing for %.0f s (admission.idle_timeout_s); it stays "
                        "open in the store: resume it with its token",
                        options_.admission.idle_timeout_s)));
  }
}

void FlyReactor::OnReadDone(bool ok) {
  absl::MutexLock lock(&mutex_);
  reading_ = false;
  last_activity_ = std::chrono::steady_clock::now();
  if (finish_requested_) {
    MaybeFinishLocked();
    return;
  }
  if (!ok) {
    // Reads end without SessionEnd: the client half-closed early, or sent bytes that are not a
    // FlightMessage (gRPC reports both the same way). Queued work still completes; the session
    // stays open in the store, so it can be resumed with its token.
    end_received_ = true;
    FailLocked(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                            "Fly stream ended without SessionEnd: the client half-closed early "
                            "or sent a message that does not parse as geoloc.v1.FlightMessage"));
    return;
  }
  v1::FlightMessage message = std::move(incoming_);
  incoming_.Clear();
  switch (message.msg_case()) {
    case v1::FlightMessage::kStart:
      if (started_) {
        FailLocked(grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                "SessionStart sent twice on one stream"));
        return;
      }
      if (absl::Status s = CheckMayFlyAs(identity_, message.start().drone_id()); !s.ok()) {
        FailLocked(ToGrpcStatus(s));
        return;
      }
      started_ = true;
      SubmitLocked(ingest_queue_.get(), [this, start = std::move(*message.mutable_start())] {
        std::vector<v1::FlightUpdate> out;
        auto accepted = session_->Start(start);
        if (!accepted.ok()) {
          absl::MutexLock inner(&mutex_);
          FailLocked(ToGrpcStatus(accepted.status()));
          return out;
        }
        *out.emplace_back().mutable_accepted() = *accepted;
        return out;
      });
      break;
    case v1::FlightMessage::kKeyframe:
      if (!started_) {
        FailLocked(grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                "the first message of a Fly stream must be SessionStart"));
        return;
      }
      SubmitLocked(ingest_queue_.get(),
                   [this,
                    keyframe = std::make_shared<const v1::Keyframe>(
                        std::move(*message.mutable_keyframe())),
                    received_at = std::chrono::steady_clock::now()] {
                     IngestKeyframe(keyframe, received_at);
                     return std::vector<v1::FlightUpdate>{};
                   },
                   ingest_class_.load());
      break;
    case v1::FlightMessage::kEnd:
      end_received_ = true;
      finish_requested_ = true;
      final_status_ = grpc::Status::OK;
      // Through stage 1, so that it follows every keyframe read before it on stage 2 too.
      SubmitLocked(ingest_queue_.get(), [this] {
        absl::MutexLock lock(&mutex_);
        SubmitLocked(queue_.get(), [this] {
          // One last full optimization so the tail of the flight after the last scheduled
          // solve is smoothed too; its corrections go out before the stream finishes.
          std::vector<v1::FlightUpdate> updates;
          if (session_->started()) updates = session_->Optimize();
          if (absl::Status s = session_->End(); !s.ok()) {
            absl::MutexLock inner(&mutex_);
            final_status_ = ToGrpcStatus(s);
          }
          return updates;
        });
        return std::vector<v1::FlightUpdate>{};
      });
      MaybeFinishLocked();
      return;
    case v1::FlightMessage::MSG_NOT_SET:
      FailLocked(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                              "FlightMessage carries none of start, keyframe, end"));
      return;
  }
  ResumeReadingLocked();
}

void FlyReactor::IngestKeyframe(std::shared_ptr<const v1::Keyframe> keyframe,
                                std::chrono::steady_clock::time_point received_at) {
  if (!session_->started()) return;  // the start failed; the stream is finishing
  Session::IngestResult ingest = session_->IngestKeyframe(*keyframe);
  const double due_s =
      ingest.stored
          ? capture_clock_.Due(keyframe->timestamp_s(),
                               std::chrono::duration<double>(received_at.time_since_epoch()).count())
          : 0;
  const auto queued_at = std::chrono::steady_clock::now();
  // A keyframe that arrived ahead of its capture clock (a recording replayed faster than real
  // time) waits behind the real-time drones' turns (priority class 1); it is served first once
  // its time has come, so a replay never runs slower than real time because of them.
  const double ahead_s = due_s - std::chrono::duration<double>(queued_at.time_since_epoch()).count();
  const int priority_class = ingest.stored && ahead_s > kAheadOfClockS ? 1 : 0;
  if (ingest.stored) ingest_class_.store(priority_class);
  // Whether its engine turn can still make the deadline behind the engine turns queued ahead
  // of it (those of its priority class or before): if not, it is answered fusion-only on an
  // answer worker at once rather than degraded after waiting for an engine lane.
  const bool engines = ingest.stored && map_has_engines_ && keyframe->has_jpeg();
  std::string planned_degrade;
  if (engines) {
    const TurnBudget server = serving_->engine_turns.Snapshot();
    std::lock_guard<std::mutex> budget(budget_mutex_);
    // Class-1 engine turns run on the background lanes only (admission.reserved_engine_lanes
    // are kept for class 0).
    const size_t lanes = priority_class >= 1 ? std::min(pool_->heavy_limit(),
                                                        pool_->background_heavy_limit())
                                             : pool_->heavy_limit();
    planned_degrade = turn_budget_.PlanReason(options_.admission, -ahead_s * 1000,
                                              pool_->heavy_backlog(priority_class), lanes, server);
  }
  const bool heavy = engines && planned_degrade.empty();
  absl::MutexLock lock(&mutex_);
  for (v1::FlightUpdate& update : ingest.updates) EnqueueLocked(std::move(update));
  if (!ingest.stored) return;
  SubmitLocked(
      queue_.get(),
      [this, keyframe = std::move(keyframe), due_s, queued_at,
       planned_degrade = std::move(planned_degrade)] {
        return AnswerKeyframe(*keyframe, due_s, queued_at, planned_degrade);
      },
      priority_class, heavy);
}

std::vector<v1::FlightUpdate> FlyReactor::AnswerKeyframe(
    const v1::Keyframe& keyframe, double due_s, std::chrono::steady_clock::time_point queued_at,
    const std::string& planned_degrade) {
  const auto begin = std::chrono::steady_clock::now();
  // The wait for this turn: since the keyframe reached the head of its own session's queue
  // (queued, and the session's previous turn done), so a client that streams a recording flat
  // out waits behind its own backlog without being called overloaded; what counts is waiting
  // for the other sessions' turns.
  KeyframeTurn turn;
  turn.queue_wait_ms = MillisecondsSince(std::max(queued_at, last_task_end_));
  // Lateness against the capture clock: how long after it was due this turn starts.
  const double lateness_ms =
      (std::chrono::duration<double>(begin.time_since_epoch()).count() - due_s) * 1000;
  if (!planned_degrade.empty()) {
    turn.degrade_reason = planned_degrade;
  } else {
    std::lock_guard<std::mutex> budget(budget_mutex_);
    turn.degrade_reason =
        turn_budget_.DegradeReason(options_.admission, turn.queue_wait_ms, lateness_ms);
  }
  turn.degrade = !turn.degrade_reason.empty();
  std::vector<v1::FlightUpdate> updates = session_->AnswerKeyframe(keyframe, turn);
  if (!turn.degrade) {
    const double took_ms = MillisecondsSince(begin);
    serving_->engine_turns.AddEngineTurn(took_ms);
    std::lock_guard<std::mutex> budget(budget_mutex_);
    turn_budget_.AddEngineTurn(took_ms);
  }
  last_task_end_ = std::chrono::steady_clock::now();
  return updates;
}

void FlyReactor::SubmitLocked(SerialQueue* queue,
                              std::function<std::vector<v1::FlightUpdate>()> work,
                              int priority_class, bool heavy) {
  ++inflight_;
  auto self = shared_from_this();
  const bool queued = queue->Submit([self, work = std::move(work)] {
    std::vector<v1::FlightUpdate> updates = work();
    absl::MutexLock lock(&self->mutex_);
    --self->inflight_;
    for (auto& update : updates) self->EnqueueLocked(std::move(update));
    self->MaybeOptimizeLocked();
    self->ResumeReadingLocked();
    self->MaybeFinishLocked();
  }, priority_class, heavy);
  if (!queued) {  // only while the pool is stopping (the queue is unbounded)
    --inflight_;
    FailLocked(grpc::Status(grpc::StatusCode::UNAVAILABLE,
                            "server is shutting down; resume the session with its token"));
  }
}

void FlyReactor::MaybeOptimizeLocked() {
  if (optimizing_ || cancelled_ || !session_->started() || !session_->NeedsOptimize()) return;
  optimizing_ = true;
  ++inflight_;
  auto self = shared_from_this();
  const bool queued = pool_->TrySubmit([self] {
    std::vector<v1::FlightUpdate> updates = self->session_->Optimize();
    absl::MutexLock lock(&self->mutex_);
    --self->inflight_;
    self->optimizing_ = false;
    for (auto& update : updates) self->EnqueueLocked(std::move(update));
    self->MaybeOptimizeLocked();  // fixes that arrived meanwhile
    self->ResumeReadingLocked();
    self->MaybeFinishLocked();
  });
  if (!queued) {  // overloaded: the next keyframe retries
    GEOLOC_LOG_DEBUG << "session " << session_->public_id()
                     << ": pool full, full optimization deferred to the next keyframe";
    optimizing_ = false;
    --inflight_;
  }
}

void FlyReactor::EnqueueLocked(v1::FlightUpdate update) {
  if (cancelled_ || finished_) return;
  outbox_.push_back(std::move(update));
  if (!writing_) {
    writing_ = true;
    StartWrite(&outbox_.front());
  }
}

void FlyReactor::OnWriteDone(bool ok) {
  absl::MutexLock lock(&mutex_);
  writing_ = false;
  last_activity_ = std::chrono::steady_clock::now();
  if (!ok) {
    // The client is gone: nothing more can be delivered.
    outbox_.clear();
    cancelled_ = true;
    if (!finish_requested_) {
      finish_requested_ = true;
      final_status_ = grpc::Status(grpc::StatusCode::CANCELLED, "client stopped reading");
    }
  } else {
    outbox_.pop_front();
    if (!outbox_.empty() && !cancelled_) {
      writing_ = true;
      StartWrite(&outbox_.front());
    }
  }
  MaybeFinishLocked();
}

void FlyReactor::OnCancel() {
  absl::MutexLock lock(&mutex_);
  cancelled_ = true;
  if (!finish_requested_) {
    finish_requested_ = true;
    final_status_ = grpc::Status(grpc::StatusCode::CANCELLED, "stream cancelled");
  }
  MaybeFinishLocked();
}

void FlyReactor::FailLocked(const grpc::Status& status) {
  if (finish_requested_ && !final_status_.ok()) return;  // keep the first error
  finish_requested_ = true;
  final_status_ = status;
  MaybeFinishLocked();
}

void FlyReactor::ResumeReadingLocked() {
  if (reading_ || finish_requested_ || end_received_ || cancelled_) return;
  if (inflight_ >= options_.max_inflight_keyframes) return;  // a finishing task resumes us
  reading_ = true;
  StartRead(&incoming_);
}

void FlyReactor::MaybeFinishLocked() {
  if (!finish_requested_ || finished_ || writing_) return;
  // A live stream finishes once its queued keyframes are answered. A cancelled one finishes
  // now: nothing more can reach the client, and its queued tasks (which hold the reactor alive)
  // still persist what was read, or are dropped unacknowledged by a shutdown past its deadline.
  if (inflight_ > 0 && !cancelled_) return;
  if (!outbox_.empty() && !cancelled_) return;
  finished_ = true;
  // Session ids are read only while no task runs for this reactor (inflight_ == 0).
  const std::string who =
      inflight_ > 0 ? std::string("session with work still queued")
      : session_->started()
          ? absl::StrCat("drone \"", session_->drone_id(), "\" session ", session_->public_id())
          : std::string("no session started");
  if (final_status_.ok()) {
    LOG(INFO) << "Fly stream finished OK: " << who;
  } else {
    LOG(WARNING) << "Fly stream ended: " << who << ": "
                 << absl::StatusCodeToString(
                        static_cast<absl::StatusCode>(final_status_.error_code()))
                 << ": " << final_status_.error_message();
  }
  Finish(final_status_);
}

void FlyReactor::OnDone() {
  std::shared_ptr<FlyReactor> keep;
  {
    absl::MutexLock lock(&mutex_);
    if (counted_) {
      serving_->active_sessions.fetch_sub(1);
      serving_->peers.Remove(peer_);
      counted_ = false;
    }
    keep = std::move(self_);
  }
  // `keep` releases the last gRPC-side reference here; queued tasks may hold others.
}

}  // namespace geoloc
