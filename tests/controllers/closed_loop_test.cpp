// Closed-loop tests of the follower controllers on the MuJoCo robot (sim::Robot), lockstep.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "controllers/cartesian_impedance.hpp"
#include "controllers/joint_impedance.hpp"
#include "sim/robot.hpp"
#include "sim/world.hpp"

using namespace vhmmt;
using ctrl::Vec7;

namespace {

const ctrl::Kinematics& kin() {
  static const ctrl::Kinematics k = ctrl::Kinematics::fromUrdf("models/panda/panda_probe.urdf");
  return k;
}

Eigen::Isometry3d downPose(const Eigen::Vector3d& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  T.translation() = p;
  return T;
}

Vec7 home() {
  Vec7 q;
  q << 0, 0, 0, -1.5708, 0, 1.5708, -0.7854;
  return q;
}

/// A world whose robot starts at the IK solution of sTf (closest to home).
sim::WorldConfig worldAt(const Eigen::Isometry3d& sTf) {
  sim::WorldConfig wc;
  wc.urdf_path = "models/panda/panda_probe.urdf";
  wc.phantom_path = "models/phantom/branched_vessel.yaml";
  const ctrl::InverseKinematics ik(kin());
  const ctrl::IkResult r = ik.solve(sTf, home());
  EXPECT_TRUE(r.success) << r.message;
  for (int i = 0; i < 7; ++i) wc.initial_q[i] = r.q[i];
  return wc;
}

struct Circle {
  Eigen::Vector3d c{0.5, 0.0, 0.30};  // flange; the probe face is 0.16 m lower: free space
  double radius = 0.025;              // a 5 cm (diameter) circle
  double speed = 0.1;                 // m/s
  double ramp_s = 0.5;                // speed ramps up over this time
  /// Arc length travelled at time t (s) with a smooth speed ramp.
  double arc(double t) const {
    if (t < ramp_s) return speed * (t * t / (2 * ramp_s));
    return speed * (ramp_s / 2 + (t - ramp_s));
  }
  Eigen::Vector3d at(double t) const {
    const double a = arc(t) / radius;
    return c + radius * Eigen::Vector3d(std::cos(a) - 1.0, std::sin(a), 0.0);
  }
};

}  // namespace

TEST(ClosedLoop, Algorithm1TracksA5cmCircleAt10cmPerSecond) {
  const Circle circle;
  sim::World world(worldAt(downPose(circle.at(0))));
  sim::RobotConfig rc;
  rc.limit_rate = false;  // any limit violation throws
  sim::Robot robot(world, rc);
  ctrl::JointImpedanceConfig cfg;  // lockstep, defaults
  ctrl::JointImpedanceController ctl(kin(), robot.model(), cfg);
  const auto cb = ctl.callback();
  const double lap = 2 * M_PI * circle.radius / circle.speed;
  const int n = int((circle.ramp_s + lap + 0.3) * 1000);
  double se = 0, max_e = 0;
  int count = 0;
  for (int k = 0; k < n; ++k) {
    const double t = 1e-3 * k;
    const int64_t now = robot.lastState().time_us;
    ctl.submitGoal(now, downPose(circle.at(t)));
    ASSERT_NO_THROW(robot.controlOnce(cb)) << "cycle " << k;
    const double tm = t + 1e-3;  // state after the step
    if (tm > circle.ramp_s + 0.1 && tm < circle.ramp_s + 0.1 + lap) {
      const Eigen::Vector3d p = kin().forward(robot.readOnce().q).translation();
      const double e = (p - circle.at(tm)).norm();
      se += e * e;
      max_e = std::max(max_e, e);
      ++count;
    }
  }
  const double rms = std::sqrt(se / count);
  std::printf("circle r=%.3f m at %.2f m/s: RMS %.3f mm, max %.3f mm over %d cycles; %s\n",
              circle.radius, circle.speed, rms * 1e3, max_e * 1e3, count,
              ctl.counters().summary().c_str());
  RecordProperty("rms_mm", std::to_string(rms * 1e3));
  EXPECT_LT(rms, 1e-3);
  EXPECT_EQ(ctl.counters().rejected_ik, 0u);
  EXPECT_EQ(ctl.counters().torque_clips, 0u);
}

