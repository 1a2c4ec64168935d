// A bounded worker pool plus per-key serial queues (strands). The server runs all heavy work
// (decode, registration, fusion, persistence) here, never on gRPC reactor threads; a session's
// keyframes go through one SerialQueue so they are processed in order.
//
// Fairness: a SerialQueue runs ONE task per turn and then queues its next turn, so busy queues
// take turns (round-robin) instead of one holding a worker while it stays non-empty (with 2
// workers, 2 flat-out sessions used to starve 48 others). Each queue counts its turns (its
// virtual time), floored at the pool's virtual time whenever a turn is queued, so a queue that
// was idle or starved joins the current round and never runs a burst of saved-up turns.
// Priority classes come first: a waiting turn of class 0 always runs before one of class 1
// (the server puts keyframes that arrived ahead of their capture clock, i.e. a recording
// replayed faster than real time, in class 1, behind real-time drones). Round-robin by turns,
// not by worker time: measured with 50 flat-out sessions beside a 1 Hz drone, charging worker
// time pushed the drone (whose turns run the engines) behind the others' cheap degraded turns.
// Plain tasks (Submit / TrySubmit) are class 0 at the pool's current virtual time.
// Heavy tasks: a pool may set a limit L (set_heavy_limit) below its thread count: then at most
// L tasks run at once, as in a pool of L threads, except that while a task marked heavy holds a
// worker, light tasks may also start on the threads beyond L (heavy ones never do). The server
// marks engine turns heavy and gives the pool admission.answer_threads threads beyond
// worker_threads, so a cheap (fusion-only) answer never waits behind engine turns for a free
// worker, and a server without engine work still runs worker_threads tasks at once. A heavy
// task starts whenever fewer than L heavy ones run and a worker is free (light tasks running
// do not hold its lane).
// Background heavy tasks (priority class >= 1: replays, LocalizeFrame): with a reserve R
// (set_heavy_reserved), at most max(1, L - R) of them run at once, whether class-0 work is
// queued or not, so R engine lanes are always free for a class-0 turn when it arrives: a
// real-time keyframe's engine turn never waits for a long background turn to end (with L = 2,
// R = 1: background heavy work holds at most one lane). With set_background_nice(n) a worker
// runs a background heavy task at OS nice n (Linux, per thread), its own nice restored after,
// so a real-time turn also gets the cores first.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <map>
#include <tuple>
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

  // For SerialQueue: queues `task` in `priority_class` (0 first) at virtual time `key`
  // (smaller first, ties in submission order); `bounded` refuses beyond max_queued as
  // TrySubmit does.
  // `heavy`: counts against the heavy limit.
  bool SubmitAt(int priority_class, double key, std::function<void()> task, bool bounded,
                bool heavy = false);
  // The largest key of a task started so far (non-decreasing).
  double virtual_now() const;
  // At most `limit` tasks run at once, plus light ones beyond it while a heavy one runs (see
  // above); 0: no limit, the default.
  void set_heavy_limit(size_t limit);
  size_t heavy_limit() const;
  // Heavy tasks running plus those queued in priority classes up to `max_class`.
  size_t heavy_backlog(int max_class = std::numeric_limits<int>::max()) const;
  // Heavy lanes kept for priority class 0 (see above); 0, the default: none.
  void set_heavy_reserved(size_t reserved);
  // How many background (class >= 1) heavy tasks may run at once: max(1, limit - reserved),
  // or no bound (SIZE_MAX) without a heavy limit.
  size_t background_heavy_limit() const;
  // Runs background heavy tasks at OS nice `nice` (1..19; 0: off, the default). Returns false
  // and leaves it off when this process cannot set a thread's nice value and restore it
  // (lowering a nice value back needs CAP_SYS_NICE or RLIMIT_NICE, e.g. ulimit -e 20), or on
  // systems without per-thread nice values (not Linux).
  bool set_background_nice(int nice);
  int background_nice() const;
  // Background heavy tasks running now (for tests and stats).
  size_t background_heavy_running() const;

 private:
  struct Task {
    std::function<void()> run;
    bool heavy = false;
  };
  size_t BackgroundHeavyLimitLocked() const;
  using TaskMap = std::map<std::tuple<int, double, uint64_t>, Task>;
  void WorkerLoop();
  // The first task a worker may start now (tasks_.end() when only capped heavy ones wait).
  TaskMap::iterator NextRunnableLocked();
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::condition_variable idle_cv_;
  // (priority class, virtual time, submission number) -> task.
  TaskMap tasks_;
  size_t heavy_limit_ = 0, heavy_running_ = 0;
  size_t heavy_reserved_ = 0, background_heavy_running_ = 0;
  int background_nice_ = 0;
  std::map<int, size_t> heavy_queued_;  // priority class -> heavy tasks waiting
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
  // stopping). The queue's turn takes the priority class of the task at its head.
  // `heavy`: the turn counts against the pool's heavy limit.
  bool Submit(std::function<void()> task, int priority_class = 0, bool heavy = false);
  // Tasks accepted and not yet started.
  size_t pending() const;

 private:
  SerialQueue(ThreadPool* pool, bool bounded) : pool_(pool), bounded_(bounded) {}
  // Runs one task, counts the turn, then queues the next turn if more are waiting.
  void RunOne();
  // Queues the turn of the task at the head (mutex_ held).
  bool QueueTurnLocked(bool bounded);
  ThreadPool* pool_;
  const bool bounded_;
  mutable std::mutex mutex_;
  struct Entry {
    int priority_class = 0;
    bool heavy = false;
    std::function<void()> run;
  };
  std::deque<Entry> tasks_;
  bool active_ = false;  // a turn is queued or running
  double turns_ = 0;     // virtual time: turns taken, floored at the pool's when queued
};

}  // namespace geoloc
