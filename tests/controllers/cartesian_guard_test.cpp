// The Cartesian impedance controller as the follower rig builds it (chain::Follower, scenario
// `controller: {type: cartesian_impedance}`) holds the same force limit and motion guards as
// Algorithm 1: a 40 N press stays within limit + max(10 %, 1 N), and goals deeper below the
// phantom top than the configured penetration are rejected and counted.
#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "chain/follower.hpp"

using namespace vhmmt;

namespace {
double forceBound(double limit_n) { return limit_n + std::max(0.1 * limit_n, 1.0); }

/// A Cartesian-impedance scenario; the normal stiffness is raised so that the spring alone
/// could press far beyond the limit (300 N/m default x 3 cm would stay below it).
chain::Scenario cartesianScenario(double force_limit_n) {
  return chain::parseScenario(
      "controller:\n"
      "  type: cartesian_impedance\n"
      "  cartesian: {k_trans_normal: 3000}\n"
      "safety: {force_limit_n: " + std::to_string(force_limit_n) + "}\n"
      "goal:\n"
      "  waypoints:\n"
      "    - {t: 0, xyz: [0, 0, 0.01]}\n",
      "cartesian_guard_test.yaml");
}

struct PressRun {
  double max_force_n = 0;
  double deepest_accepted_m = 0;  ///< depth below the top of the deepest goal the controller used
  ctrl::SafetyCounters counters;
  std::string reflex;
};

/// Drives the probe (centre of the top, probe down) for t_s: the goal sinks `depth(t)` below
/// the top (m), sent at 100 Hz with its depth remembered per tag.
template <class Depth>
PressRun drive(const chain::Scenario& s, double t_s, Depth depth) {
  const chain::Models m = chain::Models::load(s);
  chain::Follower f(s, m);
  const Eigen::Isometry3d sTp = f.sTw() * m.phantom->wTp;
  std::vector<double> sent_depth;
  PressRun r;
  for (int k = 0; k < int(t_s * 1000); ++k) {
    if (k % 10 == 0) {
      const double d = depth(1e-3 * k, f.world().contact().normal_force_n);
      Eigen::Isometry3d pTu = Eigen::Isometry3d::Identity();
      pTu.linear() = chain::probeOrientation(Eigen::Vector3d::Zero());
      pTu.translation() = Eigen::Vector3d(0, 0, 0.01 - d);
      sent_depth.push_back(d - 0.01);
      f.submitGoal(f.now(), sTp * pTu * f.kinematics().fTu().inverse(), int64_t(sent_depth.size()) - 1);
    }
    if (!f.step()) break;
    r.max_force_n = std::max(r.max_force_n, f.world().contact().force_w.norm());
    if (f.goalTag() >= 0) r.deepest_accepted_m = std::max(r.deepest_accepted_m, sent_depth[f.goalTag()]);
  }
  r.counters = f.counters();
  r.reflex = f.reflex();
  return r;
}
}  // namespace

TEST(CartesianGuard, FortyNewtonPressStaysWithinTheLimit) {
  for (double limit : {30.0, 10.0}) {
    const chain::Scenario s = cartesianScenario(limit);
    ASSERT_EQ(s.controller, "cartesian_impedance");
    chain::ForceLoop loop{s.force_gain_m_per_ns, s.max_press_depth_m};
    const PressRun r = drive(s, 4.0, [&](double, double fn) { return loop.update(40.0, fn, 0.01); });
    std::printf("cartesian, %.0f N limit, 40 N press: max %.2f N (bound %.2f); %s\n", limit,
                r.max_force_n, forceBound(limit), r.counters.summary().c_str());
    EXPECT_EQ(r.reflex, "");
    EXPECT_LE(r.max_force_n, forceBound(limit));
    EXPECT_GT(r.max_force_n, 0.6 * limit);  // it did press
    EXPECT_GT(r.counters.force_cap_cycles, 0u);
  }
}

TEST(CartesianGuard, WithoutTheCapTheSamePressTripsTheReflex) {
  // the check above can fail: the same press with the torque-level cap off goes past the limit
  // until the robot's reflex stops it
  chain::Scenario s = cartesianScenario(10.0);
  s.safety.force_cap = false;
  s.safety.max_reflex_recoveries = 0;  // the first reflex ends the run (no automatic recovery)
  chain::ForceLoop loop{s.force_gain_m_per_ns, s.max_press_depth_m};
  const PressRun r = drive(s, 4.0, [&](double, double fn) { return loop.update(40.0, fn, 0.01); });
  std::printf("cartesian, cap off: max %.2f N, reflex '%s'\n", r.max_force_n, r.reflex.c_str());
  EXPECT_NE(r.reflex.find("reflex"), std::string::npos) << r.reflex;
  EXPECT_GT(r.max_force_n, 10.0);
}

