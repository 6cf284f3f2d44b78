// The follower rig (chain::Follower, Algorithm 1, MuJoCo) after a robot reflex: the patient
// (the phantom) moves 1 cm up into the pressing probe, the contact force jumps past the reflex
// threshold and the robot stops the motion. The rig must recover (libfranka's automatic error
// recovery, a fresh controller holding compliantly from the measured pose, goals dropped until
// the force has been below the limit for reflex_quiet_s), take goals again and go on pressing
// within the limit; one reflex more than safety.max_reflex_recoveries ends the run with the cause.
// The summary's max_contact_force_n is |F| (what the limit and the reflex measure).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include <filesystem>

#include "chain/follower.hpp"
#include "chain/lockstep.hpp"

using namespace vhmmt;

namespace {
double forceBound(double limit_n) { return limit_n + std::max(0.1 * limit_n, 1.0); }

chain::Scenario pressScenario(const std::string& safety, const std::string& controller = "algorithm1") {
  return chain::parseScenario("controller: {type: " + controller + "}\n"
                              "safety: {force_limit_n: 10" + safety + "}\n"
                              "goal:\n"
                              "  waypoints:\n"
                              "    - {t: 0, xyz: [0, 0, 0.01]}\n",
                              "follower_recovery_test.yaml");
}

struct PressRun {
  bool stopped = false;
  double stop_t_s = -1;
  std::string reflex;
  std::vector<chain::RecoveredReflex> recovered;
  ctrl::SafetyCounters counters;
  chain::FollowerFigures fig;
  double max_force_n = 0;            ///< |F| of the world's contact, every cycle
  double max_force_rearmed_n = 0;    ///< the same once re-armed after the last bump
  int64_t tags_after_bump = 0;       ///< distinct goals the controller used after the last bump
  double first_bump_force_n = 0;     ///< |F| right after the first bump
};

/// Presses the centre of the top towards 6 N (the scripted force loop, goals at 100 Hz) for t_s;
/// at each time in `bumps_s` the phantom jumps 1 cm up (and stays there).
PressRun press(const chain::Scenario& s, double t_s, const std::vector<double>& bumps_s) {
  const chain::Models m = chain::Models::load(s);
  chain::Follower f(s, m);
  const Eigen::Isometry3d sTp = f.sTw() * m.phantom->wTp;
  Eigen::Isometry3d wTp = m.phantom->wTp;
  chain::ForceLoop loop{s.force_gain_m_per_ns, s.max_press_depth_m};
  PressRun r;
  size_t next_bump = 0;
  int64_t last_tag = -1;
  for (int k = 0; k < int(t_s * 1000); ++k) {
    const double t = 1e-3 * k;
    if (next_bump < bumps_s.size() && t >= bumps_s[next_bump]) {
      wTp.translation().z() += 0.01;
      f.world().setPhantomPose(wTp);
      ++next_bump;
      r.tags_after_bump = 0;
      r.max_force_rearmed_n = 0;
    }
    if (k % 10 == 0) {
      Eigen::Isometry3d pTu = Eigen::Isometry3d::Identity();
      pTu.linear() = chain::probeOrientation(Eigen::Vector3d::Zero());
      pTu.translation().z() = 0.01;
      pTu.translation().z() -= loop.update(6.0, f.world().contact().normal_force_n, 0.01, f.guardRoom(sTp * pTu));
      f.submitGoal(f.now(), sTp * pTu * f.kinematics().fTu().inverse(), k);
    }
    if (!f.step()) {
      r.stopped = true;
      r.stop_t_s = t;
      break;
    }
    const double fn = f.world().contact().force_w.norm();
    chain::accumulateContact(f.world().contact(), r.fig);
    r.max_force_n = std::max(r.max_force_n, fn);
    if (next_bump == 1 && r.first_bump_force_n == 0) r.first_bump_force_n = fn;
    if (next_bump > 0 && !f.recovering()) {
      r.max_force_rearmed_n = std::max(r.max_force_rearmed_n, fn);
      if (f.goalTag() >= 0 && f.goalTag() != last_tag) ++r.tags_after_bump;
    }
    last_tag = f.goalTag();
  }
  r.reflex = f.reflex();
  r.recovered = f.recoveredReflexes();
  r.counters = f.counters();
  return r;
}
}  // namespace

