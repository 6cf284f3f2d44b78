// The force limit at the follower level (World + Robot + Algorithm 1 + GoalValidator +
// DelayLine): the cases and a short randomised stress (the 10,000-stream form is
// force_limit_stress_slow_test).
#include <gtest/gtest.h>

#include <cstdlib>

#include "tests/controllers/goal_streams.hpp"

using namespace vhmmt;
using namespace vhmmt::testing;

TEST(ForceLimit, RandomStreamsShort) {
  FollowerRig rig;
  const int n = std::getenv("VHMMT_STREAMS") ? std::atoi(std::getenv("VHMMT_STREAMS")) : 40;
  double worst = -1e9;
  int reflexes = 0;
  for (int i = 0; i < n; ++i) {
    const StreamSpec s = drawStream(1000 + i, 1.0);
    const RigStats st = runStream(rig, s);
    worst = std::max(worst, st.max_force_n - forceBound(s.limit_n));
    reflexes += !st.reflex.empty();
    if (std::getenv("VHMMT_VERBOSE") || st.violation_cycles)
      std::printf("stream %d: limit %.1f press %.1f pattern %d: max %.2f N (bound %.2f) viol %lld cycles %lld %s\n", i,
                  s.limit_n, s.press_n, s.pattern, st.max_force_n, forceBound(s.limit_n),
                  (long long)st.violation_cycles, (long long)st.cycles, st.reflex.c_str());
    EXPECT_EQ(st.violation_cycles, 0) << "stream seed " << s.seed;
  }
  std::printf("%d streams: worst margin to the bound %.3f N, %d reflexes\n", n, worst, reflexes);
}
