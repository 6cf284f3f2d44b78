// Algorithm 1 without physics: a fake Model and a "perfect" robot that follows q_d, so that the
// lockstep timing, determinism, watchdog and the threaded hand-over can be checked exactly.
#include "controllers/joint_impedance.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <thread>

using namespace vhmmt::ctrl;

namespace {

const Kinematics& kin() {
  static const Kinematics k = Kinematics::fromUrdf("models/panda/panda_probe.urdf");
  return k;
}

class FakeModel : public ModelInterface {
 public:
  Eigen::Isometry3d pose(const RobotState& s) const override { return kin().forward(s.q); }
  Jac zeroJacobian(const RobotState& s) const override { return kin().jacobian(s.q); }
  Mat7 mass(const RobotState&) const override { return Mat7::Identity(); }
  Vec7 coriolis(const RobotState&) const override { return Vec7::Zero(); }
  Vec7 gravity(const RobotState&) const override { return Vec7::Constant(1.0); }
};

Vec7 start() {
  Vec7 q;
  q << 0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.8;
  return q;
}

/// A kinematic robot: the measured state is the controller's desired state of the last cycle.
struct PerfectRobot {
  RobotState s;
  explicit PerfectRobot(const Vec7& q) { s.q = q; }
  Torques step(JointImpedanceController& c) {
    const Torques t = c.update(s, 0.001);
    s.q = t.q_d;
    s.dq = t.dq_d;
    s.tau_J_d = t.tau;
    s.time_us += 1000;
    ++s.control_cycle;
    return t;
  }
};

JointImpedanceConfig lockstepConfig() {
  JointImpedanceConfig cfg;
  cfg.ik_latency_us = 3000;
  cfg.friction.enabled = false;
  return cfg;
}

}  // namespace

TEST(JointImpedance, LockstepGoalArrivesAfterTheConfiguredLatency) {
  FakeModel model;
  JointImpedanceController c(kin(), model, lockstepConfig());
  PerfectRobot r(start());
  r.step(c);  // first cycle (t = 0): q_m known
  Eigen::Isometry3d goal = kin().forward(start());
  goal.translation().z() -= 0.02;
  c.submitGoal(r.s.time_us, goal);
  // solved at once, released 3 ms after the last cycle (t = 0): the cycles at t = 1000 and
  // 2000 us do not see it, the one at t = 3000 us does
  for (int k = 0; k < 2; ++k) {
    r.step(c);
    EXPECT_EQ(c.telemetry().goal_seq, 0u) << "cycle " << k;
  }
  r.step(c);
  EXPECT_EQ(c.telemetry().goal_seq, 1u);
  for (int k = 0; k < 400; ++k) r.step(c);
  const Vec6 e = poseError(goal, kin().forward(r.s.q));
  EXPECT_LT(e.head<3>().norm(), 1e-4);
  EXPECT_EQ(c.counters().goals_accepted, 1u);
}

TEST(JointImpedance, LockstepRunsAreBitReproducible) {
  auto run = [] {
    FakeModel model;
    JointImpedanceController c(kin(), model, lockstepConfig());
    PerfectRobot r(start());
    const Eigen::Isometry3d g0 = kin().forward(start());
    Vec7 acc = Vec7::Zero();
    for (int k = 0; k < 600; ++k) {
      Eigen::Isometry3d g = g0;
      g.translation() += 0.03 * Eigen::Vector3d(std::sin(0.01 * k), std::cos(0.013 * k) - 1, 0);
      if (k % 5 == 0) c.submitGoal(r.s.time_us, g);
      acc += r.step(c).tau;
    }
    return std::make_pair(acc, r.s.q);
  };
  const auto a = run(), b = run();
  for (int i = 0; i < kDof; ++i) {
    EXPECT_EQ(a.first[i], b.first[i]);
    EXPECT_EQ(a.second[i], b.second[i]);
  }
}

