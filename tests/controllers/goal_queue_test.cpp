// The lock-free newest-value hand-over under contention: no torn values, monotone, and the
// last value pushed is always delivered. Run under ThreadSanitizer as well.
#include "controllers/goal_queue.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "controllers/robot_api.hpp"

using namespace vhmmt::ctrl;

namespace {
struct Item {
  uint64_t seq = 0;
  Vec7 q = Vec7::Zero();  // every entry equals seq: a torn copy would mix two items
  double check = 0;       // = 7 * seq
};
}  // namespace

TEST(GoalQueue, NewestValueUnderContention) {
  NewestQueue<Item> q;
  const uint64_t n = 200000;
  std::atomic<bool> done{false};
  std::thread producer([&] {
    for (uint64_t k = 1; k <= n; ++k) {
      Item it;
      it.seq = k;
      it.q.setConstant(double(k));
      it.check = 7.0 * double(k);
      q.push(it);
    }
    done = true;
  });
  uint64_t last = 0, pops = 0;
  Item it;
  while (!done.load()) {
    if (q.popNewest(it)) {
      ++pops;
      ASSERT_GT(it.seq, last);
      ASSERT_TRUE((it.q.array() == double(it.seq)).all()) << "torn item " << it.seq;
      ASSERT_EQ(it.check, 7.0 * double(it.seq));
      last = it.seq;
    }
  }
  producer.join();
  if (q.popNewest(it)) last = it.seq;
  EXPECT_EQ(last, n);  // the newest value is never lost
  EXPECT_FALSE(q.popNewest(it));
  EXPECT_GT(pops, 0u);
}
