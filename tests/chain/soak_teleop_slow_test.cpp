// The fault soak at chain level: the whole teleoperation chain in lockstep (chain::runTeleop:
// the phases, FollowerStation and ExpertStation over comm::LockstepLink, the scripted operator
// at the console) through a link with Gilbert-Elliott loss bursts, outages up to 5 s, delay
// spikes, jitter and reordering. The operator scans for the whole run (random presses, slides
// and lifts), the hand aiming 1 cm into the gel under a 15 N limit (VHMMT_SOAK_LIMIT_N sets
// another; VHMMT_SOAK_MAX_RECOVERIES sets safety.max_reflex_recoveries). Asserts: the run
// completes, no force above limit + max(10 %, 1 N), no unrecovered reflex, no probe motion
// faster than the guards allow (from every ROBOT_STATE the expert received; slowly after every
// outage), and a complete summary.json with the safety counters.
// Short form (180 s simulated) as the slow test; the long form (one simulated hour) by command:
//   VHMMT_SOAK_S=3600 build/bin/test_chain_soak_teleop_slow
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>

#include "chain/teleop.hpp"
#include "comm/config.hpp"
#include "comm/lcm_log.hpp"
#include "controllers/kinematics.hpp"
#include "vhmmt_msgs/robot_state_t.hpp"

using namespace vhmmt;
namespace fs = std::filesystem;