TEST(JointImpedance, RejectsBadGoalsAndKeepsTheLastOne) {
  FakeModel model;
  JointImpedanceController c(kin(), model, lockstepConfig());
  PerfectRobot r(start());
  r.step(c);
  Eigen::Isometry3d good = kin().forward(start());
  good.translation().x() += 0.01;
  c.submitGoal(r.s.time_us, good);
  Eigen::Isometry3d nan = good;
  nan.translation().y() = std::nan("");
  c.submitGoal(r.s.time_us, nan);
  Eigen::Isometry3d far = good;
  far.translation().x() += 0.5;
  c.submitGoal(r.s.time_us, far);
  c.submitGoal(r.s.time_us - 1000000, good);  // 1 s old
  for (int k = 0; k < 500; ++k) r.step(c);
  const SafetyCounters sc = c.counters();
  EXPECT_EQ(sc.goals_received, 4u);
  EXPECT_EQ(sc.goals_accepted, 1u);
  EXPECT_EQ(sc.rejected_invalid, 1u);
  EXPECT_EQ(sc.rejected_jump, 1u);
  EXPECT_EQ(sc.rejected_stale, 1u);
  EXPECT_LT((kin().forward(r.s.q).translation() - good.translation()).norm(), 1e-4);
}

TEST(JointImpedance, WatchdogHoldsWhenGoalsStop) {
  FakeModel model;
  JointImpedanceConfig cfg = lockstepConfig();
  cfg.safety.goal_timeout_s = 0.1;
  JointImpedanceController c(kin(), model, cfg);
  PerfectRobot r(start());
  r.step(c);
  Eigen::Isometry3d g = kin().forward(start());
  for (int k = 0; k < 50; ++k) {
    g.translation().y() += 0.0002;  // 0.2 m/s
    c.submitGoal(r.s.time_us, g);
    r.step(c);
  }
  EXPECT_FALSE(c.telemetry().holding);
  for (int k = 0; k < 99; ++k) r.step(c);
  EXPECT_FALSE(c.telemetry().holding);
  for (int k = 0; k < 10; ++k) r.step(c);
  EXPECT_TRUE(c.telemetry().holding);
  EXPECT_EQ(c.counters().watchdog_holds, 1u);
  // the hold is at rest, and a new goal ends it
  for (int k = 0; k < 300; ++k) r.step(c);
  EXPECT_LT(r.s.dq.norm(), 1e-6);
  c.submitGoal(r.s.time_us, kin().forward(r.s.q));
  for (int k = 0; k < 5; ++k) r.step(c);
  EXPECT_FALSE(c.telemetry().holding);
}

// A robot held back (e.g. by a hand or an obstacle) while its goal stream moves on 20 cm: the
// goals are a continuous stream, so none is a jump (the jump is measured from the previous
// accepted goal, not from the held robot). The trajectory never runs away from the held robot
// by more than reapproach_tracking_rad (the impedance spring cannot wind up into a jump), and
// once released the robot re-approaches the goals with the limited re-approach velocity.
TEST(JointImpedance, AHeldBackRobotTakesItsGoalsAndReapproachesThemSlowly) {
  FakeModel model;
  const JointImpedanceConfig cfg = lockstepConfig();
  JointImpedanceController c(kin(), model, cfg);
  PerfectRobot r(start());
  r.step(c);
  Eigen::Isometry3d g = kin().forward(start());
  const Vec7 q_held = r.s.q;
  const double lead_max = cfg.safety.reapproach_tracking_rad + 0.01;
  double lead = 0;  // how far the trajectory got from the held robot (rad, joint inf-norm)
  for (int k = 0; k < 2000; ++k) {  // 2 s held; goals at 100 Hz, 0.1 m/s along y
    g.translation().y() += 0.0001;
    if (k % 10 == 0) c.submitGoal(r.s.time_us, g);
    r.step(c);
    lead = std::max(lead, (c.telemetry().q_n - q_held).cwiseAbs().maxCoeff());
    r.s.q = q_held;  // held: the robot does not move
    r.s.dq.setZero();
  }
  const SafetyCounters held = c.counters();
  EXPECT_EQ(held.rejected_jump, 0u) << held.summary();
  EXPECT_EQ(held.goals_accepted, held.goals_received);
  EXPECT_LE(lead, lead_max);
  EXPECT_GT(held.tracking_reapproaches, 0u);
  // released: it converges on the last goal, the trajectory no faster than the re-approach
  const Vec7 v_slow = cfg.safety.reapproach_scale * cfg.otg_limits.v_max;
  double worst = 0;  // max over the joints of |dq_n| / v_slow while re-approaching
  int k = 0, slow_cycles = 0;
  Vec7 q_end_of_slow = r.s.q;
  for (; k < 20000 && poseError(g, kin().forward(r.s.q)).head<3>().norm() > 1e-4; ++k) {
    if (k % 10 == 0) c.submitGoal(r.s.time_us, g);  // the stream goes on, standing still
    r.step(c);
    if (!c.telemetry().reapproach) continue;
    worst = std::max(worst, c.telemetry().dq_n.cwiseAbs().cwiseQuotient(v_slow).maxCoeff());
    ++slow_cycles;
    q_end_of_slow = c.telemetry().q_n;
  }
  std::printf("held back 20 cm: lead %.3f rad; converged in %.2f s, peak speed %.2f x the "
              "re-approach speed; %s\n", lead, 1e-3 * k, worst, c.counters().summary().c_str());
  EXPECT_LT(poseError(g, kin().forward(r.s.q)).head<3>().norm(), 1e-4);
  EXPECT_LE(worst, 1.0 + 1e-6);
  EXPECT_GT(slow_cycles, k / 2);  // most of the way at the re-approach speed ...
  // ... and the full speed only for the last bit: within 0.2 reapproach_threshold_rad
  EXPECT_LE((q_end_of_slow - r.s.q).cwiseAbs().maxCoeff(), 0.2 * cfg.safety.reapproach_threshold_rad + 1e-3);
}

