// ThreadPool bounds and SerialQueue ordering.
#include "common/util/thread_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <algorithm>
#include <limits>
#include <functional>
#include <future>
#include <mutex>
#include <thread>
#include <vector>

#ifdef __linux__
#include <sys/resource.h>
#include <unistd.h>
#endif

namespace geoloc {
namespace {

TEST(ThreadPool, RunsEveryTaskAndRefusesWhenFull) {
  ThreadPool pool(2, 4);
  std::promise<void> gate;
  std::shared_future<void> open = gate.get_future().share();
  std::atomic<int> done{0};
  // Two tasks block both workers, four fill the queue, the seventh is refused.
  int accepted = 0;
  for (int i = 0; i < 7; ++i) {
    if (pool.TrySubmit([open, &done] { open.wait(); ++done; })) ++accepted;
    if (i < 2) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_EQ(accepted, 6);
  gate.set_value();
  pool.WaitIdle();
  EXPECT_EQ(done.load(), 6);
  pool.Shutdown();
  EXPECT_FALSE(pool.TrySubmit([] {}));
}

TEST(SerialQueue, KeepsOrderPerQueueAcrossWorkers) {
  ThreadPool pool(4, 10000);
  auto a = SerialQueue::Create(&pool);
  auto b = SerialQueue::Create(&pool);
  std::vector<int> seen_a, seen_b;
  std::atomic<int> concurrent_a{0};
  bool overlap = false;
  for (int i = 0; i < 500; ++i) {
    ASSERT_TRUE(a->Submit([&, i] {
      if (++concurrent_a > 1) overlap = true;
      seen_a.push_back(i);
      --concurrent_a;
    }));
    ASSERT_TRUE(b->Submit([&, i] { seen_b.push_back(i); }));
  }
  pool.WaitIdle();
  ASSERT_EQ(seen_a.size(), 500u);
  ASSERT_EQ(seen_b.size(), 500u);
  for (int i = 0; i < 500; ++i) {
    EXPECT_EQ(seen_a[i], i);
    EXPECT_EQ(seen_b[i], i);
  }
  EXPECT_FALSE(overlap);
}

// A queue with a long backlog takes turns with one that arrives later: with a single worker the
// late queue's task runs after at most one more task of the busy queue, not after all 200.
TEST(SerialQueue, BusyQueuesTakeTurns) {
  ThreadPool pool(1, 10000);
  auto busy = SerialQueue::Create(&pool);
  auto late = SerialQueue::Create(&pool);
  std::promise<void> gate;
  std::shared_future<void> open = gate.get_future().share();
  std::mutex mutex;
  std::vector<char> order;
  ASSERT_TRUE(busy->Submit([open] { open.wait(); }));  // holds the worker while we queue
  for (int i = 0; i < 200; ++i) {
    ASSERT_TRUE(busy->Submit([&] {
      std::lock_guard<std::mutex> lock(mutex);
      order.push_back('b');
    }));
  }
  ASSERT_TRUE(late->Submit([&] {
    std::lock_guard<std::mutex> lock(mutex);
    order.push_back('L');
  }));
  gate.set_value();
  pool.WaitIdle();
  ASSERT_EQ(order.size(), 201u);
  const auto at = std::find(order.begin(), order.end(), 'L') - order.begin();
  EXPECT_LE(at, 1) << "the late queue waited for " << at << " tasks of the busy one";
}

// Priority classes: with one worker, 5 flat-out queues in class 1 (20 ms tasks) and a light
// class-0 queue that submits one 1 ms task every 30 ms: each light task waits at most for the
// turn already running (not a round of 5), and the class-1 queues share the rest evenly.
TEST(SerialQueue, ClassZeroGoesAheadAndClassOneSharesTheRest) {
  ThreadPool pool(1, 10000);
  constexpr int kHeavy = 5;
  std::vector<std::shared_ptr<SerialQueue>> heavy;
  std::vector<std::atomic<int>> heavy_runs(kHeavy);
  std::atomic<bool> stop{false};
  std::function<void(int)> feed = [&](int q) {
    heavy[q]->Submit(
        [&, q] {
          std::this_thread::sleep_for(std::chrono::milliseconds(20));
          ++heavy_runs[q];
          if (!stop.load()) feed(q);  // always one more queued: flat out
        },
        /*priority_class=*/1);
  };
  for (int q = 0; q < kHeavy; ++q) heavy.push_back(SerialQueue::Create(&pool, false));
  for (int q = 0; q < kHeavy; ++q) feed(q);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the heavy ones are running
  auto light = SerialQueue::Create(&pool, false);
  std::vector<double> waits_ms;
  std::mutex mutex;
  for (int i = 0; i < 20; ++i) {
    const auto submitted = std::chrono::steady_clock::now();
    std::promise<void> done;
    auto finished = done.get_future();
    light->Submit([&, submitted] {
      const double waited = std::chrono::duration<double, std::milli>(
                                std::chrono::steady_clock::now() - submitted).count();
      {
        std::lock_guard<std::mutex> lock(mutex);
        waits_ms.push_back(waited);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
      done.set_value();
    });
    finished.wait();
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
  }
  stop = true;
  pool.WaitIdle();
  std::sort(waits_ms.begin(), waits_ms.end());
  // In one class it would wait behind up to 5 heavy turns (100 ms); ahead of them, behind the
  // one running (20 ms). 60 ms leaves room for a loaded machine.
  EXPECT_LT(waits_ms[waits_ms.size() - 2], 60) << "second-worst wait of the light queue";
  int fewest = heavy_runs[0], most = heavy_runs[0];
  for (const auto& r : heavy_runs) {
    fewest = std::min(fewest, r.load());
    most = std::max(most, r.load());
  }
  EXPECT_LE(most - fewest, 2) << "the class-1 queues shared the worker unevenly";
}

// A queue starved in class 1 (it ran no turn while class 0 kept the worker) joins the current
// round when it is served again: it does not run a burst of saved-up turns ahead of a queue
// that kept taking turns.
TEST(SerialQueue, AStarvedQueueJoinsTheRoundWithoutABurst) {
  ThreadPool pool(1, 10000);
  auto steady = SerialQueue::Create(&pool, false);
  auto starved = SerialQueue::Create(&pool, false);
  std::mutex mutex;
  std::vector<char> order;
  auto note = [&](char c) {
    std::lock_guard<std::mutex> lock(mutex);
    order.push_back(c);
  };
  std::promise<void> gate;
  std::shared_future<void> open = gate.get_future().share();
  ASSERT_TRUE(steady->Submit([open] { open.wait(); }));  // holds the worker while we queue
  for (int i = 0; i < 50; ++i) ASSERT_TRUE(steady->Submit([&] { note('s'); }));
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(starved->Submit([&] { note('x'); }));
  gate.set_value();
  pool.WaitIdle();
  ASSERT_EQ(order.size(), 60u);
  // Both joined at virtual time 0: strictly alternating while both have work.
  int longest_x_run = 0, run = 0;
  for (char c : order) {
    run = c == 'x' ? run + 1 : 0;
    longest_x_run = std::max(longest_x_run, run);
  }
  EXPECT_LE(longest_x_run, 1);
  // Now the steady queue has taken ~55 turns; a queue that was idle meanwhile starts at the
  // pool's virtual time, so it alternates with the steady one instead of running 10 in a row.
  order.clear();
  std::promise<void> gate2;
  std::shared_future<void> open2 = gate2.get_future().share();
  ASSERT_TRUE(steady->Submit([open2] { open2.wait(); }));
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(steady->Submit([&] { note('s'); }));
  auto fresh = SerialQueue::Create(&pool, false);
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(fresh->Submit([&] { note('x'); }));
  gate2.set_value();
  pool.WaitIdle();
  longest_x_run = 0;
  run = 0;
  for (char c : order) {
    run = c == 'x' ? run + 1 : 0;
    longest_x_run = std::max(longest_x_run, run);
  }
  EXPECT_LE(longest_x_run, 2) << "a fresh queue ran a burst ahead of the steady one";
}

// An unbounded queue is admitted while the pool queue is full; a bounded one is refused.
TEST(SerialQueue, UnboundedQueueIgnoresThePoolBound) {
  ThreadPool pool(1, 1);
  std::promise<void> gate;
  std::shared_future<void> open = gate.get_future().share();
  ASSERT_TRUE(pool.TrySubmit([open] { open.wait(); }));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // the worker took it
  ASSERT_TRUE(pool.TrySubmit([] {}));                           // fills the queue
  std::atomic<int> ran{0};
  EXPECT_FALSE(SerialQueue::Create(&pool)->Submit([&] { ++ran; }));
  auto stream = SerialQueue::Create(&pool, /*bounded=*/false);
  EXPECT_TRUE(stream->Submit([&] { ++ran; }));
  EXPECT_TRUE(stream->Submit([&] { ++ran; }));
  gate.set_value();
  pool.WaitIdle();
  EXPECT_EQ(ran.load(), 2);
}

// ShutdownNow drops what has not started and reports how many.
TEST(ThreadPool, ShutdownNowDropsQueuedTasks) {
  ThreadPool pool(1, 100);
  std::promise<void> gate;
  std::shared_future<void> open = gate.get_future().share();
  std::atomic<int> ran{0};
  ASSERT_TRUE(pool.TrySubmit([open, &ran] { open.wait(); ++ran; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(pool.TrySubmit([&ran] { ++ran; }));
  std::thread release([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    gate.set_value();
  });
  EXPECT_EQ(pool.ShutdownNow(), 5u);
  release.join();
  EXPECT_EQ(ran.load(), 1);
  EXPECT_FALSE(pool.Submit([] {}));
}

TEST(ThreadPool, HeavyLimitLeavesAWorkerForLightTasks) {
  // 3 workers, at most 2 heavy tasks at once: with 2 heavy tasks blocked and more queued, a
  // light task submitted after them still runs at once, and the queued heavy ones start only
  // as the running ones finish.
  ThreadPool pool(3, 100);
  pool.set_heavy_limit(2);
  std::promise<void> gate;
  std::shared_future<void> open = gate.get_future().share();
  std::atomic<int> heavy_now{0}, heavy_max{0}, heavy_done{0};
  auto heavy = [&, open] {
    const int now = ++heavy_now;
    int seen = heavy_max.load();
    while (now > seen && !heavy_max.compare_exchange_weak(seen, now)) {
    }
    open.wait();
    --heavy_now;
    ++heavy_done;
  };
  for (int i = 0; i < 5; ++i) {
    ASSERT_TRUE(pool.SubmitAt(0, pool.virtual_now(), heavy, /*bounded=*/true, /*heavy=*/true));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(pool.heavy_backlog(), 5u);
  std::promise<void> light_ran;
  ASSERT_TRUE(pool.Submit([&light_ran] { light_ran.set_value(); }));
  EXPECT_EQ(light_ran.get_future().wait_for(std::chrono::seconds(5)), std::future_status::ready);
  EXPECT_EQ(heavy_now.load(), 2);
  gate.set_value();
  pool.WaitIdle();
  EXPECT_EQ(heavy_done.load(), 5);
  EXPECT_EQ(heavy_max.load(), 2);
  EXPECT_EQ(pool.heavy_backlog(), 0u);
}

TEST(ThreadPool, WithoutHeavyWorkTheLimitIsTheConcurrency) {
  // 3 threads, limit 2: light tasks alone never run 3 at once (the third thread serves only
  // while a heavy task holds a worker).
  ThreadPool pool(3, 100);
  pool.set_heavy_limit(2);
  std::atomic<int> now{0}, most{0};
  for (int i = 0; i < 12; ++i) {
    ASSERT_TRUE(pool.Submit([&] {
      const int n = ++now;
      int seen = most.load();
      while (n > seen && !most.compare_exchange_weak(seen, n)) {
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      --now;
    }));
  }
  pool.WaitIdle();
  EXPECT_EQ(most.load(), 2);
}

TEST(SerialQueue, HeavyTurnsCountAgainstThePoolLimit) {
  // One worker's worth of heavy turns: two queues with heavy work never run at once, and a
  // queue with light work overtakes them (it runs while most heavy turns are still waiting).
  ThreadPool pool(2, 100);
  pool.set_heavy_limit(1);
  std::atomic<int> heavy_now{0}, heavy_max{0}, heavy_done{0};
  std::vector<std::shared_ptr<SerialQueue>> queues;
  for (int q = 0; q < 3; ++q) queues.push_back(SerialQueue::Create(&pool));
  for (int i = 0; i < 4; ++i) {
    for (int q = 0; q < 2; ++q) {
      ASSERT_TRUE(queues[q]->Submit(
          [&] {
            const int now = ++heavy_now;
            int seen = heavy_max.load();
            while (now > seen && !heavy_max.compare_exchange_weak(seen, now)) {
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
            --heavy_now;
            ++heavy_done;
          },
          0, /*heavy=*/true));
    }
  }
  std::promise<int> done_when_light_ran;
  ASSERT_TRUE(queues[2]->Submit([&] { done_when_light_ran.set_value(heavy_done.load()); }));
  auto done = done_when_light_ran.get_future();
  ASSERT_EQ(done.wait_for(std::chrono::seconds(5)), std::future_status::ready);
  EXPECT_LT(done.get(), 8);  // it did not wait behind every heavy turn
  pool.WaitIdle();
  EXPECT_EQ(heavy_max.load(), 1);
  EXPECT_EQ(heavy_done.load(), 8);
}


// Counts how many of a group of tasks run at once (the largest figure in `most`).
struct Concurrency {
  std::atomic<int> now{0}, most{0}, done{0};
  void Enter() {
    const int n = ++now;
    int seen = most.load();
    while (n > seen && !most.compare_exchange_weak(seen, n)) {
    }
  }
  void Leave() {
    --now;
    ++done;
  }
};

TEST(ThreadPool, BackgroundHeavyTasksLeaveALaneForClassZero) {
  // The server's layout with 2 workers: 3 threads, heavy limit 2, 1 lane reserved. Four long
  // class-1 engine turns (replays / LocalizeFrame) hold at most one lane; a class-0 engine turn
  // submitted after them starts at once, while they are all still blocked.
  ThreadPool pool(3, 100);
  pool.set_heavy_limit(2);
  pool.set_heavy_reserved(1);
  EXPECT_EQ(pool.background_heavy_limit(), 1u);
  std::promise<void> gate;
  std::shared_future<void> open = gate.get_future().share();
  Concurrency background;
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(pool.SubmitAt(1, pool.virtual_now(), [&, open] {
      background.Enter();
      open.wait();
      background.Leave();
    }, /*bounded=*/true, /*heavy=*/true));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(background.now.load(), 1);
  EXPECT_EQ(pool.background_heavy_running(), 1u);
  EXPECT_EQ(pool.heavy_backlog(1), 4u);  // 1 running + 3 queued
  std::promise<int> honest_started;
  ASSERT_TRUE(pool.SubmitAt(0, pool.virtual_now(),
                            [&] { honest_started.set_value(background.done.load()); },
                            /*bounded=*/true, /*heavy=*/true));
  auto started = honest_started.get_future();
  ASSERT_EQ(started.wait_for(std::chrono::seconds(5)), std::future_status::ready);
  EXPECT_EQ(started.get(), 0);  // no background turn had finished
  gate.set_value();
  pool.WaitIdle();
  EXPECT_EQ(background.done.load(), 4);
  EXPECT_EQ(background.most.load(), 1);
  EXPECT_EQ(pool.background_heavy_running(), 0u);
}

TEST(ThreadPool, WithoutAReserveBackgroundTurnsTakeEveryLane) {
  // The same load with no reserve: the class-1 turns take both lanes and the class-0 engine
  // turn waits until one of them ends (what the reserve prevents).
  ThreadPool pool(3, 100);
  pool.set_heavy_limit(2);
  std::promise<void> gate;
  std::shared_future<void> open = gate.get_future().share();
  Concurrency background;
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(pool.SubmitAt(1, pool.virtual_now(), [&, open] {
      background.Enter();
      open.wait();
      background.Leave();
    }, /*bounded=*/true, /*heavy=*/true));
  }
  for (int i = 0; i < 500 && background.now.load() < 2; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(background.now.load(), 2);
  std::atomic<int> done_when_honest_started{-1};
  ASSERT_TRUE(pool.SubmitAt(0, pool.virtual_now(),
                            [&] { done_when_honest_started = background.done.load(); },
                            /*bounded=*/true, /*heavy=*/true));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(background.now.load(), 2);
  EXPECT_EQ(done_when_honest_started.load(), -1);  // both lanes held: it has not started
  gate.set_value();
  pool.WaitIdle();
  EXPECT_GE(done_when_honest_started.load(), 1);
  EXPECT_EQ(background.most.load(), 2);
}

TEST(ThreadPool, ReserveNeverLocksBackgroundWorkOut) {
  // One lane and a reserve of one (worker_threads 1): background turns still run, one at a
  // time; without a heavy limit there is no background bound.
  ThreadPool pool(2, 100);
  EXPECT_EQ(pool.background_heavy_limit(), std::numeric_limits<size_t>::max());
  pool.set_heavy_limit(1);
  pool.set_heavy_reserved(1);
  EXPECT_EQ(pool.background_heavy_limit(), 1u);
  pool.set_heavy_limit(4);
  pool.set_heavy_reserved(1);
  EXPECT_EQ(pool.background_heavy_limit(), 3u);
  pool.set_heavy_limit(1);
  Concurrency background;
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(pool.SubmitAt(1, pool.virtual_now(), [&] {
      background.Enter();
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      background.Leave();
    }, /*bounded=*/true, /*heavy=*/true));
  }
  pool.WaitIdle();
  EXPECT_EQ(background.done.load(), 3);
  EXPECT_EQ(background.most.load(), 1);
}

TEST(ThreadPool, HeavyTurnStartsWhileLightTasksHoldTheLimit) {
  // 3 threads, limit 2, two light tasks blocked (the limit's worth of running tasks): a third
  // light task waits, but an engine turn starts on the free thread (light work does not hold
  // an engine lane), and then the waiting light task may use the thread beyond the limit.
  ThreadPool pool(3, 100);
  pool.set_heavy_limit(2);
  std::promise<void> gate;
  std::shared_future<void> open = gate.get_future().share();
  std::atomic<int> light_started{0};
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(pool.Submit([&, open] {
      ++light_started;
      open.wait();
    }));
  }
  std::atomic<bool> third_light_ran{false};
  ASSERT_TRUE(pool.Submit([&] { third_light_ran = true; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(light_started.load(), 2);
  EXPECT_FALSE(third_light_ran.load());
  std::promise<void> heavy_gate;
  std::shared_future<void> heavy_open = heavy_gate.get_future().share();
  std::promise<void> heavy_started;
  ASSERT_TRUE(pool.SubmitAt(0, pool.virtual_now(), [&, heavy_open] {
    heavy_started.set_value();
    heavy_open.wait();
  }, /*bounded=*/true, /*heavy=*/true));
  EXPECT_EQ(heavy_started.get_future().wait_for(std::chrono::seconds(5)),
            std::future_status::ready);
  heavy_gate.set_value();
  gate.set_value();
  pool.WaitIdle();
  EXPECT_TRUE(third_light_ran.load());
}

TEST(SerialQueue, RealTimeTurnOvertakesBackgroundTurnsHoldingLanes) {
  // Sessions' view: three replay sessions (class-1 engine turns, 30 ms each) and a real-time
  // one (class 0) on the server's pool layout. The real-time turn submitted while the replays'
  // turns run starts before the replays' turns are done and while at most one runs at a time.
  ThreadPool pool(3, 100);
  pool.set_heavy_limit(2);
  pool.set_heavy_reserved(1);
  Concurrency background;
  std::vector<std::shared_ptr<SerialQueue>> replays;
  for (int q = 0; q < 3; ++q) replays.push_back(SerialQueue::Create(&pool, /*bounded=*/false));
  for (int i = 0; i < 4; ++i) {
    for (auto& replay : replays) {
      ASSERT_TRUE(replay->Submit([&] {
        background.Enter();
        std::this_thread::sleep_for(std::chrono::milliseconds(30));
        background.Leave();
      }, /*priority_class=*/1, /*heavy=*/true));
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(10));
  auto live = SerialQueue::Create(&pool, /*bounded=*/false);
  std::promise<int> started;
  const auto submitted = std::chrono::steady_clock::now();
  ASSERT_TRUE(live->Submit([&] { started.set_value(background.done.load()); }, 0, true));
  auto when = started.get_future();
  ASSERT_EQ(when.wait_for(std::chrono::seconds(5)), std::future_status::ready);
  const double waited_ms = std::chrono::duration<double, std::milli>(
                               std::chrono::steady_clock::now() - submitted).count();
  EXPECT_LE(when.get(), 1);     // at most the one replay turn running at submission ended
  EXPECT_LT(waited_ms, 1000);   // not behind the 12 replay turns (360 ms on one lane)
  pool.WaitIdle();
  EXPECT_EQ(background.done.load(), 12);
  EXPECT_EQ(background.most.load(), 1);
}

#ifdef __linux__
int ThisThreadNice() {
  errno = 0;
  return getpriority(PRIO_PROCESS, static_cast<id_t>(gettid()));
}

TEST(ThreadPool, BackgroundHeavyTasksRunAtTheBackgroundNice) {
  // One worker: a class-1 engine turn sees nice 10, the class-0 turn and a class-1 light task
  // after it on the same thread see the worker's own nice again.
  ThreadPool pool(1, 100);
  pool.set_heavy_limit(1);
  const int own = [&] {
    std::promise<int> p;
    pool.Submit([&] { p.set_value(ThisThreadNice()); });
    return p.get_future().get();
  }();
  if (own >= 10 || !pool.set_background_nice(10)) {
    GTEST_SKIP() << "this process cannot lower a thread's nice value back (needs CAP_SYS_NICE "
                    "or RLIMIT_NICE >= 20, or it runs at nice >= 10 already): the background "
                    "nice is off here";
  }
  EXPECT_EQ(pool.background_nice(), 10);
  std::vector<int> seen;
  std::mutex mutex;
  auto record = [&] {
    std::lock_guard<std::mutex> lock(mutex);
    seen.push_back(ThisThreadNice());
  };
  ASSERT_TRUE(pool.SubmitAt(1, pool.virtual_now(), record, true, /*heavy=*/true));
  pool.WaitIdle();
  ASSERT_TRUE(pool.SubmitAt(0, pool.virtual_now(), record, true, /*heavy=*/true));
  pool.WaitIdle();
  ASSERT_TRUE(pool.SubmitAt(1, pool.virtual_now(), record, true, /*heavy=*/false));
  pool.WaitIdle();
  EXPECT_EQ(seen, (std::vector<int>{10, own, own}));
  EXPECT_FALSE(pool.set_background_nice(25));  // out of range: refused, left off
  EXPECT_EQ(pool.background_nice(), 0);
}
#endif

}  // namespace
}  // namespace geoloc
