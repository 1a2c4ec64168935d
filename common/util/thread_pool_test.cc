// ThreadPool bounds and SerialQueue ordering.
#include "common/util/thread_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <future>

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

}  // namespace
}  // namespace geoloc