namespace {
double forceBound(double limit_n) { return limit_n + std::max(0.1 * limit_n, 1.0); }

/// A scan for `duration_s`: a new probe target every 2-6 s over the block (phantom frame),
/// on the surface (pressed) or 2 cm above it, with some yaw; now and then a far move.
std::vector<chain::Waypoint> scanScript(double duration_s, uint64_t seed) {
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<chain::Waypoint> w;
  for (double t = 0.0; t < duration_s + 6.0; t += 4.0 + 2.0 * u(g)) {
    chain::Waypoint p;
    p.t_s = t;
    p.xyz_p = Eigen::Vector3d(0.05 * u(g), 0.03 * u(g), u(g) > -0.4 ? 0.0 : 0.02);
    p.rpy = Eigen::Vector3d(0.05 * u(g), 0.05 * u(g), 1.5708 + 0.3 * u(g));
    w.push_back(p);
  }
  return w;
}

chain::Scenario soakScenario(double soak_s, double limit_n) {
  chain::Scenario s = chain::loadScenario("scenarios/teleop_demo.yaml");
  s.name = "soak_teleop";
  s.seed = 2026;
  s.safety.force_limit_n = limit_n;
  chain::TeleopSpec& t = s.teleop;
  t.duration_s = soak_s;
  // the hand aims 3 cm into the gel; the fixture (600 N/m against the hand's 300 N/m) holds it ~1 cm
  // below the cloud: ~60 N uncapped (1 cm used to do, where the cloud had a hole: no fixture)
  t.expert.press_depth_m = 0.03;
  t.operator_waypoints = scanScript(soak_s, s.seed);
  chain::LinkSpec& l = t.link;
  l.delay_e2f_s = l.delay_f2e_s = 0.5;
  l.jitter_s = 0.02;
  l.reorder = true;
  l.loss = 0.2;
  l.burst = 5.0;
  l.outage_rate_hz = 1.0 / 20.0;
  l.outage_min_s = 0.2;
  l.outage_max_s = 5.0;
  l.spike_rate_hz = 0.2;
  l.spike_duration_s = 0.3;
  l.spike_delay_s = 0.3;
  // a short preparation and a lean teleoperation phase (no images beyond the console)
  t.sweep.lines_y_m = {0.0};
  t.sweep.pass_duration_s = 3.0;
  t.streams.live_us_hz = 0.0;
  t.streams.rgb_hz = 0.0;
  t.expert.console_hz = 2.0;
  t.expert.goal_hz = 100.0;
  t.streams.state_hz = 50.0;
  s.output.frames = false;
  s.output.video = false;
  s.output.lcm_log = true;  // the expert side's log: every ROBOT_STATE that crossed the link
  return s;
}

/// Fastest probe-face motion between consecutive received robot states (m/s), the biggest
/// step, and when (teleoperation-phase time of the state, s).
struct Motion {
  double max_speed_mps = 0, max_step_m = 0, max_force_n = 0, t_max_speed_s = 0;
  /// The same within 2 s after the link was silent for >= 1 s (an outage, both ways): what the
  /// limited-velocity re-approach allows.
  double max_resume_speed_mps = 0;
  size_t states = 0, silences = 0;
};
Eigen::Vector3d probe(const vhmmt_msgs::robot_state_t& m, const Eigen::Isometry3d& fTu) {
  Eigen::Isometry3d sTf = Eigen::Isometry3d::Identity();
  sTf.linear() = Eigen::Quaterniond(m.orientation[0], m.orientation[1], m.orientation[2], m.orientation[3])
                     .normalized()
                     .toRotationMatrix();
  sTf.translation() = Eigen::Vector3d(m.position);
  return (sTf * fTu).translation();
}
Motion motionFromLog(const std::string& path, const Eigen::Isometry3d& fTu) {
  std::vector<vhmmt_msgs::robot_state_t> st;
  for (const auto& rec : comm::LogReader::readAll(path, "ROBOT_STATE")) {
    vhmmt_msgs::robot_state_t m;
    if (rec.decode(m)) st.push_back(m);
  }
  std::sort(st.begin(), st.end(), [](const auto& a, const auto& b) { return a.utime < b.utime; });
  Motion mo;
  mo.states = st.size();
  int64_t resume_until = -1;
  for (size_t i = 0; i < st.size(); ++i) {
    mo.max_force_n = std::max(mo.max_force_n, Eigen::Vector3d(st[i].contact_force).norm());
    if (i == 0 || st[i].utime <= st[i - 1].utime) continue;
    const double d = (probe(st[i], fTu) - probe(st[i - 1], fTu)).norm();
    mo.max_step_m = std::max(mo.max_step_m, d);
    const int64_t gap_us = st[i].utime - st[i - 1].utime;
    const double v = d / (1e-6 * double(gap_us));
    if (gap_us >= 1000000) {
      ++mo.silences;
      resume_until = st[i].utime + 2000000;
    } else if (st[i].utime <= resume_until) {
      mo.max_resume_speed_mps = std::max(mo.max_resume_speed_mps, v);
    }
    if (v > mo.max_speed_mps) {
      mo.max_speed_mps = v;
      mo.t_max_speed_s = 1e-6 * double(st[i].utime);
    }
  }
  return mo;
}
/// summary.json is complete: every safety counter, the link figures, and the run's values.
void expectCompleteSummary(const fs::path& file, const chain::RunSummary& r) {
  std::ifstream f(file);
  ASSERT_TRUE(f) << file;
  const nlohmann::json j = nlohmann::json::parse(f);
  for (const char* k : {"goals_received", "goals_accepted", "rejected_invalid", "rejected_stale", "rejected_jump",
                        "rejected_ik", "watchdog_holds", "velocity_clips", "joint_margin_clips", "torque_clips",
                        "torque_rate_clips", "force_limit_cycles", "nonfinite_commands", "rejected_guard",
                        "force_cap_cycles", "approach_brake_cycles", "reapproaches", "tracking_reapproaches",
                        "reflex_recoveries", "goals_dropped_recovering", "link_goal_rejections"})
    EXPECT_TRUE(j["safety"].contains(k)) << "summary.json lacks safety." << k;
  EXPECT_EQ(j["safety"]["watchdog_holds"].get<uint64_t>(), r.follower.safety.watchdog_holds);
  EXPECT_EQ(j["interrupted"].get<bool>(), false);
  EXPECT_EQ(j["reflex"].get<std::string>(), "");
  EXPECT_DOUBLE_EQ(j["max_contact_force_n"].get<double>(), r.follower.max_contact_force_n);
  EXPECT_DOUBLE_EQ(j["max_normal_force_n"].get<double>(), r.follower.max_normal_force_n);
  EXPECT_EQ(j["safety"]["reflex_recoveries"].get<uint64_t>(), r.follower.safety.reflex_recoveries);
  for (const char* k : {"e2f_sent", "e2f_delivered", "f2e_sent", "f2e_delivered", "stale_inputs"})
    EXPECT_TRUE(j["link"].contains(k)) << "summary.json lacks link." << k;
}
}  // namespace

