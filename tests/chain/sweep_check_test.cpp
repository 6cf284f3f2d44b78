// A sweep whose probe face would overhang the phantom's block records no frame (they need the
// whole face on the gel): it is refused before the sweep runs, naming the key and the limit.
#include <gtest/gtest.h>

#include "chain/follower.hpp"
#include "chain/phases.hpp"
#include "chain/spec.hpp"
#include "comm/config.hpp"

using namespace vhmmt;

namespace {
std::string refusal(chain::Scenario s) {
  try {
    chain::sweepPhase(s, chain::Models::load(s), "", chain::PhaseCache(""));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(SweepCheck, AFaceOverTheBlocksEdgeIsRefusedBeforeSweeping) {
  chain::Scenario s = chain::loadScenario("scenarios/teleop_demo.yaml");
  s.teleop.sweep.lines_y_m = {-0.012, 0.035};  // 100 mm block: |y| <= 50 - 20 mm
  const std::string y = refusal(s);
  EXPECT_NE(y.find("teleop.sweep.lines_y_m"), std::string::npos) << y;
  EXPECT_NE(y.find("0.035"), std::string::npos) << y;
  EXPECT_NE(y.find("<= 0.03 m"), std::string::npos) << y;
  s = chain::loadScenario("scenarios/teleop_demo.yaml");
  s.teleop.sweep.x_range_m = {-0.3, 0.065};  // 150 mm block: |x| <= 75 - 5 mm
  const std::string x = refusal(s);
  EXPECT_NE(x.find("teleop.sweep.x_range_m"), std::string::npos) << x;
  EXPECT_NE(x.find("<= 0.07 m"), std::string::npos) << x;
}

// A sweep whose frames are lost on the link used to be blamed on the sweep's geometry and force.
TEST(SweepCheck, FramesLostOnTheLinkAreBlamedOnTheLink) {
  chain::Scenario s = chain::loadScenario("scenarios/teleop_demo.yaml");
  s.teleop.sweep.lines_y_m = {0.0};
  s.teleop.link.loss = 0.97;
  std::string why;
  try {
    chain::sweepPhase(s, chain::Models::load(s), "", chain::PhaseCache(""));
  } catch (const std::runtime_error& e) {
    why = e.what();
  }
  EXPECT_NE(why.find("lost on the link"), std::string::npos) << why;
  EXPECT_NE(why.find("teleop.loss 0.97"), std::string::npos) << why;
  EXPECT_EQ(why.find("lines_y_m"), std::string::npos) << why;
}
