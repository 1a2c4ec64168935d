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
                          bool bounded, bool heavy) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_ || (bounded && tasks_.size() >= max_queued_)) return false;
    tasks_.emplace(std::make_tuple(priority_class, key, next_seq_++), Task{std::move(task), heavy});
    if (heavy) ++heavy_queued_[priority_class];
  }
  // Every worker: the one woken must be able to take it (a worker held back by the heavy
  // limit cannot).
  cv_.notify_all();
  return true;
}

void ThreadPool::set_heavy_limit(size_t limit) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    heavy_limit_ = limit;
  }
  cv_.notify_all();
}

size_t ThreadPool::heavy_limit() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return heavy_limit_;
}

size_t ThreadPool::heavy_backlog(int max_class) const {
  std::lock_guard<std::mutex> lock(mutex_);
  size_t backlog = heavy_running_;
  for (const auto& [priority_class, queued] : heavy_queued_) {
    if (priority_class > max_class) break;
    backlog += queued;
  }
  return backlog;
}

ThreadPool::TaskMap::iterator ThreadPool::NextRunnableLocked() {
  // Below the limit any task starts (heavy_running_ <= running_ < limit). At the limit only a
  // light task does, on a worker beyond the limit, and only while a heavy task holds a worker:
  // without heavy work the pool runs `limit` tasks at once, as a pool of `limit` threads would.
  if (heavy_limit_ == 0 || running_ < heavy_limit_) return tasks_.begin();
  if (heavy_running_ == 0) return tasks_.end();
  return std::find_if(tasks_.begin(), tasks_.end(),
                      [](const auto& entry) { return !entry.second.heavy; });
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
  TaskMap dropped;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
    dropped.swap(tasks_);
    heavy_queued_.clear();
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
    Task task;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      TaskMap::iterator next;
      cv_.wait(lock, [this, &next] {
        next = NextRunnableLocked();
        return next != tasks_.end() || (stopping_ && tasks_.empty());
      });
      if (next == tasks_.end()) return;  // stopping and drained
      virtual_now_ = std::max(virtual_now_, std::get<1>(next->first));
      const int priority_class = std::get<0>(next->first);
      task = std::move(next->second);
      tasks_.erase(next);
      ++running_;
      if (task.heavy) {
        if (--heavy_queued_[priority_class] == 0) heavy_queued_.erase(priority_class);
        ++heavy_running_;
      }
    }
    task.run();
    const bool heavy = task.heavy;
    task.run = nullptr;  // release what the task held before the next wait
    bool limited = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      --running_;
      if (heavy) --heavy_running_;
      if (tasks_.empty() && running_ == 0) idle_cv_.notify_all();
      limited = heavy_limit_ > 0;
    }
    if (limited) cv_.notify_all();  // a worker held back by the limit may start a task now
  }
}

std::shared_ptr<SerialQueue> SerialQueue::Create(ThreadPool* pool, bool bounded) {
  return std::shared_ptr<SerialQueue>(new SerialQueue(pool, bounded));
}

bool SerialQueue::Submit(std::function<void()> task, int priority_class, bool heavy) {
  std::lock_guard<std::mutex> lock(mutex_);
  tasks_.push_back(Entry{priority_class, heavy, std::move(task)});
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
  return pool_->SubmitAt(tasks_.front().priority_class, turns_, [self] { self->RunOne(); },
                         bounded, tasks_.front().heavy);
}

size_t SerialQueue::pending() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return tasks_.size();
}

void SerialQueue::RunOne() {
  std::function<void()> task;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    task = std::move(tasks_.front().run);  // active_ implies a task is waiting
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