TEST(JointImpedance, TorqueIsTheImpedanceLawPlusGravity) {
  FakeModel model;
  JointImpedanceConfig cfg = lockstepConfig();
  JointImpedanceController c(kin(), model, cfg);
  RobotState s;
  s.q = start();
  // at rest on the goal: tau = gravity (1 Nm per joint in the fake model)
  const Torques t = c.update(s, 0.001);
  for (int i = 0; i < kDof; ++i) EXPECT_NEAR(t.tau[i], 1.0, 1e-9);
  // a measured deviation is pushed back with K_p
  s.q[0] += 0.01;
  s.time_us += 1000;
  const Torques t2 = c.update(s, 0.001);
  EXPECT_LT(t2.tau[0], 1.0 - 0.5 * 600 * 0.01 * 0.1);  // rate-limited, but clearly restoring
}

// Threaded mode under contention: a producer thread submits goals as fast as it can while the
// control loop runs; the newest goal must arrive (nothing lost at the end) and no torn values.
// Run this under ThreadSanitizer too (see the report / README).
TEST(JointImpedance, ThreadedHandOverDeliversTheNewestGoal) {
  FakeModel model;
  JointImpedanceConfig cfg = lockstepConfig();
  cfg.threaded = true;
  cfg.safety.goal_max_age_s = 0;  // the producer's stamps are not robot time
  cfg.safety.goal_timeout_s = 0;
  JointImpedanceController c(kin(), model, cfg);
  PerfectRobot r(start());
  r.step(c);
  const Eigen::Isometry3d g0 = kin().forward(start());
  std::atomic<bool> done{false};
  std::thread producer([&] {
    for (int k = 1; k <= 2000; ++k) {
      Eigen::Isometry3d g = g0;
      g.translation().y() += 1e-5 * k;
      c.submitGoal(k, g);
    }
    done = true;
  });
  uint64_t last_seq = 0;
  int64_t last_utime = 0;
  while (!done) {
    r.step(c);
    const auto& t = c.telemetry();
    EXPECT_GE(t.goal_seq, last_seq);  // never goes back to an older goal
    EXPECT_GE(t.goal_utime, last_utime);
    last_seq = t.goal_seq;
    last_utime = t.goal_utime;
  }
  producer.join();
  // let the IK thread finish the last one
  for (int k = 0; k < 20000 && c.telemetry().goal_utime != 2000; ++k) {
    r.step(c);
    std::this_thread::yield();
  }
  EXPECT_EQ(c.telemetry().goal_utime, 2000);  // the newest goal was not lost
  const SafetyCounters sc = c.counters();
  EXPECT_EQ(sc.goals_received, 2000u);
  EXPECT_GE(sc.goals_accepted, 1u);
  c.stop();
}

namespace {
struct StreamRun {
  double max_goal_step = 0;   ///< largest change of the joint goal in use between two cycles (rad)
  Vec7 q_end = Vec7::Zero();
  int64_t last_tag_sent = -1;
  SafetyCounters counters;
  bool holding = false;
};

/// Goals g(t) at 100 Hz for t_s (tag = goal index), then 1 s without goals but the watchdog off.
template <class Goal>
StreamRun stream(JointImpedanceConfig cfg, double t_s, Goal goal) {
  FakeModel model;
  cfg.safety.goal_timeout_s = 0;  // only the branch guard may hold the arm
  JointImpedanceController c(kin(), model, cfg);
  PerfectRobot r(start());
  r.step(c);
  StreamRun out;
  Vec7 q_goal = c.telemetry().q_goal;
  for (int k = 0; k < int(1000 * (t_s + 1.0)); ++k) {
    if (k % 10 == 0 && k < int(1000 * t_s)) c.submitGoal(r.s.time_us, goal(1e-3 * k), out.last_tag_sent = k / 10);
    r.step(c);
    out.max_goal_step = std::max(out.max_goal_step, (c.telemetry().q_goal - q_goal).cwiseAbs().maxCoeff());
    q_goal = c.telemetry().q_goal;
  }
  out.q_end = r.s.q;
  out.counters = c.counters();
  out.holding = c.telemetry().holding;
  return out;
}
}  // namespace

