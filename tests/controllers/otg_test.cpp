// Jerk-limited OTG: >= 100,000 seeded random cases (planning from random feasible states, and
// cycle-by-cycle re-planning towards moving targets). Limits are checked with a relative
// tolerance of 1e-9 (plus 1e-12 absolute) on velocity, acceleration and jerk*dt.
#include "controllers/otg.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "controllers/rng.hpp"

using namespace vhmmt::ctrl;

namespace {

constexpr double kRel = 1e-9;
constexpr double kAbs = 1e-12;

bool le(double x, double lim) { return x <= lim * (1 + kRel) + kAbs; }

/// A random state from which the limits can be kept: |a| <= A and the velocity reached by
/// ramping the acceleration to zero is within |v| <= V.
void randomFeasibleState(Rng& rng, const JointMotionLimits& L, OtgInput& in) {
  for (int i = 0; i < kDof; ++i) {
    const double A = L.a_max[i], V = L.v_max[i], J = L.j_max[i];
    double a = rng.uniform(-A, A);
    if (rng.uniform() < 0.2) a = 0;
    const double dv = a * std::fabs(a) / (2 * J);
    const double lo = std::max(-V, -V - dv), hi = std::min(V, V - dv);
    double v = rng.uniform(lo, hi);
    if (rng.uniform() < 0.2) v = 0;
    in.current_position[i] = rng.uniform(-2.5, 2.5);
    in.current_velocity[i] = v;
    in.current_acceleration[i] = a;
    const double r = rng.uniform();
    in.target_position[i] = r < 0.1 ? in.current_position[i]
                            : r < 0.4 ? in.current_position[i] + rng.uniform(-0.01, 0.01)
                                      : rng.uniform(-2.5, 2.5);
    in.target_velocity[i] = rng.uniform() < 0.7 ? 0.0 : rng.uniform(-0.5, 0.5) * V;
  }
}

/// Velocity extrema and acceleration bounds of a profile, checked segment by segment.
void checkProfile(const JointProfile& p, double V, double A, double J, const char* what,
                  int case_id, int joint) {
  double pos = p.p0, v = p.v0, a = p.a0;
  for (int s = 0; s < p.n; ++s) {
    const double j = p.seg[s].jerk, t = p.seg[s].duration;
    ASSERT_GE(t, 0.0);
    ASSERT_TRUE(le(std::fabs(j), J)) << what << " case " << case_id << " joint " << joint;
    // interior velocity extremum where a + j tau = 0
    if (j != 0) {
      const double tau = -a / j;
      if (tau > 0 && tau < t) {
        const double vx = v + a * tau + 0.5 * j * tau * tau;
        ASSERT_TRUE(le(std::fabs(vx), V))
            << what << " case " << case_id << " joint " << joint << " v=" << vx << " V=" << V;
      }
    }
    pos += t * (v + t * (0.5 * a + t * j / 6.0));
    v += t * (a + 0.5 * t * j);
    a += t * j;
    ASSERT_TRUE(le(std::fabs(v), V))
        << what << " case " << case_id << " joint " << joint << " v=" << v << " V=" << V;
    ASSERT_TRUE(le(std::fabs(a), A))
        << what << " case " << case_id << " joint " << joint << " a=" << a << " A=" << A;
  }
  EXPECT_NEAR(pos, p.pf, 1e-8) << what << " case " << case_id << " joint " << joint;
  EXPECT_NEAR(v, p.vf, 1e-8) << what << " case " << case_id << " joint " << joint;
  EXPECT_NEAR(a, 0.0, 1e-7) << what << " case " << case_id << " joint " << joint;
}

}  // namespace

class OtgRandomPlans : public ::testing::TestWithParam<int> {};

