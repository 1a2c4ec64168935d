// A bounded worker pool plus per-key serial queues (strands). The server runs all heavy work
// (decode, registration, fusion, persistence) here, never on gRPC reactor threads; a session's
// keyframes go through one SerialQueue so they are processed in order.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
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
  // Blocks until every queued and running task has finished.
  void WaitIdle();
  // Stops accepting work, finishes what is queued, joins the workers. Idempotent.
  void Shutdown();
  size_t num_threads() const { return workers_.size(); }
  size_t queued() const;

 private:
  void WorkerLoop();
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::condition_variable idle_cv_;
  std::deque<std::function<void()>> tasks_;
  std::vector<std::thread> workers_;
  size_t max_queued_;
  size_t running_ = 0;
  bool stopping_ = false;
};

// Runs submitted tasks one at a time, in submission order, on a ThreadPool. Tasks of
// different SerialQueues run concurrently. The pool must outlive the queue's tasks.
class SerialQueue : public std::enable_shared_from_this<SerialQueue> {
 public:
  static std::shared_ptr<SerialQueue> Create(ThreadPool* pool);
  // Queues a task behind this queue's earlier tasks; false when the pool refuses (overload).
  bool Submit(std::function<void()> task);
  // Tasks accepted and not yet started.
  size_t pending() const;

 private:
  explicit SerialQueue(ThreadPool* pool) : pool_(pool) {}
  void RunNext();
  ThreadPool* pool_;
  mutable std::mutex mutex_;
  std::deque<std::function<void()>> tasks_;
  bool active_ = false;
};

}  // namespace geoloc