TEST(FollowerRecovery, AReflexIsRecoveredAndThePressGoesOnWithinTheLimit) {
  const chain::Scenario s = pressScenario("");
  ASSERT_GE(s.safety.max_reflex_recoveries, 1);
  const PressRun r = press(s, 5.0, {2.0});
  std::printf("bump: |F| %.1f N after it, max %.1f N, %.1f N once re-armed; %s\n", r.first_bump_force_n,
              r.max_force_n, r.max_force_rearmed_n, r.counters.summary().c_str());
  EXPECT_FALSE(r.stopped) << "stopped at " << r.stop_t_s << " s: " << r.reflex;
  EXPECT_EQ(r.reflex, "");
  EXPECT_EQ(r.counters.reflex_recoveries, 1u);  // the bump did trip the reflex ...
  EXPECT_GT(r.counters.goals_dropped_recovering, 0u);  // ... goals were dropped while quiet ...
  EXPECT_GT(r.tags_after_bump, 50);  // ... and the robot took goals again afterwards
  EXPECT_LE(r.max_force_rearmed_n, forceBound(s.safety.force_limit_n));
  EXPECT_GT(r.max_force_rearmed_n, 3.0);  // pressing again
}

// The same with the Cartesian impedance controller (its guard depth at 10 N is 3.5 cm, the force
// loop may press that deep): the bump trips the reflex, the rig recovers, and the press goes on
// within the bound.
TEST(FollowerRecovery, ACartesianReflexIsRecoveredAndThePressGoesOnWithinTheLimit) {
  const chain::Scenario s = pressScenario("", "cartesian_impedance");
  ASSERT_EQ(s.controller, "cartesian_impedance");
  const PressRun r = press(s, 6.0, {2.5});
  std::printf("cartesian bump: |F| %.1f N after it, max %.1f N, %.1f N once re-armed; %s\n", r.first_bump_force_n,
              r.max_force_n, r.max_force_rearmed_n, r.counters.summary().c_str());
  EXPECT_FALSE(r.stopped) << "stopped at " << r.stop_t_s << " s: " << r.reflex;
  EXPECT_EQ(r.counters.reflex_recoveries, 1u);
  EXPECT_GT(r.counters.goals_dropped_recovering, 0u);
  EXPECT_GT(r.tags_after_bump, 50);
  EXPECT_LE(r.max_force_rearmed_n, forceBound(s.safety.force_limit_n));
  EXPECT_GT(r.max_force_rearmed_n, 3.0);
  EXPECT_EQ(r.counters.rejected_guard, 0u);
}

// Each recovered reflex is recorded (time, the robot's message, the force it stopped at, the
// limit) and written to summary.json, not only counted.
TEST(FollowerRecovery, EachRecoveredReflexIsRecordedInTheSummary) {
  const chain::Scenario s = pressScenario(", max_reflex_recoveries: 3");
  const PressRun r = press(s, 6.0, {1.5, 4.0});
  ASSERT_EQ(r.recovered.size(), 2u) << r.counters.summary();
  EXPECT_EQ(r.counters.reflex_recoveries, 2u);
  const double bumps[] = {1.5, 4.0};
  const double threshold = chain::forceReflexThreshold(s.safety.force_limit_n);
  for (size_t i = 0; i < 2; ++i) {
    const chain::RecoveredReflex& x = r.recovered[i];
    std::printf("recovered reflex %zu: t %.3f s, |F| %.2f N (limit %.1f N): %s\n", i, x.t_s, x.force_n,
                x.force_limit_n, x.cause.c_str());
    EXPECT_GE(x.t_s, bumps[i]);
    EXPECT_LT(x.t_s, bumps[i] + 0.05);  // the bump trips it within a few cycles
    EXPECT_NE(x.cause.find("cartesian_reflex"), std::string::npos) << x.cause;
    EXPECT_GT(x.force_n, threshold);  // the force the robot stopped at is what tripped it
    EXPECT_EQ(x.force_limit_n, s.safety.force_limit_n);
  }
  chain::RunSummary sum;
  sum.follower.recovered_reflexes = r.recovered;
  const nlohmann::json j = chain::toJson(sum)["recovered_reflexes"];
  ASSERT_EQ(j.size(), 2u) << chain::toJson(sum).dump();
  EXPECT_EQ(j[1]["cause"].get<std::string>(), r.recovered[1].cause);
  EXPECT_DOUBLE_EQ(j[1]["t_s"].get<double>(), r.recovered[1].t_s);
  EXPECT_DOUBLE_EQ(j[1]["force_n"].get<double>(), r.recovered[1].force_n);
  EXPECT_DOUBLE_EQ(j[1]["force_limit_n"].get<double>(), s.safety.force_limit_n);
}