TEST(CartesianGuard, GoalsBelowThePenetrationLimitAreRejected) {
  const chain::Scenario s = cartesianScenario(10.0);
  const double max_pen = s.safety.max_penetration_m;
  // a goal stream that walks down to 6 cm below the top in 1.5 s and stays there
  const PressRun r = drive(s, 2.5, [](double t, double) { return 0.01 + 0.06 * std::min(1.0, t / 1.5); });
  std::printf("cartesian, goal 6 cm below the top: deepest accepted %.1f mm, max %.2f N; %s\n",
              1e3 * r.deepest_accepted_m, r.max_force_n, r.counters.summary().c_str());
  EXPECT_EQ(r.reflex, "");
  EXPECT_GT(r.counters.rejected_guard, 50u);
  EXPECT_LE(r.deepest_accepted_m, max_pen + 1e-9);
  EXPECT_GT(r.deepest_accepted_m, max_pen - 0.002);  // goals down to the limit were used
  EXPECT_LE(r.max_force_n, forceBound(10.0));
}

namespace {
struct ResumeRun {
  double max_probe_speed_mps = 0;  ///< probe face, from the resume on
  double max_force_n = 0;
  double final_error_m = 1;        ///< probe face to the resumed goal at the end
  ctrl::SafetyCounters counters;
  std::string reflex;
};

/// Hovers 3 cm above the top for 1 s (goals at 100 Hz), 3 s of link silence, then goals 12 cm
/// away (into the surface: the spring alone would press past the limit) for 5 s.
ResumeRun resumeAfterSilence(const chain::Scenario& s) {
  const chain::Models m = chain::Models::load(s);
  const Eigen::Vector3d p0(-0.05, -0.02, 0.03);
  const Eigen::Vector3d p1 = p0 + 0.12 * Eigen::Vector3d(0.1, 0.04, -0.04).normalized();
  chain::Scenario s0 = s;
  s0.waypoints = {chain::Waypoint{}};
  s0.waypoints[0].xyz_p = p0;
  chain::Follower f(s0, m);
  const Eigen::Isometry3d sTp = f.sTw() * m.phantom->wTp;
  auto goal = [&](const Eigen::Vector3d& p) {
    Eigen::Isometry3d pTu = Eigen::Isometry3d::Identity();
    pTu.linear() = chain::probeOrientation(Eigen::Vector3d::Zero());
    pTu.translation() = p;
    return Eigen::Isometry3d(sTp * pTu * f.kinematics().fTu().inverse());
  };
  ResumeRun r;
  Eigen::Vector3d last = f.world().probePose().translation();
  for (int k = 0; k < 9000; ++k) {
    const bool resumed = k >= 4000;
    if (k % 10 == 0 && (k < 1000 || resumed)) f.submitGoal(f.now(), goal(resumed ? p1 : p0), k);
    if (!f.step()) break;
    const Eigen::Vector3d p = f.world().probePose().translation();
    if (resumed) r.max_probe_speed_mps = std::max(r.max_probe_speed_mps, (p - last).norm() / 1e-3);
    last = p;
    r.max_force_n = std::max(r.max_force_n, f.world().contact().force_w.norm());
  }
  r.final_error_m = (f.world().probePose().translation() - (m.phantom->wTp * p1)).norm();
  r.counters = f.counters();
  r.reflex = f.reflex();
  return r;
}
}  // namespace

// After link silence the Cartesian controller holds; the first goal after it (12 cm away, within
// the jump bound, so accepted at once) is re-approached from the measured pose at the limited
// speed (safety.reapproach_speed_mps) instead of springing there, and the force limit holds when
// it arrives pressing into the surface. With the limit raised the same resume is much faster.
TEST(CartesianGuard, AGoalAfterSilenceIsReapproachedAtTheLimitedSpeed) {
  chain::Scenario s = cartesianScenario(10.0);
  const ResumeRun r = resumeAfterSilence(s);
  std::printf("cartesian, 12 cm goal after 3 s silence: peak probe speed %.4f m/s (limit %.3f), max "
              "%.2f N (bound %.2f), final error %.1f mm; %s\n", r.max_probe_speed_mps,
              s.safety.reapproach_speed_mps, r.max_force_n, forceBound(10.0), 1e3 * r.final_error_m,
              r.counters.summary().c_str());
  EXPECT_EQ(r.reflex, "");
  EXPECT_GE(r.counters.watchdog_holds, 1u);
  EXPECT_GE(r.counters.reapproaches, 1u);
  EXPECT_LE(r.max_probe_speed_mps, s.safety.reapproach_speed_mps);
  EXPECT_GT(r.max_probe_speed_mps, 0.5 * s.safety.reapproach_speed_mps);  // it did move
  EXPECT_LE(r.max_force_n, forceBound(10.0));
  EXPECT_GT(r.max_force_n, 5.0);      // and arrived pressing (the cap holds it)
  EXPECT_LT(r.final_error_m, 0.03);   // at the goal but for the pressing offset
  s.safety.reapproach_speed_mps = 1.0;  // (nearly) no re-approach: the spring pulls it over
  s.safety.reapproach_rate_radps = 3.0;
  const ResumeRun fast = resumeAfterSilence(s);
  std::printf("  with reapproach_speed_mps 1: peak probe speed %.3f m/s, max %.2f N\n",
              fast.max_probe_speed_mps, fast.max_force_n);
  EXPECT_GT(fast.max_probe_speed_mps, 2.0 * r.max_probe_speed_mps);
}
