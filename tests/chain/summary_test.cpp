// summary.json states what was measured: a figure nobody measured is null, never a zero that a
// study would average as a result.
#include <gtest/gtest.h>

#include <cmath>

#include "chain/summary.hpp"

using namespace vhmmt;

TEST(Summary, ALinkThatDeliveredNothingHasNoMeasuredDelay) {
  chain::AgeStats none;
  EXPECT_TRUE(std::isnan(none.mean()));
  EXPECT_TRUE(std::isnan(none.max()));
  chain::RunSummary s;
  s.teleop = true;
  s.link.delay_e2f_mean_s = none.mean();
  s.link.delay_e2f_max_s = none.max();
  chain::AgeStats some;
  some.add(0.5);
  some.add(0.7);
  s.link.delay_f2e_mean_s = some.mean();
  s.link.delay_f2e_max_s = some.max();
  const nlohmann::json j = chain::toJson(s);
  EXPECT_TRUE(j["measured_delay_e2f_s"].is_null()) << j["measured_delay_e2f_s"];
  EXPECT_TRUE(j["link"]["delay_e2f_max_s"].is_null());
  EXPECT_DOUBLE_EQ(j["measured_delay_f2e_s"].get<double>(), 0.6);
  EXPECT_DOUBLE_EQ(j["link"]["delay_f2e_max_s"].get<double>(), 0.7);
}

TEST(Summary, WaypointTrackingIsNullInATeleopRunAndTheScriptedOperatorHasNoTask) {
  chain::RunSummary s;
  s.follower.tracking_rms_m = 0.002;
  s.follower.final_drift_m = 0.001;
  const nlohmann::json lockstep = chain::toJson(s);
  EXPECT_DOUBLE_EQ(lockstep["tracking_rms_m"].get<double>(), 0.002);
  EXPECT_DOUBLE_EQ(lockstep["final_drift_m"].get<double>(), 0.001);
  s.teleop = true;
  s.tele.command_tracking_rms_m = 0.003;
  s.task = nlohmann::json::object();  // a scripted operator reports nothing
  const nlohmann::json teleop = chain::toJson(s);
  for (const char* k : {"tracking_rms_m", "tracking_rms_free_m", "tracking_max_m", "final_error_m",
                        "tracking_rms_tangential_m", "final_drift_m"})
    EXPECT_TRUE(teleop[k].is_null()) << k << " = " << teleop[k];
  EXPECT_TRUE(teleop["task"].is_null()) << teleop["task"];
  EXPECT_TRUE(teleop["command_tracking_rms_m"].is_number());
}

// a run that ended before anything was evaluated or commanded reports null, not 0 (a study's
// mean over cases would count a 0)
TEST(Summary, FiguresOfNothingMeasuredAreNull) {
  chain::RunSummary s;
  s.teleop = true;
  const nlohmann::json none = chain::toJson(s);
  for (const char* k : {"preview_ncc_mean", "preview_ncc_raw_mean", "preview_coverage_mean", "command_tracking_rms_m"})
    EXPECT_TRUE(none[k].is_null()) << k << " = " << none[k];
  EXPECT_EQ(none["preview_ncc_samples"], 0);
  s.tele.preview_ncc_samples = 3;
  s.tele.preview_ncc_mean = 0.9;
  s.tele.preview_coverage_mean = 0.8;  // the real-time expert measures coverage without NCC samples
  const nlohmann::json some = chain::toJson(s);
  EXPECT_DOUBLE_EQ(some["preview_ncc_mean"].get<double>(), 0.9);
  EXPECT_DOUBLE_EQ(some["preview_coverage_mean"].get<double>(), 0.8);
  EXPECT_TRUE(some["preview_ncc_raw_mean"].is_null());
}

// A run whose goals the controller rejected says how many (safety.goals_rejected, the sum of the
// rejection counters), not counting goals that arrived before the first control cycle.
TEST(Summary, TheControllersRejectedGoalsAreSummed) {
  chain::RunSummary s;
  ctrl::SafetyCounters& c = s.follower.safety;
  c.rejected_guard = 461;
  c.rejected_stale = 3;
  c.rejected_no_state = 2;  // included in rejected_stale: start-up, not a rejection
  c.rejected_jump = 1;
  c.rejected_ik = 4;
  c.rejected_ik_branch = 5;
  c.rejected_invalid = 6;
  c.goals_dropped_recovering = 7;  // dropped while recovering: not a rejection either
  const nlohmann::json j = chain::toJson(s);
  EXPECT_EQ(j["safety"]["goals_rejected"].get<uint64_t>(), 461u + 1 + 1 + 4 + 5 + 6);
  EXPECT_EQ(j["safety"]["rejected_guard"].get<uint64_t>(), 461u);
  EXPECT_EQ(chain::toJson(chain::RunSummary{})["safety"]["goals_rejected"].get<uint64_t>(), 0u);
}
