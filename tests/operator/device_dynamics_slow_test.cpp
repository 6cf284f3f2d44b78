// The operator through the simulated Touch X (expert::HapticDevice at 1 kHz: linkage mass, the
// hand's impedance, end stops, the rendered fixture force stopping the handle), as in the chain.
#include <gtest/gtest.h>

#include "tests/operator/study.hpp"

using namespace vhmmt::op::test;

TEST(OperatorWithDeviceDynamics, CompletesThroughTheSimulatedTouchX) {
  // the handle is a mass on the hand's spring, stopped by the rendered fixture force (as in the chain)
  HarnessConfig hc;
  hc.device_dynamics = true;
  for (int k : {0, 2}) {  // MMT 0 ms, VH-MMT 500 ms
    const auto r = runSubject(paperConditions()[size_t(k)], 6, hc);
    EXPECT_TRUE(r.task.value("completed", false)) << paperConditions()[size_t(k)].name << ": " << r.task.dump();
  }
}
