// vhmmt tune machinery over the chain: sweep expansion (variants x grid x seeds, strict
// validation of every point as a scenario), cases run as `vhmmt run` subprocesses, and the
// paper's controller observation as a physics regression.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "chain/spec.hpp"
#include "chain/tuning.hpp"
#include "comm/config.hpp"

using namespace vhmmt;
namespace fs = std::filesystem;

namespace {
std::string write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
  return p.string();
}

study::RunOptions options(const fs::path& out, int jobs) {
  study::RunOptions o;
  o.out_dir = out.string();
  o.jobs = jobs;
  o.quiet = true;
  o.vhmmt_exe = std::string(VHMMT_BIN_DIR) + "/vhmmt";
  return o;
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
                                  "seeds: [1, 2, 3]\n");
  const study::Tune t = study::expandTune(study::loadTune(sweep));
  ASSERT_EQ(t.study.cases.size(), 2u * 2u * 3u);
  const fs::path out = dir / "out";
  chain::validateTune(t, out.string());
  const auto& c3 = t.study.cases[3];  // point 1 (a, otg 0.5), seed 1
  const auto s = chain::loadScenario((out / "cases" / (c3.id + ".yaml")).string());
  EXPECT_EQ(s.controller, "algorithm1");
  EXPECT_DOUBLE_EQ(s.algorithm1Config().otg_limits.v_max[0], 0.5 * 2.175);
  EXPECT_EQ(s.seed, 1u);
  auto o = options(out, 2);
  o.shards = 6;  // shard 1/6: cases 0 and 6
  const auto run = chain::runTune(t, o);
  EXPECT_EQ(run.stats.ran, 2);
  EXPECT_EQ(run.stats.failed, 0);
  EXPECT_EQ(run.table["points"][0]["ok"], 1);
  EXPECT_EQ(run.table["points"][0]["missing"], 2);
  EXPECT_EQ(run.table["points"][2]["variant"], "c");
  EXPECT_EQ(run.table["points"][2]["ok"], 1);
  std::ifstream csv(out / "results.csv");
  std::string line;
  int ok = 0;
  while (std::getline(csv, line)) ok += line.find(",ok,") != std::string::npos;
  EXPECT_EQ(ok, 2);
}

TEST(SweepExpansion, AMisspeltKeyInAVariantIsAnErrorNamingThePointAndTheKey) {
  const fs::path dir = fs::temp_directory_path() / "vhmmt_sweep_bad";
  fs::remove_all(dir);
  write(dir / "base.yaml", "goal:\n  waypoints:\n    - {t: 0.0, xyz: [0, 0, 0.03]}\n");
  const std::string sweep =
      write(dir / "sweep.yaml", "base: base.yaml\nvariants:\n  - {name: typo, set: {controller: {K_pp: [1]}}}\n");
  const study::Tune t = study::expandTune(study::loadTune(sweep));
  try {
    chain::runTune(t, options(dir / "out", 1));
    FAIL() << "expected an error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("sweep.yaml: point 'typo'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("controller.K_pp"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir / "out" / "results")) << "nothing should have run";
}

// The paper: its Cartesian impedance controller drifted relative to the haptic device, the joint
// impedance controller with drift compensation (Algorithm 1) did not. In simulation, with the
// controllers' friction model 20 % short of the robot's, the Cartesian controller's free-space
// tracking error is an order of magnitude larger, and K_e > 0 halves Algorithm 1's error.
TEST(DriftExperiment, CartesianDriftsAndDriftCompensationHelps) {
  const fs::path out = fs::temp_directory_path() / "vhmmt_drift_regression";
  fs::remove_all(out);
  const study::Tune t = study::expandTune(study::loadTune("scenarios/tuning/drift.yaml"));
  ASSERT_EQ(t.study.cases.size(), 3u);
  const auto run = chain::runTune(t, options(out, 2));
  ASSERT_EQ(run.stats.failed, 0);
  std::ifstream f(out / "results.json");
  const auto rows = nlohmann::json::parse(f);
  ASSERT_EQ(rows.size(), 3u);
  const auto &cart = rows[0], &ke10 = rows[1], &ke0 = rows[2];
  EXPECT_EQ(cart["case"], "cartesian");
  EXPECT_EQ(ke0["case"], "alg1_Ke0");
  for (const auto& r : rows) {
    EXPECT_EQ(r["reflex"], "") << r["case"];
    EXPECT_GT(r["max_contact_force_n"].get<double>(), 12.0) << r["case"];  // all of them press to ~15 N
  }
  auto v = [](const nlohmann::json& r, const char* k) { return r[k].get<double>(); };
  EXPECT_GT(v(cart, "tracking_rms_free_m"), 10.0 * v(ke10, "tracking_rms_free_m"));
  EXPECT_LT(v(ke10, "tracking_rms_tangential_m"), 0.7 * v(ke0, "tracking_rms_tangential_m"));
  EXPECT_LT(v(ke10, "final_drift_m"), 0.7 * v(ke0, "final_drift_m"));
  EXPECT_LT(v(ke10, "tracking_rms_free_m"), 1e-3);
}
