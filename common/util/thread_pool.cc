// ThreadPool and SerialQueue implementation.
#include "common/util/thread_pool.h"

#include <algorithm>
#include <chrono>
#include <utility>

namespace geoloc {

ThreadPool::ThreadPool(size_t num_threads, size_t max_queued)
    : max_queued_(max_queued == 0 ? 1 : max_queued) {
  if (num_threads == 0) num_threads = 1;
  workers_.reserve(num_threads);
  for (size_t i = 0; i < num_threads; ++i) workers_.emplace_back([this] { WorkerLoop(); });
}

ThreadPool::~ThreadPool() { Shutdown(); }

bool ThreadPool::SubmitAt(int priority_class, double key, std::function<void()> task,
                          bool bounded) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_ || (bounded && tasks_.size() >= max_queued_)) return false;
    tasks_.emplace(std::make_tuple(priority_class, key, next_seq_++), std::move(task));
  }
  cv_.notify_one();
  return true;
}

double ThreadPool::virtual_now() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return virtual_now_;
}

bool ThreadPool::Submit(std::function<void()> task) {
  return SubmitAt(0, virtual_now(), std::move(task), /*bounded=*/false);
}

bool ThreadPool::TrySubmit(std::function<void()> task) {
  return SubmitAt(0, virtual_now(), std::move(task), /*bounded=*/true);
}

void ThreadPool::WaitIdle() {
  std::unique_lock<std::mutex> lock(mutex_);
  idle_cv_.wait(lock, [this] { return tasks_.empty() && running_ == 0; });
}

void ThreadPool::Shutdown() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_ && workers_.empty()) return;
    stopping_ = true;
  }
  cv_.notify_all();
  for (auto& worker : workers_) {
    if (worker.joinable()) worker.join();
  }
  workers_.clear();
}

bool ThreadPool::WaitIdleFor(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(mutex_);
  return idle_cv_.wait_for(lock, timeout, [this] { return tasks_.empty() && running_ == 0; });
}

size_t ThreadPool::ShutdownNow() {
  std::map<std::tuple<int, double, uint64_t>, std::function<void()>> dropped;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
    dropped.swap(tasks_);
  }
  cv_.notify_all();
  for (auto& worker : workers_) {
    if (worker.joinable()) worker.join();
  }
  workers_.clear();
  return dropped.size();  // destroyed here, outside the lock (they may hold shared state)
}

size_t ThreadPool::queued() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return tasks_.size();
}

void ThreadPool::WorkerLoop() {
  for (;;) {
    std::function<void()> task;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [this] { return stopping_ || !tasks_.empty(); });
      if (tasks_.empty()) return;  // stopping and drained
      auto first = tasks_.begin();
      virtual_now_ = std::max(virtual_now_, std::get<1>(first->first));
      task = std::move(first->second);
      tasks_.erase(first);
      ++running_;
    }
    task();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      --running_;
      if (tasks_.empty() && running_ == 0) idle_cv_.notify_all();
    }
  }
}

std::shared_ptr<SerialQueue> SerialQueue::Create(ThreadPool* pool, bool bounded) {
  return std::shared_ptr<SerialQueue>(new SerialQueue(pool, bounded));
}

bool SerialQueue::Submit(std::function<void()> task, int priority_class) {
  std::lock_guard<std::mutex> lock(mutex_);
  tasks_.emplace_back(priority_class, std::move(task));
  if (active_) return true;
  if (!QueueTurnLocked(bounded_)) {
    tasks_.pop_back();
    return false;
  }
  active_ = true;
  return true;
}

bool SerialQueue::QueueTurnLocked(bool bounded) {
  // Join the current round: a queue that was idle or starved saves up no turns.
  turns_ = std::max(turns_, pool_->virtual_now());
  auto self = shared_from_this();
  return pool_->SubmitAt(tasks_.front().first, turns_, [self] { self->RunOne(); }, bounded);
}

size_t SerialQueue::pending() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return tasks_.size();
}

void SerialQueue::RunOne() {
  std::function<void()> task;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    task = std::move(tasks_.front().second);  // active_ implies a task is waiting
    tasks_.pop_front();
  }
  task();
  std::lock_guard<std::mutex> lock(mutex_);
  turns_ += 1;
  if (tasks_.empty()) {
    active_ = false;
    return;
  }
  // The next turn waits behind the other queues' turns of this round. Unbounded: these tasks
  // were admitted already. It fails only when the pool is stopping (ShutdownNow), which drops
  // them.
  if (!QueueTurnLocked(/*bounded=*/false)) active_ = false;
}

}  // namespace geoloc
