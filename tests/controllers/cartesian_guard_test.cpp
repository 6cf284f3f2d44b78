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
