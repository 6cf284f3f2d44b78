// The force limit at the follower level (World + Robot + Algorithm 1 + GoalValidator +
// DelayLine): the cases and a short randomised stress (the 10,000-stream form is
// force_limit_stress_slow_test).
#include <gtest/gtest.h>

#include <cstdlib>

#include "tests/controllers/goal_streams.hpp"

using namespace vhmmt;
using namespace vhmmt::testing;

TEST(ForceLimit, RandomStreamsShort) {
  FollowerRig rig;
  const int n = std::getenv("VHMMT_STREAMS") ? std::atoi(std::getenv("VHMMT_STREAMS")) : 40;
  double worst = -1e9;
  int reflexes = 0;
  for (int i = 0; i < n; ++i) {
    const StreamSpec s = drawStream(1000 + i, 1.0);
    const RigStats st = runStream(rig, s);
    worst = std::max(worst, st.max_force_n - forceBound(s.limit_n));
    reflexes += !st.reflex.empty();
    if (std::getenv("VHMMT_VERBOSE") || st.violation_cycles)
      std::printf("stream %d: limit %.1f press %.1f pattern %d: max %.2f N (bound %.2f) viol %lld cycles %lld %s\n", i,
                  s.limit_n, s.press_n, s.pattern, st.max_force_n, forceBound(s.limit_n),
                  (long long)st.violation_cycles, (long long)st.cycles, st.reflex.c_str());
    EXPECT_EQ(st.violation_cycles, 0) << "stream seed " << s.seed;
  }
  std::printf("%d streams: worst margin to the bound %.3f N, %d reflexes\n", n, worst, reflexes);
}

// ---------------------------------------------------------------- the cases

namespace {
Eigen::Isometry3d probeAt(const Eigen::Vector3d& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = probeDown();
  T.translation() = p;
  return T;
}
/// Presses at (0.5, 0, top) with the scripted force loop (admittance to press_n) for t_s.
RigStats press(FollowerRig& rig, double limit_n, double press_n, double t_s, double loss = 0.0) {
  FollowerRig::Options o;
  o.force_limit_n = limit_n;
  o.link.loss = loss;
  const Eigen::Vector3d start(0.5, 0.0, FollowerRig::zTop() + 0.01);
  rig.reset(o, probeAt(start));
  double offset = 0;
  for (int k = 0; k < int(t_s * 1000); ++k) {
    offset = std::clamp(offset + 1e-3 * 2e-3 * (press_n - rig.force()), -0.01, 0.04);
    if (k % 5 == 0) rig.send(probeAt(start - Eigen::Vector3d(0, 0, offset)));
    if (!rig.step()) break;
  }
  return rig.stats();
}
}  // namespace

TEST(ForceLimitCases, FiveNewtonLimitUnderA15NewtonPress) {
  // before: peak 34 N, above 5 N for 2.9 s
  FollowerRig rig;
  const RigStats st = press(rig, 5.0, 15.0, 4.0);
  std::printf("5 N limit, 15 N press: max %.2f N; %s\n", st.max_force_n,
              rig.controller().counters().summary().c_str());
  EXPECT_LE(st.max_force_n, forceBound(5.0));
  EXPECT_GT(st.max_force_n, 3.0);  // it did press
  EXPECT_GT(rig.controller().counters().force_cap_cycles, 0u);
  EXPECT_EQ(st.reflex, "");
}

TEST(ForceLimitCases, FortyNewtonPressUnderThe30NewtonDefault) {
  // before: peak 57 N
  FollowerRig rig;
  const RigStats st = press(rig, 30.0, 40.0, 4.0);
  std::printf("30 N limit, 40 N press: max %.2f N\n", st.max_force_n);
  EXPECT_LE(st.max_force_n, forceBound(30.0));
  EXPECT_GT(st.max_force_n, 20.0);
}

TEST(ForceLimitCases, HalfTheGoalsLost) {
  // before: teleop with 50 % loss peaked at 27 N against 5 N without loss
  FollowerRig rig;
  const RigStats st = press(rig, 5.0, 15.0, 4.0, 0.5);
  std::printf("5 N limit, 15 N press, 50 %% loss: max %.2f N, %lld of %lld goals delivered\n",
              st.max_force_n, (long long)st.delivered, (long long)st.sent);
  EXPECT_LE(st.max_force_n, forceBound(5.0));
  EXPECT_LT(st.delivered, st.sent * 0.6);
}

