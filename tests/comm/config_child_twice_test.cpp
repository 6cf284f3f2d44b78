// Found by the scenario fuzz target (tests/fuzz/fuzz_scenario.cpp): a map read through two
// Config::child() calls kept two records of used keys, so finish() called the keys read through
// the first copy unknown. A valid scenario with both `models:` and `robot.initial_q` (the loader
// reads `models` again for the joint-limit check) was rejected.
#include <gtest/gtest.h>

#include "chain/spec.hpp"
#include "comm/config.hpp"

using namespace vhmmt;

TEST(ConfigChildTwice, KeysReadThroughEitherCopyCountAsRead) {
  const Config c = Config::parse("m: {a: 1, b: 2}\n", "t.yaml");
  EXPECT_EQ(c.child("m").getInt("a", 0), 1);
  EXPECT_EQ(c.child("m").getInt("b", 0), 2);
  EXPECT_NO_THROW(c.finish());
}

TEST(ConfigChildTwice, AnUnreadKeyIsStillUnknown) {
  const Config c = Config::parse("m: {a: 1, b: 2, typo: 3}\n", "t.yaml");
  (void)c.child("m").getInt("a", 0);
  (void)c.child("m").getInt("b", 0);
  try {
    c.finish();
    FAIL() << "the unread key was not reported";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("m.typo"), std::string::npos) << e.what();
  }
}

TEST(ConfigChildTwice, ScenarioWithModelsAndInitialQLoads) {
  const chain::Scenario s = chain::parseScenario(
      "models: {urdf: models/panda/panda_probe.urdf, phantom: models/phantom/branched_vessel.yaml}\n"
      "robot: {initial_q: [0, 0, 0, -1.5708, 0, 1.5708, -0.7854]}\n"
      "goal: {waypoints: [{t: 0, xyz: [0, 0, 0.01]}]}\n",
      "models_and_initial_q.yaml");
  EXPECT_TRUE(s.initial_q_given);
  EXPECT_NE(s.urdf_path.find("panda_probe.urdf"), std::string::npos);
}
