// ThreadPool and SerialQueue implementation.
#include "common/util/thread_pool.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <utility>

#ifdef __linux__
#include <sys/resource.h>
#include <unistd.h>
#endif

namespace geoloc {
namespace {

// Per-thread nice values: Linux keeps one per thread (PRIO_PROCESS with a thread id).
#ifdef __linux__
bool GetThreadNice(int* nice) {
  errno = 0;
  const int value = getpriority(PRIO_PROCESS, static_cast<id_t>(gettid()));
  if (value == -1 && errno != 0) return false;
  *nice = value;
  return true;
}
bool SetThreadNice(int nice) {
  return setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), nice) == 0;
}
#else
bool GetThreadNice(int*) { return false; }
bool SetThreadNice(int) { return false; }
#endif

}  // namespace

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

void ThreadPool::set_heavy_reserved(size_t reserved) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    heavy_reserved_ = reserved;
  }
  cv_.notify_all();
}

size_t ThreadPool::BackgroundHeavyLimitLocked() const {
  if (heavy_limit_ == 0) return std::numeric_limits<size_t>::max();
  return heavy_limit_ > heavy_reserved_ ? heavy_limit_ - heavy_reserved_ : 1;
}

size_t ThreadPool::background_heavy_limit() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return BackgroundHeavyLimitLocked();
}

size_t ThreadPool::background_heavy_running() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return background_heavy_running_;
}

bool ThreadPool::set_background_nice(int nice) {
  bool ok = nice == 0;
  if (nice > 0 && nice < 20) {
    // Probe on a thread of its own: raise its nice value and lower it back, as a worker would.
    std::thread probe([nice, &ok] {
      int own = 0;
      ok = GetThreadNice(&own) && own < nice && SetThreadNice(nice) && SetThreadNice(own);
    });
    probe.join();
  }
  std::lock_guard<std::mutex> lock(mutex_);
  background_nice_ = ok ? nice : 0;
  return ok;
}

int ThreadPool::background_nice() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return background_nice_;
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
  if (heavy_limit_ == 0) return tasks_.begin();
  // A light task starts below the limit, and beyond it (on a worker past the limit) only while
  // a heavy task holds a worker: without heavy work the pool runs `limit` tasks at once, as a
  // pool of `limit` threads would. A heavy task starts while fewer than `limit` heavy ones run
  // (light ones do not hold its lane), a background one (class >= 1) only while fewer than
  // the background limit of them run: the reserved lanes stay free for class 0.
  const bool light_may_start = running_ < heavy_limit_ || heavy_running_ > 0;
  const bool heavy_may_start = heavy_running_ < heavy_limit_;
  const bool background_may_start =
      heavy_may_start && background_heavy_running_ < BackgroundHeavyLimitLocked();
  if (!light_may_start && !heavy_may_start) return tasks_.end();
  return std::find_if(tasks_.begin(), tasks_.end(), [&](const auto& entry) {
    if (!entry.second.heavy) return light_may_start;
    return std::get<0>(entry.first) >= 1 ? background_may_start : heavy_may_start;
  });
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
  int own_nice = 0;
  const bool knows_nice = GetThreadNice(&own_nice);
  for (;;) {
    Task task;
    bool background = false;
    int nice = 0;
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
        background = priority_class >= 1;
        if (background) ++background_heavy_running_;
      }
      nice = background && knows_nice ? background_nice_ : 0;
    }
    // A background engine turn runs at a lower OS priority, so real-time turns get the cores
    // first; the worker's own priority comes back before its next task (set_background_nice
    // checked that it can).
    const bool reniced = nice > own_nice && SetThreadNice(nice);
    task.run();
    if (reniced) SetThreadNice(own_nice);
    const bool heavy = task.heavy;
    task.run = nullptr;  // release what the task held before the next wait
    bool limited = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      --running_;
      if (heavy) --heavy_running_;
      if (background) --background_heavy_running_;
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