TEST(SoakTeleop, TheChainThroughAFaultyLink) {
  const double soak_s = std::getenv("VHMMT_SOAK_S") ? std::atof(std::getenv("VHMMT_SOAK_S")) : 180.0;
  const double limit_env = std::getenv("VHMMT_SOAK_LIMIT_N") ? std::atof(std::getenv("VHMMT_SOAK_LIMIT_N")) : 0.0;
  chain::Scenario s = soakScenario(soak_s, limit_env > 0 ? limit_env : 15.0);
  if (const char* m = std::getenv("VHMMT_SOAK_MAX_RECOVERIES")) s.safety.max_reflex_recoveries = std::atoi(m);
  const fs::path out = fs::temp_directory_path() / "vhmmt_soak_teleop";
  fs::remove_all(out);
  chain::TeleopOptions opt;
  opt.control.progress = [soak_s](double f) {
    std::printf("soak: %.0f of %.0f s simulated\n", f * soak_s, soak_s);
    std::fflush(stdout);
  };
  const chain::RunSummary r = chain::runTeleop(s, out.string(), opt);
  const ctrl::SafetyCounters& c = r.follower.safety;
  const Motion mo = motionFromLog((out / "run.lcm").string(),
                                  ctrl::Kinematics::fromUrdf(s.urdf_path).fTu());
  const double limit = s.safety.force_limit_n;
  std::printf("soak summary: %.1f s teleoperation (%.3f h simulated), wall %.0f s; max contact %.2f N "
              "(limit %.0f, bound %.1f N); %zu robot states received: max probe speed %.3f m/s (at t %.2f "
              "s), max step %.1f mm, max |F| %.2f N, %zu silences >= 1 s, max speed within 2 s after one %.3f m/s; goals sent %llu, e2f delivered %llu of %llu; reflex '%s'; %s\n",
              r.tele.teleop_duration_s, r.sim_duration_s / 3600.0, r.wall_time_s, r.follower.max_contact_force_n,
              limit, forceBound(limit), mo.states, mo.max_speed_mps, mo.t_max_speed_s, 1e3 * mo.max_step_m, mo.max_force_n, mo.silences, mo.max_resume_speed_mps,
              (unsigned long long)r.tele.goals_sent, (unsigned long long)r.link.e2f_delivered,
              (unsigned long long)r.link.e2f_sent, r.follower.reflex.c_str(), c.summary().c_str());
  // the whole soak ran and the limit held in every control cycle; a reflex (low limits, e.g.
  // VHMMT_SOAK_LIMIT_N=8) is recovered from automatically, within safety.max_reflex_recoveries
  EXPECT_GE(r.tele.teleop_duration_s, soak_s - 0.01);
  EXPECT_FALSE(r.interrupted);
  EXPECT_EQ(r.follower.reflex, "");
  EXPECT_LE(c.reflex_recoveries, uint64_t(s.safety.max_reflex_recoveries));
  // every control cycle's |F| (summary), and |F| of every state the expert received
  EXPECT_LE(r.follower.max_contact_force_n, forceBound(limit));
  EXPECT_GT(r.follower.max_contact_force_n, 0.8 * limit);  // it did press up to the limit
  EXPECT_GT(c.force_cap_cycles, 0u);
  // no jump: the probe never moved faster than the guards allow, and no step
  // between two received states (<= 5 s apart) came near the goal-jump guard
  EXPECT_GT(mo.states, size_t(soak_s * s.teleop.streams.state_hz * 0.5));
  EXPECT_LT(mo.max_speed_mps, 0.6);          // as the follower-level soak
  EXPECT_GT(mo.silences, 0u);
  // resuming after an outage never jumps (a jump runs at the OTG's full speed, >= 0.6 m/s)
  EXPECT_LT(mo.max_resume_speed_mps, 0.25);
  EXPECT_LT(mo.max_step_m, s.safety.max_goal_jump_m);
  EXPECT_LE(mo.max_force_n, forceBound(limit));
  // the faults happened: outages silenced the link, loss dropped goals
  EXPECT_GT(c.watchdog_holds, 0u);
  EXPECT_LT(r.link.e2f_delivered, r.link.e2f_sent);
  expectCompleteSummary(out / "summary.json", r);  // with every safety counter
  if (!::testing::Test::HasFailure()) fs::remove_all(out);
}

TEST(SoakTeleop, ReorderingIsAScenarioKeyThatReachesTheLink) {
  const std::string base = "teleop:\n  operator_waypoints: [{t: 0, xyz: [0, 0, 0.02]}]\n";
  const chain::Scenario off = chain::parseScenario(base, "reorder_off.yaml");
  const chain::Scenario on = chain::parseScenario(base + "  faults: {reorder: true}\n", "reorder_on.yaml");
  EXPECT_FALSE(chain::linkConfig(off.teleop.link).e2f.reorder);
  EXPECT_TRUE(chain::linkConfig(on.teleop.link).e2f.reorder);
  EXPECT_TRUE(chain::linkConfig(on.teleop.link).f2e.reorder);
  EXPECT_THROW(chain::parseScenario(base + "  faults: {reorder: 3}\n", "reorder_bad.yaml"), ConfigError);
}
