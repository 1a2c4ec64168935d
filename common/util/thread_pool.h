// A bounded worker pool plus per-key serial queues (strands). The server runs all heavy work
// (decode, registration, fusion, persistence) here, never on gRPC reactor threads; a session's
// keyframes go through one SerialQueue so they are processed in order.
//
// Fairness: a SerialQueue runs ONE task per turn and then queues its next turn, so busy queues
// take turns instead of one holding a worker while it stays non-empty (with 2 workers, 2
// flat-out sessions used to starve 48 others). Turns are ordered by how much worker time each
// queue has used (start-time fair queuing): the waiting turn of the queue with the least used
// time runs first, and a queue that becomes busy again starts at the pool's current virtual time
// (no credit hoarded while idle). A 1 Hz drone that uses a few per cent of a worker therefore
// goes ahead of flat-out sessions instead of waiting a whole round behind them. Plain tasks
// (Submit / TrySubmit) are queued at the current virtual time, ahead of queues that used more.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace geoloc {

class ThreadPool {
 public:
  // `num_threads` workers; at most `max_queued` tasks waiting (TrySubmit refuses beyond).
  ThreadPool(size_t num_threads, size_t max_queued);
  ~ThreadPool();  // drains queued tasks, then joins
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  // Queues a task; false (task not queued) when the queue is full or the pool is stopping.
  bool TrySubmit(std::function<void()> task);
  // Queues a task whatever the queue length (false only when stopping): for producers that
  // bound their own work (a SerialQueue's next turn, a session's reads paused by backpressure),
  // so an admitted task is never refused by someone else's flood.
  bool Submit(std::function<void()> task);
  // Blocks until every queued and running task has finished.
  void WaitIdle();
  // As WaitIdle, for at most `timeout`; false when work was still left.
  bool WaitIdleFor(std::chrono::milliseconds timeout);
  // Stops accepting work, finishes what is queued, joins the workers. Idempotent.
  void Shutdown();
  // Stops accepting work, lets running tasks finish, drops the tasks not yet started (returns
  // how many), joins the workers: for a shutdown past its deadline. SerialQueue turns that were
  // dropped leave their remaining tasks unrun.
  size_t ShutdownNow();
  size_t num_threads() const { return workers_.size(); }
  size_t queued() const;

  // For SerialQueue: queues `task` at virtual time `key` (smaller runs first, ties in
  // submission order); `bounded` refuses beyond max_queued as TrySubmit does.
  bool SubmitAt(double key, std::function<void()> task, bool bounded);
  // The key of the latest task started (non-decreasing): where a newly busy queue starts.
  double virtual_now() const;

 private:
  void WorkerLoop();
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::condition_variable idle_cv_;
  // (virtual time, submission number) -> task.
  std::map<std::pair<double, uint64_t>, std::function<void()>> tasks_;
  uint64_t next_seq_ = 0;
  double virtual_now_ = 0;
  std::vector<std::thread> workers_;
  size_t max_queued_;
  size_t running_ = 0;
  bool stopping_ = false;
};

// Runs submitted tasks one at a time, in submission order, on a ThreadPool. Tasks of
// different SerialQueues run concurrently. The pool must outlive the queue's tasks.
class SerialQueue : public std::enable_shared_from_this<SerialQueue> {
 public:
  // `bounded`: a turn is queued with TrySubmit (refused when the pool queue is full). Unbounded
  // queues use Submit: for producers that bound their own backlog (a Fly session pauses reads at
  // max_inflight_keyframes), so a unary flood filling the pool cannot refuse a session's work.
  static std::shared_ptr<SerialQueue> Create(ThreadPool* pool, bool bounded = true);
  // Queues a task behind this queue's earlier tasks; false when the pool refuses (overload, or
  // stopping).
  bool Submit(std::function<void()> task);
  // Tasks accepted and not yet started.
  size_t pending() const;

 private:
  SerialQueue(ThreadPool* pool, bool bounded) : pool_(pool), bounded_(bounded) {}
  // Runs one task, adds its run time to used_s_, then queues the next turn if more are waiting.
  void RunOne();
  ThreadPool* pool_;
  const bool bounded_;
  mutable std::mutex mutex_;
  std::deque<std::function<void()>> tasks_;
  bool active_ = false;  // a turn is queued or running
  double used_s_ = 0;    // virtual time: worker seconds used, floored at activation
};

}  // namespace geoloc