// The paper study's arm-branch switch: a goal stream rolling the probe about its axis drives the
// last joint into its limit; the goals stay continuous (5 mrad apart), but past the limit the IK
// finds them only on another arm branch (the random restarts): the joint goal jumps by more than
// a radian. With the guard (safety.max_ik_step_rad) that solution is not used: the goals are
// counted and the arm holds at the wrist limit. Without it the arm swings over.
TEST(JointImpedance, AnArmBranchSwitchOfTheIkIsNotFollowed) {
  const Eigen::Isometry3d g0 = kin().forward(start());
  const double roll_rate = 0.5;  // rad/s about the flange z axis (joint 7's axis)
  auto roll = [&](double t) { return Eigen::Isometry3d(g0 * Eigen::AngleAxisd(roll_rate * t, Eigen::Vector3d::UnitZ())); };
  JointImpedanceConfig off = lockstepConfig();
  off.safety.max_ik_step_rad = 0;
  const StreamRun swing = stream(off, 8.0, roll);
  const StreamRun held = stream(lockstepConfig(), 8.0, roll);
  std::printf("roll into the wrist limit: unguarded largest joint-goal step %.2f rad (q7 at the end %.2f); "
              "guarded %.3f rad (q7 %.2f), %llu goals held; %s\n", swing.max_goal_step, swing.q_end[6],
              held.max_goal_step, held.q_end[6], (unsigned long long)held.counters.rejected_ik_branch,
              held.counters.summary().c_str());
  ASSERT_GT(swing.max_goal_step, 1.0) << "the goal sequence did not produce a branch switch";
  EXPECT_EQ(swing.counters.rejected_ik_branch, 0u);
  EXPECT_LE(held.max_goal_step, lockstepConfig().safety.max_ik_step_rad);  // the joint goal never jumps
  EXPECT_GT(held.counters.rejected_ik_branch, 0u);
  EXPECT_TRUE(held.holding);
  const double q7_max = kin().qMax()[6] - lockstepConfig().safety.joint_margin_rad;
  EXPECT_NEAR(held.q_end[6], q7_max, 0.02);  // it rolled up to the wrist limit and held there
  const SafetyCounters& c = held.counters;
  EXPECT_EQ(c.rejected_ik_branch + c.goals_accepted + c.rejected_ik + c.rejected_jump, c.goals_received);
}

// The guard bounds the step between consecutive solutions, not the motion: a continuous stream
// that turns the arm 2.5 rad about the base (more than max_ik_step_rad in the joints) is followed.
TEST(JointImpedance, AFarButContinuousMotionIsFollowedByTheBranchGuard) {
  const Eigen::Isometry3d g0 = kin().forward(start());
  const double yaw_rate = 0.5;  // rad/s about the base's vertical axis
  auto turn = [&](double t) { return Eigen::Isometry3d(Eigen::AngleAxisd(yaw_rate * t, Eigen::Vector3d::UnitZ()) * g0); };
  const JointImpedanceConfig cfg = lockstepConfig();
  const StreamRun r = stream(cfg, 5.0, turn);
  const double err = poseError(turn(5.0 - 0.01), kin().forward(r.q_end)).head<3>().norm();
  const double moved = (r.q_end - start()).cwiseAbs().maxCoeff();
  std::printf("2.5 rad turn about the base: joints moved up to %.2f rad, largest joint-goal step %.3f rad, "
              "final error %.2g m; %s\n", moved, r.max_goal_step, err, r.counters.summary().c_str());
  EXPECT_GT(moved, 1.2 * cfg.safety.max_ik_step_rad);
  EXPECT_EQ(r.counters.rejected_ik_branch, 0u);
  EXPECT_EQ(r.counters.goals_accepted, r.counters.goals_received);
  EXPECT_FALSE(r.holding);
  EXPECT_LT(err, 1e-4);
}
