// Scenario files: malformed input gets an error naming the file, the key and the value; the
// lockstep run is deterministic (same scenario and seed => byte-identical state.csv).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "comm/config.hpp"
#include "comm/lcm_log.hpp"
#include "vhmmt_msgs/robot_state_t.hpp"
#include "chain/lockstep.hpp"
#include "chain/spec.hpp"

using namespace vhmmt;
namespace fs = std::filesystem;

namespace {
std::string tmpFile(const std::string& name, const std::string& text) {
  const fs::path dir = fs::temp_directory_path() / "vhmmt_scenario_test";
  fs::create_directories(dir);
  const fs::path p = dir / name;
  std::ofstream(p) << text;
  return p.string();
}

std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

const char* kMinimal =
    "duration_s: 1.0\n"
    "goal:\n"
    "  waypoints:\n"
    "    - {t: 0.0, xyz: [0.0, 0.0, 0.03]}\n"
    "    - {t: 0.5, xyz: [0.0, 0.0, 0.01]}\n";

std::string errorOf(const std::string& text, const std::string& name) {
  try {
    chain::loadScenario(tmpFile(name, text));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(ScenarioErrors, UnknownKeyIsNamedWithItsFile) {
  const std::string e = errorOf(std::string(kMinimal) + "rates: {physics_hzz: 1000}\n", "unknown.yaml");
  EXPECT_NE(e.find("unknown.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("rates.physics_hzz"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key"), std::string::npos) << e;
}

TEST(ScenarioErrors, WrongTypeNamesKeyAndValue) {
  const std::string e = errorOf(std::string(kMinimal) + "seed: banana\n", "type.yaml");
  EXPECT_NE(e.find("'seed'"), std::string::npos) << e;
  EXPECT_NE(e.find("banana"), std::string::npos) << e;
}

TEST(ScenarioErrors, OutOfRangeNamesKeyValueAndRange) {
  const std::string e = errorOf(std::string(kMinimal) + "rates: {control_hz: 5000}\n", "range.yaml");
  EXPECT_NE(e.find("rates.control_hz"), std::string::npos) << e;
  EXPECT_NE(e.find("5000"), std::string::npos) << e;
  EXPECT_NE(e.find("outside"), std::string::npos) << e;
}

TEST(ScenarioErrors, MissingModelFileIsNamed) {
  const std::string e = errorOf(std::string(kMinimal) + "models: {urdf: models/panda/missing.urdf}\n", "model.yaml");
  EXPECT_NE(e.find("models.urdf"), std::string::npos) << e;
  EXPECT_NE(e.find("missing.urdf"), std::string::npos) << e;
}

TEST(ScenarioErrors, NonIncreasingWaypointTimesAreRejected) {
  const std::string e = errorOf(
      "goal:\n  waypoints:\n    - {t: 1.0, xyz: [0, 0, 0.03]}\n    - {t: 0.5, xyz: [0, 0, 0.01]}\n", "times.yaml");
  EXPECT_NE(e.find("goal.waypoints[1].t"), std::string::npos) << e;
}

TEST(ScenarioErrors, NotYamlIsReported) {
  const std::string e = errorOf("duration_s: [1, 2\n", "broken.yaml");
  EXPECT_NE(e.find("broken.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("not valid YAML"), std::string::npos) << e;
}

TEST(ScenarioDefaults, MinimalScenarioGetsDocumentedDefaults) {
  const auto s = chain::loadScenario(tmpFile("min.yaml", kMinimal));
  EXPECT_EQ(s.rates.physics_hz, 1000.0);
  EXPECT_EQ(s.rates.control_hz, 1000.0);
  EXPECT_EQ(s.controller, "algorithm1");
  EXPECT_EQ(s.algorithm1.k[0], 600.0);
  EXPECT_EQ(s.algorithm1.safety.force_limit_n, 30.0);
  EXPECT_EQ(s.waypoints.size(), 2u);
}

TEST(LockstepRun, SameScenarioAndSeedGiveByteIdenticalStateCsv) {
  auto s = chain::loadScenario("scenarios/demo.yaml");
  s.duration_s = 4.0;  // descend and touch: contact, IK and the force loop all take part
  s.output.frames = s.output.video = s.output.lcm_log = false;
  const fs::path base = fs::temp_directory_path() / "vhmmt_determinism";
  const auto a = chain::runLockstep(s, (base / "a").string());
  const auto b = chain::runLockstep(s, (base / "b").string());
  EXPECT_TRUE(a.follower.reflex.empty()) << a.follower.reflex;
  EXPECT_GT(a.follower.max_contact_force_n, 1.0);  // the run does touch the phantom
  const std::string ca = slurp((base / "a" / "state.csv").string());
  const std::string cb = slurp((base / "b" / "state.csv").string());
  EXPECT_GT(ca.size(), 10000u);
  EXPECT_EQ(ca, cb);
  EXPECT_FALSE(fs::exists(base / "a" / "state.csv.tmp"));
}

TEST(LockstepRun, RecordsAnLcmLogThatLcmLogplayerReplays) {
  auto s = chain::loadScenario("scenarios/demo.yaml");
  s.duration_s = 1.0;
  s.output.video = false;
  s.rates.rgbd_hz = 0;
  const fs::path out = fs::temp_directory_path() / "vhmmt_lcmlog_run";
  fs::remove_all(out);
  const auto r = chain::runLockstep(s, out.string());
  const std::string log = (out / "run.lcm").string();
  const auto states = comm::LogReader::readAll(log, "ROBOT_STATE");
  const auto frames = comm::LogReader::readAll(log, "US_FRAME");
  EXPECT_EQ(states.size(), 100u);  // 1 s at state_log_hz 100
  EXPECT_EQ(frames.size(), r.follower.ultrasound_frames);
  vhmmt_msgs::robot_state_t m;
  ASSERT_TRUE(states.back().decode(m));
  EXPECT_EQ(m.utime, 1000000);
  EXPECT_EQ(states.back().utime, 1000000);  // logged on the simulated clock
  // the external tool accepts the file (memq://: nothing leaves the process)
  EXPECT_EQ(std::system(("lcm-logplayer --lcm-url=memq:// -s 1000 '" + log + "' > /dev/null").c_str()), 0);
}