// 4 x 20,000 random plans from random feasible states.
TEST_P(OtgRandomPlans, LimitsHoldAndTargetIsReachedSynchronised) {
  Otg otg(0.001);
  Rng rng(1000 + GetParam());
  int unsynced = 0, unsynced_rest = 0, n_rest = 0;
  const int n = 20000;
  for (int k = 0; k < n; ++k) {
    OtgInput in;
    if (rng.uniform() < 0.3) in.limits = in.limits.scaled(rng.uniform(0.1, 1), rng.uniform(0.1, 1),
                                                         rng.uniform(0.05, 1));
    randomFeasibleState(rng, in.limits, in);
    OtgOutput out;
    ASSERT_EQ(otg.plan(in, out), OtgResult::kWorking);
    for (int i = 0; i < kDof; ++i) {
      checkProfile(out.trajectory.joints[i], in.limits.v_max[i], in.limits.a_max[i],
                   in.limits.j_max[i], "plan", k, i);
      if (HasFatalFailure()) return;
    }
    if (out.synchronized) {
      for (int i = 0; i < kDof; ++i)
        EXPECT_NEAR(out.trajectory.joints[i].duration, out.trajectory.duration, 1e-6)
            << "case " << k << " joint " << i;
    } else {
      ++unsynced;
      if (in.target_velocity.isZero()) ++unsynced_rest;
    }
    n_rest += in.target_velocity.isZero();
  }
  // synchronisation may fail only in corner cases, mostly with non-zero target velocities
  // (where a joint may have to loop through its target)
  std::printf("unsynchronised: %d of %d plans; %d of %d with zero target velocity\n", unsynced, n,
              unsynced_rest, n_rest);
  EXPECT_LT(unsynced, n / 50) << unsynced << " of " << n << " plans not synchronised";
  EXPECT_LE(unsynced_rest, n_rest / 1000 + 1) << unsynced_rest << " of " << n_rest;
  RecordProperty("unsynchronised", unsynced);
}
INSTANTIATE_TEST_SUITE_P(Seeds, OtgRandomPlans, ::testing::Range(0, 4));

TEST(Otg, TimeOptimalRestToRestMatchesDoubleS) {
  // one joint, rest to rest, long move: T = d/V + V/A + A/J (classic double-S with cruise)
  Otg otg;
  OtgInput in;
  in.synchronize = false;
  in.target_position[0] = 2.0;
  OtgOutput out;
  ASSERT_EQ(otg.plan(in, out), OtgResult::kWorking);
  const double V = 2.175, A = 15, J = 7500;
  EXPECT_NEAR(out.trajectory.joints[0].duration, 2.0 / V + V / A + A / J, 1e-9);
  // short move, no cruise, no acceleration plateau: T = 4 (d / (2J))^(1/3)
  in.target_position[0] = 1e-4;
  ASSERT_EQ(otg.plan(in, out), OtgResult::kWorking);
  EXPECT_NEAR(out.trajectory.joints[0].duration, 4 * std::cbrt(1e-4 / (2 * J)), 1e-9);
}

TEST(Otg, InvalidInputIsRejected) {
  Otg otg;
  OtgInput in;
  OtgOutput out;
  in.target_position[2] = std::nan("");
  EXPECT_EQ(otg.update(in, out), OtgResult::kErrorInvalidInput);
  in.target_position[2] = 0;
  in.limits.j_max[3] = 0;
  EXPECT_EQ(otg.update(in, out), OtgResult::kErrorInvalidInput);
  in.limits = JointMotionLimits{};
  in.target_velocity[0] = 3.0;  // above v_max
  EXPECT_EQ(otg.update(in, out), OtgResult::kErrorInvalidInput);
}

class OtgOnline : public ::testing::TestWithParam<int> {};

