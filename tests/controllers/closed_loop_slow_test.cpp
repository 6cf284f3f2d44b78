// Stress test of Algorithm 1 on the MuJoCo robot: 10,000 random goals (a random walk over and
// into the phantom, plus NaN, non-rotation, unreachable, stale and far-jump goals) must never
// violate the torque, torque-rate or joint limits (the robot runs with limit_rate = false, so a
// violation throws a reflex), the joint velocity limits or the contact-force bound.
#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <cstdio>

#include "controllers/joint_impedance.hpp"
#include "controllers/rng.hpp"
#include "sim/robot.hpp"
#include "sim/world.hpp"

using namespace vhmmt;
using ctrl::Vec7;

namespace {
Eigen::Isometry3d pose(const Eigen::Vector3d& p, double rx, double ry, double rz) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(rz, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(ry, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(rx, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = p;
  return T;
}
}  // namespace

TEST(ClosedLoopStress, TenThousandRandomGoalsNeverViolateLimits) {
  const ctrl::Kinematics kin = ctrl::Kinematics::fromUrdf("models/panda/panda_probe.urdf");
  sim::WorldConfig wc;
  wc.urdf_path = "models/panda/panda_probe.urdf";
  wc.phantom_path = "models/phantom/branched_vessel.yaml";
  Eigen::Vector3d p(0.5, 0.0, 0.30);
  {
    const ctrl::InverseKinematics ik(kin);
    Vec7 home;
    home << 0, 0, 0, -1.5708, 0, 1.5708, -0.7854;
    const auto r = ik.solve(pose(p, 0, 0, 0), home);
    ASSERT_TRUE(r.success);
    for (int i = 0; i < 7; ++i) wc.initial_q[i] = r.q[i];
  }
  sim::World world(wc);
  sim::RobotConfig rc;
  rc.limit_rate = false;  // a violation throws
  sim::Robot robot(world, rc);
  ctrl::JointImpedanceConfig cfg;
  cfg.ik.max_attempts = 40;  // unreachable goals then cost ~1-2 ms each
  ctrl::JointImpedanceController ctl(kin, robot.model(), cfg);
  const auto cb = ctl.callback();

  ctrl::Rng rng(2024);
  const int n_goals = 10000, cycles_per_goal = 10;  // a goal every 10 ms: 100 s of robot time
  double rx = 0, ry = 0, rz = 0;
  double f_max = 0, dq_ratio_max = 0;
  int f_max_goal = -1;
  Eigen::Vector3d f_max_p = p;
  int kinds[6] = {0, 0, 0, 0, 0, 0};
  const Vec7 vmax = (Vec7() << 2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61).finished();
  for (int g = 0; g < n_goals; ++g) {
    const int64_t now = robot.lastState().time_us;
    const double r = rng.uniform();
    Eigen::Isometry3d goal;
    int64_t stamp = now;
    if (r < 0.03) {  // NaN
      goal = pose(p, rx, ry, rz);
      goal.translation().y() = std::nan("");
      ++kinds[1];
    } else if (r < 0.05) {  // not a rotation
      goal = pose(p, rx, ry, rz);
      goal.linear() *= 1.3;
      ++kinds[2];
    } else if (r < 0.08) {  // unreachable (but not a jump: just beyond reach is caught by IK)
      goal = pose(Eigen::Vector3d(rng.uniform(0.9, 1.5), rng.uniform(-0.5, 0.5), 0.3), 0, 0, 0);
      ++kinds[3];
    } else if (r < 0.11) {  // far jump
      goal = pose(Eigen::Vector3d(rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6),
                                  rng.uniform(0.1, 0.8)),
                  rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3));
      ++kinds[4];
    } else if (r < 0.12) {  // stale
      goal = pose(p, rx, ry, rz);
      stamp = now - 1000000;
      ++kinds[5];
    } else {  // random walk over and into the phantom (probe face down to 3 cm into the gel)
      // steps of up to 3 mm per axis per 10 ms: up to ~0.5 m/s, a brisk teleoperation
      p += Eigen::Vector3d(rng.uniform(-0.003, 0.003), rng.uniform(-0.003, 0.003),
                           rng.uniform(-0.003, 0.003));
      p = p.cwiseMax(Eigen::Vector3d(0.35, -0.15, 0.19)).cwiseMin(Eigen::Vector3d(0.65, 0.15, 0.40));
      rx = std::clamp(rx + rng.uniform(-0.005, 0.005), -0.3, 0.3);
      ry = std::clamp(ry + rng.uniform(-0.005, 0.005), -0.3, 0.3);
      rz = std::clamp(rz + rng.uniform(-0.01, 0.01), -0.6, 0.6);
      goal = pose(p, rx, ry, rz);
      ++kinds[0];
    }
    ctl.submitGoal(stamp, goal);
    for (int c = 0; c < cycles_per_goal; ++c) {
      ASSERT_NO_THROW(robot.controlOnce(cb)) << "goal " << g << " cycle " << c;
      const ctrl::RobotState& s = robot.lastState();
      for (int i = 0; i < 7; ++i) dq_ratio_max = std::max(dq_ratio_max, std::fabs(s.dq[i]) / vmax[i]);
      const double f = s.O_F_ext_hat_K.head<3>().norm();
      if (f > f_max) {
        f_max = f;
        f_max_goal = g;
        f_max_p = p;
      }
    }
  }
  const ctrl::SafetyCounters sc = ctl.counters();
  std::printf("stress: %d walk, %d NaN, %d non-rotation, %d unreachable, %d far, %d stale goals\n"
              "        max |dq|/v_max %.3f, max |F| %.1f N (limit %.0f N), robot clipped %llu cycles\n"
              "        %s\n",
              kinds[0], kinds[1], kinds[2], kinds[3], kinds[4], kinds[5], dq_ratio_max, f_max,
              cfg.safety.force_limit_n, (unsigned long long)robot.clippedCycles(), sc.summary().c_str());
  std::printf("        max force at goal %d, walk point (%.3f %.3f %.3f)\n", f_max_goal, f_max_p.x(),
              f_max_p.y(), f_max_p.z());
  EXPECT_LT(dq_ratio_max, 1.0);
  EXPECT_LT(f_max, 2.0 * cfg.safety.force_limit_n);
  EXPECT_EQ(sc.goals_received, uint64_t(n_goals));
  EXPECT_EQ(sc.rejected_invalid, uint64_t(kinds[1] + kinds[2]));
  EXPECT_GE(sc.rejected_ik + sc.rejected_jump, uint64_t(kinds[3]));
  EXPECT_GE(sc.rejected_jump, uint64_t(kinds[4]) / 2);
  EXPECT_EQ(sc.rejected_stale, uint64_t(kinds[5]) + sc.rejected_no_state);
  EXPECT_LE(sc.rejected_no_state, 1u);  // the first goal, submitted before the first cycle
  EXPECT_GT(sc.goals_accepted, uint64_t(kinds[0]) * 9 / 10);
}
