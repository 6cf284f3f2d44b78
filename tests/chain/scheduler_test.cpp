// The one scheduler: any rate on any tick period keeps its mean rate exactly, fires once per
// instant, and never bursts after a coarse tick.
#include <gtest/gtest.h>

#include "chain/scheduler.hpp"

using namespace vhmmt;
using chain::RateTimer;

namespace {
int countFires(double hz, utime_t tick_us, utime_t duration_us, utime_t start = 0) {
  RateTimer t(hz, start);
  int n = 0;
  for (utime_t now = 0; now < duration_us; now += tick_us) n += t.due(now) ? 1 : 0;
  return n;
}
}  // namespace

TEST(RateTimer, RatesThatDoNotDivideTheClockKeepTheirMeanRate) {
  // 300 Hz on a 1 kHz clock: the old `t % dt == 0` scheduling fired at 1000/3 -> never exact
  EXPECT_EQ(countFires(300.0, 1000, 10 * kUsPerS), 3000);
  EXPECT_EQ(countFires(30.0, 1000, 10 * kUsPerS), 300);
  EXPECT_EQ(countFires(7.0, 1000, 10 * kUsPerS), 70);
  EXPECT_EQ(countFires(1000.0, 1000, kUsPerS), 1000);
  EXPECT_EQ(countFires(0.0, 1000, kUsPerS), 0);
}

TEST(RateTimer, FiresOnTheFirstTickAtOrAfterEachInstant) {
  RateTimer t(300.0);
  std::vector<utime_t> fired;
  for (utime_t now = 0; now < 20000; now += 1000)
    if (t.due(now)) fired.push_back(now);
  // instants 0, 3333.3, 6666.7, 10000, 13333.3, 16666.7 us
  const std::vector<utime_t> want{0, 4000, 7000, 10000, 14000, 17000};
  EXPECT_EQ(fired, want);
}

TEST(RateTimer, ACoarseTickFiresOnceNotInABurst) {
  RateTimer t(1000.0);
  EXPECT_TRUE(t.due(0));
  EXPECT_TRUE(t.due(50000));   // 49 instants skipped by the coarse clock: one firing
  EXPECT_FALSE(t.due(50000));
  EXPECT_TRUE(t.due(51000));
}

TEST(RateTimer, AStartOffsetDelaysTheFirstInstant) {
  EXPECT_EQ(countFires(100.0, 1000, kUsPerS, 10000), 99);  // instants 10 ms .. 990 ms inside 1 s
  RateTimer t(100.0, 10000);
  EXPECT_FALSE(t.due(0));
  EXPECT_FALSE(t.due(9000));
  EXPECT_TRUE(t.due(10000));
}

TEST(Scheduler, RunsEveryTickTasksFirstThenDueTasksInOrder) {
  chain::Scheduler s;
  std::vector<std::string> log;
  s.add("a", 500.0, [&](utime_t) { log.push_back("a"); });
  s.add("off", 0.0, [&](utime_t) { log.push_back("off"); });
  s.everyTick("tick", [&](utime_t) { log.push_back("tick"); });
  s.add("b", 1000.0, [&](utime_t) { log.push_back("b"); });
  s.tick(0);
  s.tick(1000);
  const std::vector<std::string> want{"tick", "a", "b", "tick", "b"};
  EXPECT_EQ(log, want);
}