// 4 x 25 episodes x 1,000+ cycles of re-planning every 1 ms towards a moving target (random
// walk, random jumps, pauses), then the target stops and must be reached.
TEST_P(OtgOnline, ReplanningEveryCycleIsContinuousAndWithinLimits) {
  const double dt = 0.001;
  Otg otg(dt);
  Rng rng(77 + GetParam());
  long cycles = 0;
  for (int ep = 0; ep < 25; ++ep) {
    OtgInput in;
    if (ep % 3 == 1) in.limits = in.limits.scaled(0.5, 0.4, 0.2);
    for (int i = 0; i < kDof; ++i) in.current_position[i] = rng.uniform(-2, 2);
    in.target_position = in.current_position;
    const JointMotionLimits& L = in.limits;
    OtgOutput out;
    Vec7 vel_target = Vec7::Zero();
    for (int c = 0; c < 1000; ++c) {
      // target motion: smooth random walk with occasional jumps
      const double r = rng.uniform();
      if (r < 0.005) {
        for (int i = 0; i < kDof; ++i) in.target_position[i] = rng.uniform(-2.5, 2.5);
      } else {
        for (int i = 0; i < kDof; ++i) {
          vel_target[i] = 0.99 * vel_target[i] + rng.uniform(-0.2, 0.2);
          in.target_position[i] += vel_target[i] * dt;
        }
      }
      const Vec7 p0 = in.current_position, v0 = in.current_velocity, a0 = in.current_acceleration;
      const OtgResult res = otg.update(in, out);
      ASSERT_GE(static_cast<int>(res), 0);
      for (int i = 0; i < kDof; ++i) {
        ASSERT_TRUE(le(std::fabs(out.new_velocity[i]), L.v_max[i]))
            << "ep " << ep << " c " << c << " joint " << i << " v " << out.new_velocity[i];
        ASSERT_TRUE(le(std::fabs(out.new_acceleration[i]), L.a_max[i]))
            << "ep " << ep << " c " << c << " joint " << i << " a " << out.new_acceleration[i];
        ASSERT_TRUE(le(std::fabs(out.new_acceleration[i] - a0[i]), L.j_max[i] * dt))
            << "ep " << ep << " c " << c << " joint " << i;
        // continuity: the step is consistent with bounded jerk
        ASSERT_TRUE(le(std::fabs(out.new_velocity[i] - v0[i]), L.a_max[i] * dt));
        ASSERT_TRUE(le(std::fabs(out.new_position[i] - p0[i]), L.v_max[i] * dt));
        ASSERT_NEAR(out.new_velocity[i] - v0[i], 0.5 * (a0[i] + out.new_acceleration[i]) * dt,
                    L.j_max[i] * dt * dt);
      }
      out.passToInput(in);
      ++cycles;
    }
    // target stops: reached within about the planned duration. Re-planning from the stepped
    // state can lengthen the remaining time slightly (by < 1 ms per event, a few events near the
    // end), so allow 10 % + 20 cycles.
    OtgOutput plan;
    ASSERT_EQ(otg.plan(in, plan), OtgResult::kWorking);
    const int budget = int(std::ceil(1.1 * plan.trajectory.duration / dt)) + 20;
    bool finished = false;
    for (int c = 0; c < budget && !finished; ++c) {
      finished = otg.update(in, out) == OtgResult::kFinished;
      out.passToInput(in);
      ++cycles;
    }
    ASSERT_TRUE(finished) << "ep " << ep << " planned " << plan.trajectory.duration << " s";
    for (int i = 0; i < kDof; ++i) {
      EXPECT_NEAR(in.current_position[i], in.target_position[i], 1e-9);
      EXPECT_EQ(in.current_velocity[i], 0.0);
      EXPECT_EQ(in.current_acceleration[i], 0.0);
    }
  }
  EXPECT_GE(cycles, 25000);
}
INSTANTIATE_TEST_SUITE_P(Seeds, OtgOnline, ::testing::Range(0, 4));

TEST(Otg, NonZeroTargetVelocityIsReached) {
  Otg otg;
  OtgInput in;
  in.target_position << 0.5, -0.3, 0.2, 1.0, -1.0, 0.1, 0.0;
  in.target_velocity << 0.3, 0.0, -0.2, 0.5, 0.0, 0.1, -0.4;
  OtgOutput out;
  ASSERT_EQ(otg.plan(in, out), OtgResult::kWorking);
  Vec7 p, v, a;
  out.trajectory.at(out.trajectory.duration, p, v, a);
  for (int i = 0; i < kDof; ++i) {
    EXPECT_NEAR(p[i], in.target_position[i], 1e-9);
    EXPECT_NEAR(v[i], in.target_velocity[i], 1e-9);
  }
  EXPECT_TRUE(out.synchronized);
}

// step() of a stored plan is update() of the same input (the controller plans two candidates
// and steps the one it keeps), and reports the end of the plan.
TEST(Otg, SteppingAStoredPlanEqualsUpdate) {
  Rng rng(7);
  const JointMotionLimits L;
  for (int c = 0; c < 200; ++c) {
    OtgInput in;
    in.limits = L;
    randomFeasibleState(rng, L, in);
    Otg a, b;
    OtgOutput planned, updated;
    ASSERT_EQ(a.plan(in, planned), OtgResult::kWorking) << "case " << c;
    const OtgResult r_step = a.step(planned);
    const OtgResult r_update = b.update(in, updated);
    EXPECT_EQ(r_step, r_update) << "case " << c;
    for (int i = 0; i < kDof; ++i) {
      EXPECT_EQ(planned.new_position[i], updated.new_position[i]) << "case " << c << " joint " << i;
      EXPECT_EQ(planned.new_velocity[i], updated.new_velocity[i]) << "case " << c << " joint " << i;
      EXPECT_EQ(planned.new_acceleration[i], updated.new_acceleration[i]) << "case " << c << " joint " << i;
    }
  }
  // a plan shorter than one cycle is finished after its step
  OtgInput still;
  OtgOutput out;
  Otg otg;
  ASSERT_EQ(otg.plan(still, out), OtgResult::kWorking);
  EXPECT_EQ(otg.step(out), OtgResult::kFinished);
}
