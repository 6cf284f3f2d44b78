// The Cartesian impedance controller as the follower rig builds it (chain::Follower, scenario
// `controller: {type: cartesian_impedance}`) holds the same force limit and motion guards as
// Algorithm 1: a 40 N press stays within limit + max(10 %, 1 N), and goals deeper below the
// phantom top than the guard's depth are rejected and counted. That depth follows from the
// controller and the limit (chain::guardSurface): where its normal spring presses the force limit
// on the gel, F / k_n + F / k_s, at least SafetyConfig::max_penetration_m.
#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "chain/follower.hpp"

using namespace vhmmt;

namespace {
double forceBound(double limit_n) { return limit_n + std::max(0.1 * limit_n, 1.0); }

/// A Cartesian-impedance scenario; by default the normal stiffness is raised so that the spring
/// alone could press far beyond the limit within the 2 cm floor of the guard's depth.
chain::Scenario cartesianScenario(double force_limit_n, double k_normal_n_per_m = 3000.0) {
  return chain::parseScenario(
      "controller:\n"
      "  type: cartesian_impedance\n"
      "  cartesian: {k_trans_normal: " + std::to_string(k_normal_n_per_m) + "}\n"
      "safety: {force_limit_n: " + std::to_string(force_limit_n) + "}\n"
      "goal:\n"
      "  waypoints:\n"
      "    - {t: 0, xyz: [0, 0, 0.01]}\n",
      "cartesian_guard_test.yaml");
}

struct PressRun {
  double max_force_n = 0;
  double deepest_accepted_m = 0;  ///< depth below the top of the deepest goal the controller used
  double end_normal_force_n = 0;  ///< mean normal force over the last 0.5 s
  double max_penetration_m = 0;   ///< the controller's guard depth (safetyConfig())
  ctrl::SafetyCounters counters;
  std::string reflex;
};

/// Drives the probe (centre of the top, probe down) for t_s: the goal sinks `depth(t, F_n,
/// room)` below the path 1 cm above the top (m; room: the guard's room below the path), sent at
/// 100 Hz with its depth below the top remembered per tag.
template <class Depth>
PressRun drive(const chain::Scenario& s, double t_s, Depth depth) {
  const chain::Models m = chain::Models::load(s);
  chain::Follower f(s, m);
  const Eigen::Isometry3d sTp = f.sTw() * m.phantom->wTp;
  std::vector<double> sent_depth;
  PressRun r;
  for (int k = 0; k < int(t_s * 1000); ++k) {
    if (k % 10 == 0) {
      Eigen::Isometry3d pTu = Eigen::Isometry3d::Identity();
      pTu.linear() = chain::probeOrientation(Eigen::Vector3d::Zero());
      pTu.translation() = Eigen::Vector3d(0, 0, 0.01);
      const double d = depth(1e-3 * k, f.world().contact().normal_force_n, f.guardRoom(sTp * pTu));
      pTu.translation() = Eigen::Vector3d(0, 0, 0.01 - d);
      sent_depth.push_back(d - 0.01);
      f.submitGoal(f.now(), sTp * pTu * f.kinematics().fTu().inverse(), int64_t(sent_depth.size()) - 1);
    }
    if (!f.step()) break;
    r.max_force_n = std::max(r.max_force_n, f.world().contact().force_w.norm());
    if (f.goalTag() >= 0) r.deepest_accepted_m = std::max(r.deepest_accepted_m, sent_depth[f.goalTag()]);
    if (k >= int(t_s * 1000) - 500) r.end_normal_force_n += f.world().contact().normal_force_n / 500.0;
  }
  r.max_penetration_m = f.safetyConfig().max_penetration_m;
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
    const PressRun r = drive(s, 4.0, [&](double, double fn, double room) { return loop.update(40.0, fn, 0.01, room); });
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
  const PressRun r = drive(s, 4.0, [&](double, double fn, double room) { return loop.update(40.0, fn, 0.01, room); });
  std::printf("cartesian, cap off: max %.2f N, reflex '%s'\n", r.max_force_n, r.reflex.c_str());
  EXPECT_NE(r.reflex.find("reflex"), std::string::npos) << r.reflex;
  EXPECT_GT(r.max_force_n, 10.0);
}

TEST(CartesianGuard, GoalsBelowThePenetrationLimitAreRejected) {
  const chain::Scenario s = cartesianScenario(10.0);
  const double max_pen = s.safety.max_penetration_m;
  // a goal stream that walks down to 6 cm below the top in 1.5 s and stays there
  const PressRun r = drive(s, 2.5, [](double t, double, double) { return 0.01 + 0.06 * std::min(1.0, t / 1.5); });
  std::printf("cartesian, goal 6 cm below the top: deepest accepted %.1f mm, max %.2f N; %s\n",
              1e3 * r.deepest_accepted_m, r.max_force_n, r.counters.summary().c_str());
  EXPECT_EQ(r.reflex, "");
  EXPECT_GT(r.counters.rejected_guard, 50u);
  EXPECT_LE(r.deepest_accepted_m, max_pen + 1e-9);
  EXPECT_GT(r.deepest_accepted_m, max_pen - 0.002);  // goals down to the limit were used
  EXPECT_LE(r.max_force_n, forceBound(10.0));
}

// The guard's depth is where the controller's normal spring presses the force limit on the gel
// (F / k_n + F / k_s, at least 2 cm): the Cartesian default (300 N/m) at 30 N, 10.5 cm; a stiff
// one (3000 N/m) at 10 N, the 2 cm floor; Algorithm 1 (stiff), the floor.
TEST(CartesianGuard, TheGuardDepthIsWhereTheSpringPressesTheLimit) {
  struct Case { double limit_n, k_n, depth_m; };
  for (const Case c : {Case{30.0, 300.0, 30.0 / 300 + 30.0 / 6000}, Case{10.0, 300.0, 10.0 / 300 + 10.0 / 6000},
                       Case{10.0, 3000.0, 0.02}}) {
    const chain::Scenario s = cartesianScenario(c.limit_n, c.k_n);
    const chain::Models m = chain::Models::load(s);
    ASSERT_EQ(m.phantom->contact.stiffness_n_per_m, 6000.0);  // the depths above assume the gel's
    const chain::Follower f(s, m);
    EXPECT_NEAR(f.safetyConfig().max_penetration_m, c.depth_m, 1e-12) << c.limit_n << " N, " << c.k_n << " N/m";
  }
  chain::Scenario alg1 = cartesianScenario(30.0);
  alg1.controller = "algorithm1";
  const chain::Models m = chain::Models::load(alg1);
  EXPECT_DOUBLE_EQ(chain::Follower(alg1, m).safetyConfig().max_penetration_m, 0.02);
}

// With the default normal stiffness (300 N/m) and a 10 N limit the guard's depth is 3.5 cm: a
// goal stream walking to 6 cm below the top is used down to it and rejected past it, within the
// force bound; the same stream stopping 1 mm short of it is accepted throughout. Before, goals
// past 2 cm were rejected whatever the controller (its spring then pressed 5.7 N at most).
TEST(CartesianGuard, GoalsAreRejectedOnlyPastTheDepthAtTheLimit) {
  const chain::Scenario s = cartesianScenario(10.0, 300.0);
  const double limit_depth = 10.0 / 300 + 10.0 / 6000;
  auto walk = [](double to_m) {
    return [to_m](double t, double, double) { return 0.01 + to_m * std::min(1.0, t / 1.5); };
  };
  const PressRun deep = drive(s, 3.0, walk(0.06));
  std::printf("cartesian 300 N/m, 10 N: guard depth %.1f mm, deepest accepted %.1f mm, max %.2f N; %s\n",
              1e3 * deep.max_penetration_m, 1e3 * deep.deepest_accepted_m, deep.max_force_n,
              deep.counters.summary().c_str());
  EXPECT_NEAR(deep.max_penetration_m, limit_depth, 1e-12);
  EXPECT_EQ(deep.reflex, "");
  EXPECT_GT(deep.counters.rejected_guard, 50u);
  EXPECT_LE(deep.deepest_accepted_m, limit_depth + 1e-9);
  EXPECT_GT(deep.deepest_accepted_m, limit_depth - 0.002);
  EXPECT_LE(deep.max_force_n, forceBound(10.0));
  const PressRun shallow = drive(s, 3.0, walk(limit_depth - 0.001));
  EXPECT_EQ(shallow.counters.rejected_guard, 0u) << shallow.counters.summary();
  EXPECT_GT(shallow.deepest_accepted_m, limit_depth - 0.0011);
}

// Physics against the spring law: a goal held 2.5 cm below the top (past the old fixed 2 cm,
// inside the 10.5 cm the default controller now has at 30 N) presses with the two springs in
// series, F = d / (1 / k_n + 1 / k_s) = 7.14 N; the tolerance (5 %) covers the controller's
// imperfect friction model (80 % of the arm's) and the gel's damping settling.
TEST(CartesianGuard, AHeldGoalPressesWithTheSeriesSpringForce) {
  const chain::Scenario s = cartesianScenario(30.0, 300.0);
  const double d = 0.025, expected = d / (1.0 / 300 + 1.0 / 6000);
  const PressRun r = drive(s, 4.0, [d](double t, double, double) { return 0.01 + d * std::min(1.0, t / 1.5); });
  std::printf("cartesian, goal 25 mm below the top: normal force %.2f N (springs in series: %.2f N); %s\n",
              r.end_normal_force_n, expected, r.counters.summary().c_str());
  EXPECT_EQ(r.counters.rejected_guard, 0u);
  EXPECT_NEAR(r.deepest_accepted_m, d, 1e-9);
  EXPECT_NEAR(r.end_normal_force_n, expected, 0.05 * expected);
}

// The stress case with the Cartesian controller: 40 N asked under a 20 N limit. The
// force loop may now take the goal down to the guard's depth (7 cm at 300 N/m), where the spring
// alone would press the limit; the torque-level cap keeps the force within it, and the loop
// never sends a goal the guard rejects.
TEST(CartesianGuard, FortyNewtonsAskedUnderATwentyNewtonLimitStayWithinIt) {
  for (double k_n : {300.0, 3000.0}) {
    const chain::Scenario s = cartesianScenario(20.0, k_n);
    chain::ForceLoop loop{s.force_gain_m_per_ns, s.max_press_depth_m};
    const PressRun r = drive(s, 5.0, [&](double, double fn, double room) { return loop.update(40.0, fn, 0.01, room); });
    std::printf("cartesian %.0f N/m, 20 N limit, 40 N asked: max %.2f N, guard depth %.1f mm, deepest %.1f mm; %s\n",
                k_n, r.max_force_n, 1e3 * r.max_penetration_m, 1e3 * r.deepest_accepted_m, r.counters.summary().c_str());
    EXPECT_EQ(r.reflex, "");
    EXPECT_LE(r.max_force_n, 20.0);
    EXPECT_GT(r.max_force_n, 0.6 * 20.0);  // it did press
    EXPECT_GT(r.counters.force_cap_cycles, 0u);
    EXPECT_EQ(r.counters.rejected_guard, 0u);
    EXPECT_GT(r.deepest_accepted_m, r.max_penetration_m - 0.001);  // the loop went down to the guard
  }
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
