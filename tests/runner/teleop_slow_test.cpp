// The whole VH-MMT chain in lockstep (scenarios/teleop_demo.yaml, shortened): the delayed link
// is exact, no goal is rejected, the haptic fixture pushes back, the re-sliced preview matches
// the simulator's true image at the commanded pose, and the run is reproducible.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "comm/lcm_log.hpp"
#include "tools/runner/teleop.hpp"
#include "vhmmt_msgs/goal_pose_t.hpp"

using namespace vhmmt;
namespace fs = std::filesystem;

TEST(TeleopDemo, DelayedChainWorksEndToEnd) {
  auto s = runner::loadScenario("scenarios/teleop_demo.yaml");
  s.teleop.duration_s = 8.0;  // alignment, descent onto the vessel, part of the sweep along it
  s.teleop.sweep_lines_y_m = {0.0};
  s.teleop.sweep_duration_s = 4.0;
  s.write_video = false;
  const fs::path out = fs::temp_directory_path() / "vhmmt_teleop_test";
  fs::remove_all(out);
  const auto r = runner::runTeleop(s, out.string());
  EXPECT_TRUE(r.run.reflex.empty()) << r.run.reflex;
  EXPECT_GT(r.sweep_frames, 50u);
  EXPECT_NEAR(r.measured_delay_e2f_s, 0.5, 1e-6);
  EXPECT_NEAR(r.measured_delay_f2e_s, 0.5, 1e-6);
  EXPECT_GT(r.goals_sent, 1000u);
  EXPECT_EQ(r.goals_rejected, 0u);
  EXPECT_GT(r.haptic_force_max_n, 0.5);   // the operator touched the virtual fixture
  EXPECT_LT(r.haptic_force_max_n, 7.9 + 1e-9);  // never above the Touch X peak
  EXPECT_GT(r.run.max_contact_force_n, 2.0);  // ... and the follower touched the phantom
  EXPECT_LT(r.run.max_contact_force_n, 30.0);
  EXPECT_GE(r.preview_ncc_mean, 0.8);
  EXPECT_GT(r.preview_coverage_mean, 0.5);
  // the hand-eye calibration from rendered ArUco views lands within the paper's ~1 mm
  EXPECT_GE(r.calibration_markers_used, 12);
  EXPECT_LT(r.handeye_error_mm, 1.0);
  EXPECT_LT(r.handeye_error_deg, 0.1);
  EXPECT_TRUE(fs::exists(out / "summary.json"));
  EXPECT_TRUE(fs::exists(out / "sweep.nrrd"));
  // the run's LCM log holds what crossed the link, decodable, goals in send order
  const auto goals = comm::LogReader::readAll((out / "run.lcm").string(), "GOAL_POSE");
  EXPECT_EQ(goals.size(), r.goals_sent);
  int64_t prev_seq = 0;
  for (const auto& rec : goals) {
    vhmmt_msgs::goal_pose_t g;
    ASSERT_TRUE(rec.decode(g));
    EXPECT_GT(g.seq, prev_seq);
    prev_seq = g.seq;
  }
  EXPECT_FALSE(comm::LogReader::readAll((out / "run.lcm").string(), "US_FRAME").empty());
  // same scenario and seed, same numbers
  const auto r2 = runner::runTeleop(s, (out / "again").string());
  EXPECT_EQ(r.preview_ncc_mean, r2.preview_ncc_mean);
  EXPECT_EQ(r.haptic_force_max_n, r2.haptic_force_max_n);
  EXPECT_EQ(r.run.max_contact_force_n, r2.run.max_contact_force_n);
}