TEST(ForceLimitCases, GoalHalfAMetreBelowTheTopIsRejectedByValidatorAndController) {
  // before: the probe was driven into the block at 321 N
  for (bool validator : {true, false}) {
    FollowerRig rig;
    FollowerRig::Options o;
    o.force_limit_n = 10.0;
    o.validator = validator;
    const Eigen::Vector3d start(0.5, 0.0, FollowerRig::zTop() + 0.01);
    rig.reset(o, probeAt(start));
    for (int k = 0; k < 2000; ++k) {
      const double s = std::min(1.0, k / 1000.0);  // a goal stream that walks down 0.51 m
      if (k % 5 == 0) rig.send(probeAt(start - Eigen::Vector3d(0, 0, 0.51 * s)));
      ASSERT_TRUE(rig.step()) << rig.stats().reflex;
    }
    const RigStats& st = rig.stats();
    std::printf("goal 0.5 m below the top (validator %d): max %.2f N, guard rejections: "
                "validator %llu, controller %llu\n",
                validator, st.max_force_n,
                (unsigned long long)rig.validator().counter().rejected(comm::Reject::Guard),
                (unsigned long long)rig.controller().counters().rejected_guard);
    EXPECT_LE(st.max_force_n, forceBound(10.0));
    if (validator) EXPECT_GT(rig.validator().counter().rejected(comm::Reject::Guard), 0u);
    else EXPECT_GT(rig.controller().counters().rejected_guard, 0u);
    // the probe went no deeper than the configured penetration (+ the gel's give)
    EXPECT_GT(rig.probe().translation().z(), FollowerRig::zTop() - 0.02 - 0.005);
  }
}

TEST(ForceLimitCases, UnreachableGoalIsRejectedWithoutImpact) {
  // before: a 37 N impact after 294 rejected goals
  FollowerRig rig;
  FollowerRig::Options o;
  o.force_limit_n = 10.0;
  o.validator = false;  // the controller's own guards
  const Eigen::Vector3d start(0.5, 0.0, FollowerRig::zTop() + 0.01);
  rig.reset(o, probeAt(start));
  for (int k = 0; k < 2000; ++k) {
    const double s = std::min(1.0, k / 1000.0);
    if (k % 5 == 0) rig.send(probeAt(start + Eigen::Vector3d(0.6 * s, 0, -0.03 * s)));
    ASSERT_TRUE(rig.step()) << rig.stats().reflex;
  }
  const ctrl::SafetyCounters c = rig.controller().counters();
  std::printf("unreachable goal: max %.2f N; %s\n", rig.stats().max_force_n, c.summary().c_str());
  EXPECT_LE(rig.stats().max_force_n, forceBound(10.0));
  EXPECT_GT(c.rejected_guard + c.rejected_ik + c.rejected_jump, 0u);
}

namespace {
/// 3 s of silence after holding at `start`, then a goal 12 cm away. Returns the max probe speed.
double resumeAfterSilence(FollowerRig& rig, double reapproach_scale, double* err) {
  FollowerRig::Options o;
  o.reapproach_scale = reapproach_scale;
  const Eigen::Vector3d start(0.5, 0.0, 0.30);
  rig.reset(o, probeAt(start));
  for (int k = 0; k < 200; ++k) {
    if (k % 5 == 0) rig.send(probeAt(start));
    if (!rig.step()) return -1;
  }
  for (int k = 0; k < 3000; ++k) rig.step();  // 3 s of silence: watchdog hold
  EXPECT_TRUE(rig.controller().telemetry().holding);
  const Eigen::Vector3d far = start + Eigen::Vector3d(0.0, 0.12, 0.0);
  double max_v = 0;
  for (int k = 0; k < 4000; ++k) {
    if (k % 5 == 0) rig.send(probeAt(far));
    rig.step();
    max_v = std::max(max_v, rig.probeVelocity().norm());
  }
  *err = (rig.probe().translation() - far).norm();
  return max_v;
}
}  // namespace

TEST(ForceLimitCases, ResumingAfterThreeSecondsOfSilenceReapproachesSlowly) {
  // before: a 12 cm goal after 3 s of silence was executed at once (the validator's jump
  // allowance grows with the silence, so the goal is accepted; the controller must not jump)
  FollowerRig rig;
  double err_fast = 0, err_slow = 0;
  const double v_fast = resumeAfterSilence(rig, 1.0, &err_fast);  // no re-approach
  const double v_slow = resumeAfterSilence(rig, ctrl::SafetyConfig().reapproach_scale, &err_slow);
  std::printf("12 cm goal after 3 s silence: max probe speed %.3f m/s with the re-approach "
              "(%llu), %.3f m/s without; final errors %.2f / %.2f mm\n",
              v_slow, (unsigned long long)rig.controller().counters().reapproaches, v_fast,
              err_slow * 1e3, err_fast * 1e3);
  EXPECT_GE(rig.controller().counters().reapproaches, 1u);
  EXPECT_LT(v_slow, 0.2);
  EXPECT_GT(v_fast, 3.0 * v_slow);  // what the limited approach prevents
  EXPECT_LT(err_slow, 0.005);       // and it does get there
}

