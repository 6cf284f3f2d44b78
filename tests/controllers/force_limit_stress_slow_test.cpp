// The randomised stress test of the force limit at the follower level: >= 10,000 random goal
// streams (force limits U(2, 40) N, press targets U(0, 60) N, four motion patterns including
// goals 0.5 m below the top and 0.3 m steps, goal rates 100-500 Hz, loss up to 50 % in bursts,
// delay, jitter, reordering and expert outages). Every control cycle of every stream must keep
// |F| <= limit + max(10 %, 1 N). VHMMT_STREAMS overrides the count.
#include <gtest/gtest.h>

#include <cstdlib>

#include "tests/controllers/goal_streams.hpp"

using namespace vhmmt;
using namespace vhmmt::testing;

TEST(ForceLimitStress, TenThousandRandomGoalStreams) {
  const int n = std::getenv("VHMMT_STREAMS") ? std::atoi(std::getenv("VHMMT_STREAMS")) : 10000;
  FollowerRig rig;
  double worst_over_limit = -1e9, worst_vs_bound = -1e9;
  int64_t cycles = 0, violations = 0, contact_streams = 0, reflexes = 0;
  uint64_t worst_seed = 0;
  for (int i = 0; i < n; ++i) {
    const StreamSpec s = drawStream(uint64_t(i) + 1, 0.8, 0.5);
    const RigStats st = runStream(rig, s);
    cycles += st.cycles;
    violations += st.violation_cycles;
    contact_streams += st.max_force_n > 0.5;
    reflexes += !st.reflex.empty();
    if (st.max_force_n - forceBound(s.limit_n) > worst_vs_bound) {
      worst_vs_bound = st.max_force_n - forceBound(s.limit_n);
      worst_seed = s.seed;
    }
    worst_over_limit = std::max(worst_over_limit, st.max_force_n - s.limit_n);
    if (st.violation_cycles)
      ADD_FAILURE() << "stream seed " << s.seed << ": limit " << s.limit_n << " N, max "
                    << st.max_force_n << " N over " << st.violation_cycles << " cycles";
    if ((i + 1) % 1000 == 0)
      std::printf("stress: %d/%d streams, %lld violations so far\n", i + 1, n, (long long)violations);
  }
  std::printf("stress: %d streams, %lld control cycles, %lld in contact, %lld reflexes; worst "
              "overshoot above the limit %.3f N, worst margin to limit+max(10%%,1 N) %.3f N "
              "(seed %llu); %lld violating cycles\n",
              n, (long long)cycles, (long long)contact_streams, (long long)reflexes,
              worst_over_limit, worst_vs_bound, (unsigned long long)worst_seed,
              (long long)violations);
  RecordProperty("worst_overshoot_n", std::to_string(worst_over_limit));
  RecordProperty("violating_cycles", std::to_string(violations));
  EXPECT_EQ(violations, 0);
  EXPECT_GT(contact_streams, n / 4);  // the streams do press
}