TEST(FollowerRecovery, OneReflexTooManyEndsTheRunWithTheCause) {
  const chain::Scenario s = pressScenario(", max_reflex_recoveries: 1");
  const PressRun r = press(s, 6.0, {1.5, 4.0});
  std::printf("two bumps, one recovery allowed: stopped at %.3f s: %s\n", r.stop_t_s, r.reflex.c_str());
  ASSERT_TRUE(r.stopped);
  EXPECT_GE(r.stop_t_s, 4.0);  // the first bump was recovered from, the second ends the run
  EXPECT_NE(r.reflex.find("cartesian_reflex"), std::string::npos) << r.reflex;
  EXPECT_NE(r.reflex.find("after 1 recoveries"), std::string::npos) << r.reflex;
  EXPECT_EQ(r.counters.reflex_recoveries, 1u);
}

TEST(FollowerRecovery, WithoutRecoveriesTheFirstReflexEndsTheRun) {
  const chain::Scenario s = pressScenario(", max_reflex_recoveries: 0");
  const PressRun r = press(s, 3.0, {1.5});
  ASSERT_TRUE(r.stopped);
  EXPECT_NE(r.reflex.find("cartesian_reflex"), std::string::npos) << r.reflex;
  EXPECT_EQ(r.counters.reflex_recoveries, 0u);
}

TEST(FollowerRecovery, TheSummaryPeakForceIsTheMagnitudeTheReflexMeasures) {
  const chain::Scenario s = pressScenario("");
  const PressRun r = press(s, 2.0, {});
  EXPECT_DOUBLE_EQ(r.fig.max_contact_force_n, r.max_force_n);  // |F|, not its normal part
  EXPECT_LE(r.fig.max_normal_force_n, r.fig.max_contact_force_n);
  EXPECT_GT(r.fig.max_normal_force_n, 0.5 * r.fig.max_contact_force_n);
}

// A stiff surface met at the scripted approach speed: before, the impact alone exceeded the
// limit (1e6 N/m: 66.9 N peak, two reflexes, the press never held; 3e5 N/m: 33.1 N) because no
// torque caps a force that rises within a few milliseconds. The inward speed near the surface is
// now limited by the surface's stiffness and the arm's effective mass (ctrl::SafetyConfig::
// surface_stiffness_n_per_m).
TEST(FollowerRecovery, AStiffSurfaceIsMetSlowlyEnoughToStayWithinTheLimit) {
  for (const char* k : {"300000", "1000000"}) {
    chain::Scenario s = chain::parseScenario(std::string("duration_s: 5.0\nphantom: {contact_stiffness_n_per_m: ") + k +
                                                 "}\n"
                                                 "rates: {ultrasound_hz: 0, rgbd_hz: 0, video_hz: 0}\n"
                                                 "output: {video: false, lcm_log: false, frames: false}\n"
                                                 "goal:\n"
                                                 "  waypoints:\n"
                                                 "    - {t: 0.0, xyz: [-0.045, 0.010, 0.030], rpy: [0, 0, 1.5708]}\n"
                                                 "    - {t: 1.5, xyz: [-0.045, 0.010, 0.005], rpy: [0, 0, 1.5708]}\n"
                                                 "    - {t: 2.0, xyz: [-0.045, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 15}\n"
                                                 "    - {t: 4.5, xyz: [0.0, 0.010, -0.001], rpy: [0, 0, 1.5708], force_n: 15}\n",
                                             "stiff_surface.yaml");
    const auto r = chain::runLockstep(s, (std::filesystem::temp_directory_path() / "vhmmt_stiff_surface").string());
    std::printf("%s N/m: max |F| %.1f N, mean press %.1f N, %llu approach-brake cycles, %llu recoveries\n", k,
                r.follower.max_contact_force_n, r.follower.mean_press_force_n,
                static_cast<unsigned long long>(r.follower.safety.approach_brake_cycles),
                static_cast<unsigned long long>(r.follower.safety.reflex_recoveries));
    EXPECT_TRUE(r.follower.reflex.empty()) << k << ": " << r.follower.reflex;
    EXPECT_LE(r.follower.max_contact_force_n, s.safety.force_limit_n) << k;
    EXPECT_EQ(r.follower.safety.reflex_recoveries, 0u) << k;
    EXPECT_GT(r.follower.mean_press_force_n, 10.0) << k << ": the press still reaches its target";
  }
}
