// Same subject seed + condition => identical task summary (the operator draws all its noise from
// its seed; the harness is deterministic).
#include <gtest/gtest.h>

#include "tests/operator/study.hpp"

using namespace vhmmt::op::test;

TEST(OperatorDeterminism, SameSeedSameSummaryOtherSeedDiffers) {
  const Condition c = paperConditions()[1];  // MMT 500 ms
  const auto a = runSubject(c, 4), b = runSubject(c, 4), d = runSubject(c, 5);
  EXPECT_EQ(a.task.dump(), b.task.dump());
  EXPECT_NE(a.task.dump(), d.task.dump());
  EXPECT_TRUE(a.task.value("completed", false));
}