TEST(ClosedLoop, Algorithm1LimitsTheContactForceWithABackoff) {
  // press the probe 3 cm into the phantom: the back-off must keep the force near the limit
  const Eigen::Vector3d above(0.5, 0.0, 0.06 + 0.16 + 0.01);  // probe face 1 cm above the gel
  sim::World world(worldAt(downPose(above)));
  sim::RobotConfig rc;
  rc.limit_rate = false;
  sim::Robot robot(world, rc);
  ctrl::JointImpedanceConfig cfg;
  cfg.safety.force_limit_n = 20.0;
  ctrl::JointImpedanceController ctl(kin(), robot.model(), cfg);
  const auto cb = ctl.callback();
  double f_max = 0, f_end = 0;
  for (int k = 0; k < 3000; ++k) {
    const double t = 1e-3 * k;
    const double z = above.z() - std::min(1.0, t / 1.0) * 0.04;  // 1 cm to contact, 3 cm into it
    ctl.submitGoal(robot.lastState().time_us, downPose({above.x(), above.y(), z}));
    ASSERT_NO_THROW(robot.controlOnce(cb)) << "cycle " << k;
    const double f = robot.lastState().O_F_ext_hat_K.head<3>().norm();
    f_max = std::max(f_max, f);
    f_end = f;
  }
  std::printf("contact: max |F| %.1f N, final %.1f N (limit %.0f N); %s\n", f_max, f_end,
              cfg.safety.force_limit_n, ctl.counters().summary().c_str());
  // the torque-level cap holds the push at force_cap_fraction of the limit: the limit itself
  // is never exceeded (before the cap: peaks up to 2x the limit, force_limit_cycles > 0)
  EXPECT_GT(ctl.counters().force_cap_cycles, 0u);
  EXPECT_LE(f_max, 1.1 * cfg.safety.force_limit_n);
  EXPECT_GT(f_end, 0.6 * cfg.safety.force_limit_n);  // and it keeps pressing
  EXPECT_LT(f_end, 1.1 * cfg.safety.force_limit_n);
}

TEST(ClosedLoop, CartesianImpedanceReachesAGoalAndKeepsThePosture) {
  const Eigen::Vector3d p0(0.5, 0.0, 0.30);
  sim::World world(worldAt(downPose(p0)));
  sim::RobotConfig rc;
  rc.limit_rate = false;
  sim::Robot robot(world, rc);
  ctrl::CartesianImpedanceConfig cfg;
  cfg.k_trans = cfg.k_trans_normal = 1000;
  cfg.k_rot = cfg.k_rot_normal = 50;
  for (int i = 0; i < 7; ++i) cfg.q_rest[i] = world.config().initial_q[i];
  ctrl::CartesianImpedanceController ctl(kin(), robot.model(), cfg);
  const auto cb = ctl.callback();
  const Eigen::Vector3d p1 = p0 + Eigen::Vector3d(0.02, 0.02, -0.02);
  for (int k = 0; k < 3000; ++k) {
    ctl.submitGoal(robot.lastState().time_us, downPose(p1));
    ASSERT_NO_THROW(robot.controlOnce(cb)) << "cycle " << k;
  }
  const ctrl::RobotState s = robot.readOnce();
  const ctrl::Vec6 e = ctrl::poseError(downPose(p1), kin().forward(s.q));
  std::printf("cartesian: final error %.2f mm, %.4f rad; |dq| %.2e rad/s; %s\n",
              e.head<3>().norm() * 1e3, e.tail<3>().norm(), s.dq.norm(),
              ctl.counters().summary().c_str());
  // the imperfect friction compensation leaves a steady-state error (the paper's drift);
  // with 1000 N/m it stays at the millimetre level
  EXPECT_LT(e.head<3>().norm(), 5e-3);
  EXPECT_LT(e.tail<3>().norm(), 0.05);
  EXPECT_LT(s.dq.norm(), 0.01);
}
