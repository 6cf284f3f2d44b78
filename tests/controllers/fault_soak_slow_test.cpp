// The fault soak at the follower + link level: a continuous scanning stream (presses with
// changing targets, slides, tilts, steps) through a link with Gilbert-Elliott loss bursts,
// outages up to 5 s, delay spikes, jitter and reordering. Asserts no force-limit violation, no
// fast motion on resuming (limited-velocity re-approach), bounded probe speed and a complete
// summary. Short form (120 s simulated) as the slow test; the long form by command:
//   VHMMT_SOAK_S=3600 build/bin/test_controllers_fault_soak_slow
#include <gtest/gtest.h>

#include <cstdlib>
#include <random>

#include "tests/controllers/follower_rig.hpp"

using namespace vhmmt;
using namespace vhmmt::testing;

TEST(FaultSoak, ScanningThroughAFaultyLink) {
  const double soak_s = std::getenv("VHMMT_SOAK_S") ? std::atof(std::getenv("VHMMT_SOAK_S")) : 120.0;
  const double limit = 10.0;
  FollowerRig rig;
  FollowerRig::Options o;
  o.force_limit_n = limit;
  o.seed = 2026;
  // the robot's reflex (limit + half the tolerance) stays on: where the cap cannot hold the
  // limit the robot stops, the rig recovers (libfranka's automaticErrorRecovery) and goes on
  o.link.delay_us = 20000;
  o.link.jitter_us = 5000;
  o.link.reorder = true;
  o.link.loss = 0.2;
  o.link.burst = 5.0;
  o.link.outage_rate_hz = 1.0 / 30.0;
  o.link.outage_min_s = 0.2;
  o.link.outage_max_s = 5.0;
  o.link.spike_rate_hz = 0.2;
  o.link.spike_duration_s = 0.3;
  o.link.spike_delay_us = 300000;
  const double top = FollowerRig::zTop();
  Eigen::Isometry3d start = Eigen::Isometry3d::Identity();
  start.linear() = probeDown();
  start.translation() = Eigen::Vector3d(0.5, 0.0, top + 0.01);
  rig.reset(o, start);
  std::mt19937_64 g(o.seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  double press = 8, offset = 0, t_next = 0;
  Eigen::Vector3d centre = start.translation(), target = centre;
  const int64_t n = int64_t(soak_s * 1000);
  int64_t holds_before = 0;
  for (int64_t k = 0; k < n; ++k) {
    const double t = 1e-3 * double(k);
    if (t >= t_next) {  // a new scan segment every 2-6 s
      t_next = t + 4.0 + 2.0 * u(g);
      press = 7.5 + 7.5 * u(g);  // 0-15 N: often above the 10 N limit
      target = Eigen::Vector3d(0.5 + 0.04 * u(g), 0.025 * u(g), top + 0.01);
    }
    centre += (target - centre) * std::min(1.0, 1e-3 / 0.5);  // the expert moves over (~0.5 s)
    offset = std::clamp(offset + 1e-3 * 2e-3 * (press - rig.force()), -0.01, 0.04);
    if (k % 4 == 0) {
      Eigen::Isometry3d goal = Eigen::Isometry3d::Identity();
      goal.linear() = probeDown(0.2 * std::sin(0.3 * t), 0.08 * std::sin(0.7 * t), 0.0);
      goal.translation() = centre + Eigen::Vector3d(0.01 * std::sin(1.1 * t), 0.01 * std::cos(0.9 * t), -offset);
      rig.send(goal);
    }
    if (!rig.step()) {
      std::printf("soak: t %.3f s: %s -> recovery\n", t, rig.stats().reflex.c_str());
      rig.recover();
    }
    if (k % 600000 == 0 && k > 0)
      std::printf("soak: %.0f of %.0f s simulated, max |F| %.2f N\n", t, soak_s, rig.stats().max_force_n);
  }
  const RigStats& st = rig.stats();
  const ctrl::SafetyCounters c = rig.controller().counters();
  const comm::DelayStats ls{};  // (the rig owns the line; its counts are in the summary below)
  (void)ls;
  std::printf("soak summary: %.1f s simulated (%.3f h), %lld cycles, max |F| %.2f N (limit %.0f N, "
              "bound %.1f N), violating cycles %lld, max probe speed %.3f m/s, max re-approach "
              "speed %.3f m/s; reflexes (recovered) %lld; goals sent %lld delivered %lld accepted %lld; %s\n",
              soak_s, soak_s / 3600.0, (long long)st.cycles, st.max_force_n, limit,
              forceBound(limit), (long long)st.violation_cycles, st.max_probe_speed,
              st.max_reapproach_speed, (long long)st.recoveries, (long long)st.sent, (long long)st.delivered,
              (long long)st.accepted, c.summary().c_str());
  std::printf("soak validator: %s\n", rig.validator().counter().summary().c_str());
  (void)holds_before;
  EXPECT_EQ(st.cycles, n);
  EXPECT_EQ(st.violation_cycles, 0);
  EXPECT_LE(st.max_force_n, forceBound(limit));
  EXPECT_LT(st.max_reapproach_speed, 0.15);
  EXPECT_LT(st.max_probe_speed, 0.6);
  EXPECT_LE(st.recoveries, int64_t(soak_s / 60.0) + 1);  // reflexes stay rare (<= ~1 a minute)
  EXPECT_GT(c.watchdog_holds, 0u);   // the outages did silence the link
  EXPECT_GT(c.reapproaches, 0u);
  EXPECT_LT(st.delivered, st.sent);  // and the loss did drop goals
  EXPECT_GT(st.max_force_n, 0.8 * limit);  // it pressed up to the limit
}