TEST(ForceLimitCases, AFollowerHeldBehindItsGoalsReacquiresTheStreamSlowly) {
  // before: goals were jumps when far from the current pose, so a robot left behind (held by
  // the watchdog while the operator moved on) rejected every later goal and never followed again
  FollowerRig rig;
  FollowerRig::Options o;
  o.validator = false;  // only the controller judges the stream
  const Eigen::Vector3d start(0.5, 0.0, 0.30);
  rig.reset(o, probeAt(start));
  for (int k = 0; k < 200; ++k) {
    if (k % 5 == 0) rig.send(probeAt(start));
    ASSERT_TRUE(rig.step());
  }
  for (int k = 0; k < 1000; ++k) ASSERT_TRUE(rig.step());  // silence: watchdog hold
  // the operator's stream resumes 25 cm away (beyond max_goal_jump_m) and keeps moving slowly
  const Eigen::Vector3d resume = start + Eigen::Vector3d(0.0, 0.25, 0.0);
  double max_v = 0;
  Eigen::Vector3d goal = resume;
  for (int k = 0; k < 8000; ++k) {
    goal = resume + Eigen::Vector3d(0.0, 0.0, 0.02 * std::min(1.0, k / 4000.0));
    if (k % 5 == 0) rig.send(probeAt(goal));
    ASSERT_TRUE(rig.step());
    max_v = std::max(max_v, rig.probeVelocity().norm());
  }
  const ctrl::SafetyCounters c = rig.controller().counters();
  const double err = (rig.probe().translation() - goal).norm();
  std::printf("stream resumed 25 cm away: %llu jumps rejected before it was confirmed, %llu "
              "re-approaches, max probe speed %.3f m/s, final error %.2f mm\n",
              (unsigned long long)c.rejected_jump, (unsigned long long)c.reapproaches, max_v, err * 1e3);
  EXPECT_EQ(c.rejected_jump, static_cast<uint64_t>(ctrl::SafetyConfig().stream_confirm_goals));
  EXPECT_GE(c.reapproaches, 1u);
  EXPECT_LT(max_v, 0.2);   // limited velocity, no jump
  EXPECT_LT(err, 0.005);   // and it follows the stream again
}

TEST(ForceLimitCases, ALoneOutlierIsNeverConfirmed) {
  FollowerRig rig;
  FollowerRig::Options o;
  o.validator = false;
  const Eigen::Vector3d start(0.5, 0.0, 0.30);
  rig.reset(o, probeAt(start));
  for (int k = 0; k < 2000; ++k) {
    // every 10th goal is 30 cm off: never two continuous far goals in a row
    const bool outlier = k % 50 == 0 && k > 0;
    if (k % 5 == 0) rig.send(probeAt(outlier ? start + Eigen::Vector3d(0, 0.3, 0) : start));
    ASSERT_TRUE(rig.step());
  }
  EXPECT_EQ(rig.controller().counters().rejected_jump, 39u);
  EXPECT_LT((rig.probe().translation() - start).norm(), 0.002);
}

TEST(ForceLimitCases, ADroppedGoalIsNotAcknowledged) {
  // before: a 0.3 m goal the controller dropped was still acknowledged in ROBOT_STATE.goal_seq
  FollowerRig rig;
  FollowerRig::Options o;
  o.validator = false;  // only the controller judges the 0.3 m jump
  const Eigen::Vector3d start(0.5, 0.0, 0.30);
  rig.reset(o, probeAt(start));
  for (int k = 0; k < 100; ++k) {
    if (k % 5 == 0) rig.send(probeAt(start));
    ASSERT_TRUE(rig.step());
  }
  const int64_t acked = rig.controller().goalTag();
  EXPECT_EQ(acked, 20);  // the 20th goal (seq 20) is in use
  rig.send(probeAt(start + Eigen::Vector3d(0, 0.3, 0)));  // seq 21: jumps 0.3 m
  for (int k = 0; k < 20; ++k) ASSERT_TRUE(rig.step());
  EXPECT_EQ(rig.controller().goalTag(), acked);
  EXPECT_EQ(rig.controller().lastAcceptedTag(), acked);
  EXPECT_EQ(rig.controller().counters().rejected_jump, 1u);
  rig.send(probeAt(start + Eigen::Vector3d(0, 0.001, 0)));  // seq 22: fine
  for (int k = 0; k < 20; ++k) ASSERT_TRUE(rig.step());
  EXPECT_EQ(rig.controller().goalTag(), 22);
}

TEST(ForceLimitCases, ReflexStopsTheMotionAndNamesTheCause) {
  // the backstop: with the cap off, the robot's reflex stops a press beyond the limit
  FollowerRig rig;
  FollowerRig::Options o;
  o.force_limit_n = 5.0;
  o.force_cap = false;
  const Eigen::Vector3d start(0.5, 0.0, FollowerRig::zTop() + 0.01);
  rig.reset(o, probeAt(start));
  bool stopped = false;
  for (int k = 0; k < 3000 && !stopped; ++k) {
    rig.send(probeAt(start - Eigen::Vector3d(0, 0, 0.03 * std::min(1.0, k / 1000.0))));
    stopped = !rig.step();
  }
  ASSERT_TRUE(stopped);
  EXPECT_NE(rig.stats().reflex.find("cartesian_reflex"), std::string::npos) << rig.stats().reflex;
  EXPECT_NE(rig.stats().reflex.find("threshold 5.5 N"), std::string::npos) << rig.stats().reflex;
  EXPECT_THROW(rig.robot().controlOnce([](const ctrl::RobotState&, double) { return ctrl::Torques{}; }),
               ctrl::ControlException);  // stays stopped
}
