// The whole VH-MMT chain in lockstep (scenarios/teleop_demo.yaml, shortened): the delayed link
// is exact, no goal is rejected, the haptic fixture pushes back, the re-sliced preview matches
// the simulator's true image at the commanded pose, and the run is reproducible.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "comm/lcm_log.hpp"
#include "chain/teleop.hpp"
#include "vhmmt_msgs/goal_pose_t.hpp"

using namespace vhmmt;
namespace fs = std::filesystem;

TEST(TeleopDemo, DelayedChainWorksEndToEndAndTheCacheChangesNothing) {
  auto s = chain::loadScenario("scenarios/teleop_demo.yaml");
  s.teleop.duration_s = 9.0;  // alignment, lead-in, descent onto the vessel, part of the sweep along it
  s.teleop.sweep.lines_y_m = {0.0};
  s.teleop.sweep.pass_duration_s = 4.0;
  s.output.video = false;
  const fs::path out = fs::temp_directory_path() / "vhmmt_teleop_test";
  fs::remove_all(out);
  const auto r = chain::runTeleop(s, out.string());
  EXPECT_TRUE(r.follower.reflex.empty()) << r.follower.reflex;
  EXPECT_GT(r.tele.sweep_frames, 50u);
  // measured by the receivers from message time stamps
  EXPECT_NEAR(r.link.delay_e2f_mean_s, 0.5, 1e-6);
  // states stamped at the end of their period leave then: they too arrive exactly the delay later
  EXPECT_NEAR(r.link.delay_f2e_mean_s, 0.5, 1e-6);
  EXPECT_NEAR(r.link.delay_f2e_max_s, 0.5, 1e-6);
  EXPECT_GT(r.tele.goals_sent, 1000u);
  EXPECT_TRUE(r.follower.goal_rejections.empty());
  EXPECT_EQ(r.follower.safety.rejected_jump + r.follower.safety.rejected_ik, 0u);
  EXPECT_GT(r.tele.haptic_force_max_n, 0.5);          // the operator touched the virtual fixture
  EXPECT_LT(r.tele.haptic_force_max_n, 7.9 + 1e-9);   // never above the Touch X peak
  EXPECT_GT(r.follower.max_contact_force_n, 2.0);     // ... and the follower touched the phantom
  EXPECT_LT(r.follower.max_contact_force_n, 30.0);
  EXPECT_GE(r.tele.preview_ncc_mean, 0.8);
  EXPECT_GT(r.tele.preview_coverage_mean, 0.5);
  // the hand-eye calibration from rendered ArUco views lands within the paper's ~1 mm
  EXPECT_GE(r.tele.calibration_markers_used, 12);
  EXPECT_LT(r.tele.handeye_error_mm, 1.0);
  EXPECT_LT(r.tele.handeye_error_deg, 0.1);
  EXPECT_TRUE(fs::exists(out / "summary.json"));
  EXPECT_TRUE(fs::exists(out / "sweep.nrrd"));
  // preview_eval.csv: one row per evaluation, whose raw NCC averages to the summary's
  {
    std::ifstream csv(out / "preview_eval.csv");
    std::string line;
    ASSERT_TRUE(std::getline(csv, line));
    EXPECT_EQ(line, "t_s,x_p_m,y_p_m,z_p_m,elevation_to_sweep_deg,force_n,coverage,ncc,ncc_raw");
    double sum = 0;
    uint64_t rows = 0;
    while (std::getline(csv, line)) {
      std::vector<double> v;
      std::stringstream in(line);
      for (std::string f; std::getline(in, f, ',');) v.push_back(std::stod(f));
      ASSERT_EQ(v.size(), 9u) << line;
      EXPECT_LT(v[4], 10.0) << "the demo's probe stays transverse, like the sweep frames: " << line;
      EXPECT_LE(v[3], 0.0) << "evaluated only with the commanded face in the gel: " << line;
      sum += v[8];
      ++rows;
    }
    EXPECT_EQ(rows, r.tele.preview_ncc_samples);
    ASSERT_GT(rows, 0u);
    EXPECT_NEAR(sum / double(rows), r.tele.preview_ncc_raw_mean, 1e-4);
  }
  // the run's LCM log holds what crossed the link, decodable, goals in send order
  const auto goals = comm::LogReader::readAll((out / "run.lcm").string(), "GOAL_POSE");
  EXPECT_EQ(goals.size(), r.tele.goals_sent);
  int64_t prev_seq = 0;
  for (const auto& rec : goals) {
    vhmmt_msgs::goal_pose_t g;
    ASSERT_TRUE(rec.decode(g));
    EXPECT_GT(g.seq, prev_seq);
    prev_seq = g.seq;
  }
  EXPECT_FALSE(comm::LogReader::readAll((out / "run.lcm").string(), "US_FRAME").empty());
  // same scenario and seed, same numbers, whether the phases run or come from the cache
  chain::TeleopOptions cached;
  cached.cache = chain::PhaseCache((out / "cache").string());
  const auto r2 = chain::runTeleop(s, (out / "store").string(), cached);
  const auto r3 = chain::runTeleop(s, (out / "hit").string(), cached);
  EXPECT_FALSE(r2.tele.phases_cached.at("sweep"));
  EXPECT_TRUE(r3.tele.phases_cached.at("sweep"));
  EXPECT_TRUE(r3.tele.phases_cached.at("calibration"));
  EXPECT_TRUE(r3.tele.phases_cached.at("patient_model"));
  EXPECT_FALSE(r2.tele.phases_cached.at("sweep_volume"));
  EXPECT_TRUE(r3.tele.phases_cached.at("sweep_volume"));
  EXPECT_EQ(r3.tele.sweep_frames, r.tele.sweep_frames);  // counted without reading the frames
  // a corrupted volume entry is found out and rebuilt, with the same results
  const fs::path cache_dir = out / "cache";
  fs::path vol_file;
  for (const auto& e : fs::directory_iterator(cache_dir))
    if (e.path().filename().string().rfind("sweep_volume-", 0) == 0) vol_file = e.path();
  ASSERT_FALSE(vol_file.empty());
  const auto vol_size = fs::file_size(vol_file);
  {
    std::fstream f(vol_file, std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(static_cast<std::streamoff>(vol_size / 2));
    const char c = static_cast<char>(f.get());
    f.seekp(static_cast<std::streamoff>(vol_size / 2));
    f.put(static_cast<char>(c ^ 0x5a));
  }
  const auto r4 = chain::runTeleop(s, (out / "rebuilt").string(), cached);
  EXPECT_FALSE(r4.tele.phases_cached.at("sweep_volume"));
  EXPECT_TRUE(r4.tele.phases_cached.at("sweep"));  // the sweep entry was still good
  fs::resize_file(vol_file, vol_size - 100);       // ... and a truncated one likewise
  const auto r5 = chain::runTeleop(s, (out / "truncated").string(), cached);
  EXPECT_FALSE(r5.tele.phases_cached.at("sweep_volume"));
  EXPECT_EQ(fs::file_size(vol_file), vol_size);    // rewritten whole
  for (const auto* x : {&r2, &r3, &r4, &r5}) {
    EXPECT_EQ(r.tele.preview_ncc_mean, x->tele.preview_ncc_mean);
    EXPECT_EQ(r.tele.haptic_force_max_n, x->tele.haptic_force_max_n);
    EXPECT_EQ(r.follower.max_contact_force_n, x->follower.max_contact_force_n);
    EXPECT_EQ(r.tele.command_tracking_rms_m, x->tele.command_tracking_rms_m);
  }
}
