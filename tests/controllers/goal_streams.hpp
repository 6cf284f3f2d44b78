// Random goal streams for the follower rig (stress test, soak, fuzzing harness): each stream
// draws a force limit, a press target, a motion pattern, a goal rate and link faults from one
// seed, and drives the rig for a given time. Deterministic per seed.
#pragma once

#include <cstdlib>
#include <random>

#include "tests/controllers/follower_rig.hpp"

namespace vhmmt::testing {

struct StreamSpec {
  double limit_n = 10;          ///< force limit (N)
  double press_n = 15;          ///< press target of the admittance (N)
  int pattern = 0;              ///< 0 press, 1 press + slide, 2 random steps, 3 deep/far goals
  double rate_hz = 200;         ///< goal rate
  double duration_s = 1.0;
  Eigen::Vector3d start{0.5, 0, 0.08};  ///< probe face start (base frame)
  comm::LinkParams link;
  double outage_start_s = -1, outage_s = 0;  ///< expert silence window (no goals sent)
  double gain = 2e-3;            ///< admittance gain of the press (m/s per N)
  uint64_t seed = 1;
};

/// Draws a stream: limits U(2, 40) N, press U(0, 60) N, loss U(0, 0.5) with bursts, delay
/// 0-50 ms, an outage of up to `max_outage_s` in half the streams.
inline StreamSpec drawStream(uint64_t seed, double duration_s, double max_outage_s = 1.0) {
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  StreamSpec s;
  s.seed = seed;
  s.duration_s = duration_s;
  s.limit_n = 2.0 + 38.0 * u(g);
  s.press_n = 60.0 * u(g);
  s.pattern = int(g() % 4);
  s.rate_hz = 100.0 + 400.0 * u(g);
  s.gain = 5e-4 + 4.5e-3 * u(g);
  const double top = FollowerRig::zTop();
  s.start = Eigen::Vector3d(0.45 + 0.1 * u(g), -0.03 + 0.06 * u(g), top + 0.002 + 0.015 * u(g));
  s.link.delay_us = vhmmt::utime_t(50000 * u(g));
  s.link.jitter_us = vhmmt::utime_t(std::min<double>(s.link.delay_us, 10000 * u(g)));
  s.link.reorder = u(g) < 0.3;
  s.link.loss = 0.5 * u(g);
  s.link.burst = 1.0 + 9.0 * u(g);
  if (u(g) < 0.5) {
    s.outage_start_s = duration_s * u(g);
    s.outage_s = max_outage_s * u(g);
  }
  return s;
}

/// Runs one stream on the rig. Returns the rig's stats.
inline RigStats runStream(FollowerRig& rig, const StreamSpec& s) {
  FollowerRig::Options o;
  o.force_limit_n = s.limit_n;
  o.link = s.link;
  o.seed = s.seed;
  o.force_cap = !std::getenv("VHMMT_NO_FORCE_CAP");  // to see the test fail without the cap
  o.force_reflex = !std::getenv("VHMMT_NO_FORCE_CAP");
  Eigen::Isometry3d start = Eigen::Isometry3d::Identity();
  start.linear() = probeDown();
  start.translation() = s.start;
  rig.reset(o, start);
  std::mt19937_64 g(s.seed ^ 0x5DEECE66Dull);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double top = FollowerRig::zTop();
  const int64_t period_us = int64_t(1e6 / s.rate_hz);
  const vhmmt::utime_t t0 = rig.now();
  const bool trace = std::getenv("VHMMT_TRACE") && std::strtoull(std::getenv("VHMMT_TRACE"), nullptr, 10) == s.seed;
  double offset = 0;  // admittance depth below the start (m)
  Eigen::Vector3d step_goal = s.start;
  vhmmt::utime_t next_send = t0, next_step = t0;
  const int n = int(s.duration_s * 1000);
  for (int k = 0; k < n; ++k) {
    const vhmmt::utime_t now = rig.now();
    const double t = 1e-6 * double(now - t0);
    const bool silent = s.outage_start_s >= 0 && t >= s.outage_start_s &&
                        t < s.outage_start_s + s.outage_s;
    // the admittance sees the force (as the expert's haptic loop would, delayed or not)
    offset = std::clamp(offset + 1e-3 * s.gain * (s.press_n - rig.force()), -0.01, 0.06);
    if (now >= next_send && !silent) {
      next_send += period_us;
      Eigen::Vector3d p = s.start - Eigen::Vector3d(0, 0, offset);
      Eigen::Matrix3d R = probeDown();
      if (s.pattern == 1) {
        p.x() += 0.02 * std::sin(2 * M_PI * 0.8 * t);
        p.y() += 0.01 * std::sin(2 * M_PI * 0.5 * t);
        R = probeDown(0.2 * std::sin(t), 0.1 * std::sin(1.3 * t), 0.0);
      } else if (s.pattern >= 2) {
        if (now >= next_step) {
          next_step = now + vhmmt::utime_t(1e5 + 4e5 * (1 + u(g)));
          const double span = s.pattern == 3 ? 0.3 : 0.05;
          step_goal = s.start + span * Eigen::Vector3d(u(g), u(g), 0.5 * (u(g) - 0.6));
          if (s.pattern == 3 && u(g) > 0.5) step_goal.z() = top - 0.5;  // deep below the top
        }
        p = step_goal - Eigen::Vector3d(0, 0, offset);
      }
      Eigen::Isometry3d goal = Eigen::Isometry3d::Identity();
      goal.linear() = R;
      goal.translation() = p;
      rig.send(goal);
    } else if (silent) {
      next_send = now;
    }
    const bool ok = rig.step();
    if (trace)
      std::printf("t %.3f F %.3f z %.5f vz %.4f cap %llu brake %llu\n", t, rig.force(),
                  rig.probe().translation().z() - top, rig.probeVelocity().z(),
                  (unsigned long long)rig.controller().counters().force_cap_cycles,
                  (unsigned long long)rig.controller().counters().approach_brake_cycles);
    if (!ok) break;
  }
  return rig.stats();
}

}  // namespace vhmmt::testing
