// vhmmt tune machinery: sweep expansion (variants x grid, strict validation of every case) and
// the paper's controller observation as a physics regression.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "comm/config.hpp"
#include "chain/tuning.hpp"

using namespace vhmmt;
namespace fs = std::filesystem;

namespace {
std::string write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
  return p.string();
}
}  // namespace

TEST(SweepExpansion, VariantsAreCrossedWithTheGridAndValuesLandInTheCases) {
  const fs::path dir = fs::temp_directory_path() / "vhmmt_sweep_expand";
  fs::remove_all(dir);
  write(dir / "base.yaml",
        "duration_s: 0.3\nrates: {ultrasound_hz: 0}\noutput: {frames: false}\n"
        "goal:\n  waypoints:\n    - {t: 0.0, xyz: [0, 0, 0.03]}\n");
  const std::string sweep = write(dir / "sweep.yaml",
                                  "base: base.yaml\n"
                                  "variants:\n"
                                  "  - {name: a, set: {controller: {type: algorithm1}}}\n"
                                  "  - {name: c, set: {controller: {type: cartesian_impedance}}}\n"
                                  "grid:\n"
                                  "  - {key: controller.otg_limit_scale, values: [0.25, 0.5]}\n"
                                  "  - {key: seed, values: [1, 2, 3]}\n");
  const auto cases = chain::expandSweep(sweep, (dir / "out").string());
  ASSERT_EQ(cases.size(), 2u * 2u * 3u);
  const auto s = chain::loadScenario(cases[1].scenario_path);  // a, otg 0.5, seed 1
  EXPECT_EQ(s.controller, "algorithm1");
  EXPECT_DOUBLE_EQ(s.algorithm1Config().otg_limits.v_max[0], 0.5 * 2.175);
  EXPECT_EQ(s.seed, 1u);
  EXPECT_EQ(chain::loadScenario(cases.back().scenario_path).controller, "cartesian_impedance");
  const auto res = chain::runSweep({cases[0], cases[6]}, (dir / "out").string(), 2, true);
  ASSERT_EQ(res.size(), 2u);
  std::ifstream csv(dir / "out" / "results.csv");
  std::string line;
  int lines = 0;
  while (std::getline(csv, line)) ++lines;
  EXPECT_EQ(lines, 3);  // header + 2 cases
}

TEST(SweepExpansion, AMisspeltKeyInAVariantIsAnErrorNamingTheGeneratedCase) {
  const fs::path dir = fs::temp_directory_path() / "vhmmt_sweep_bad";
  fs::remove_all(dir);
  write(dir / "base.yaml", "goal:\n  waypoints:\n    - {t: 0.0, xyz: [0, 0, 0.03]}\n");
  const std::string sweep =
      write(dir / "sweep.yaml", "base: base.yaml\nvariants:\n  - {name: typo, set: {controller: {K_pp: [1]}}}\n");
  const auto cases = chain::expandSweep(sweep, (dir / "out").string());
  try {
    chain::runSweep(cases, (dir / "out").string(), 1, true);
    FAIL() << "expected an error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("typo.yaml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("controller.K_pp"), std::string::npos) << e.what();
  }
}

// The paper: its Cartesian impedance controller drifted relative to the haptic device, the joint
// impedance controller with drift compensation (Algorithm 1) did not. In simulation, with the
// controllers' friction model 20 % short of the robot's, the Cartesian controller's free-space
// tracking error is an order of magnitude larger, and K_e > 0 halves Algorithm 1's error.
TEST(DriftExperiment, CartesianDriftsAndDriftCompensationHelps) {
  const fs::path out = fs::temp_directory_path() / "vhmmt_drift_regression";
  fs::remove_all(out);
  const auto cases = chain::expandSweep("scenarios/tuning/drift.yaml", out.string());
  ASSERT_EQ(cases.size(), 3u);
  const auto res = chain::runSweep(cases, out.string(), 2, true);
  const auto& cart = res[0].r;
  const auto& ke10 = res[1].r;
  const auto& ke0 = res[2].r;
  for (const auto& r : res) {
    EXPECT_TRUE(r.r.follower.reflex.empty()) << r.c.name << ": " << r.r.follower.reflex;
    EXPECT_GT(r.r.follower.max_contact_force_n, 12.0) << r.c.name;  // all of them press to ~15 N
  }
  EXPECT_GT(cart.follower.tracking_rms_free_m, 10.0 * ke10.follower.tracking_rms_free_m);
  EXPECT_LT(ke10.follower.tracking_rms_tangential_m, 0.7 * ke0.follower.tracking_rms_tangential_m);
  EXPECT_LT(ke10.follower.final_drift_m, 0.7 * ke0.follower.final_drift_m);
  EXPECT_LT(ke10.follower.tracking_rms_free_m, 1e-3);
}
