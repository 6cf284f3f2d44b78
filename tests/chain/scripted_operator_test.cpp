// The scripted operator's hand: at teleoperation start it moves from where the stylus is to the
// first waypoint at a person's speed (it used to hand the device a target ~10 cm away at once,
// which the device slewed in ~60 ms: the goals then jumped past the link's guard), and then
// follows the script with the waypoints' own spacing.
#include <gtest/gtest.h>

#include <cmath>

#include "chain/follower.hpp"
#include "chain/scripted_operator.hpp"

namespace vhmmt::chain {
namespace {

std::vector<Waypoint> script() {
  Waypoint a, b;
  a.t_s = 0.0;
  a.xyz_p = Eigen::Vector3d(-0.045, 0.010, 0.020);
  a.rpy = Eigen::Vector3d(0, 0, 1.5708);
  b.t_s = 2.0;
  b.xyz_p = Eigen::Vector3d(-0.045, 0.030, 0.020);
  b.rpy = a.rpy;
  return {a, b};
}

Percept teleopPercept(double t_s, const Eigen::Isometry3d& mTh) {
  Percept p;
  p.utime = utime_t(std::llround(t_s * 1e6));
  p.fsm_state = expert::TeleopState::Teleoperation;
  p.device.mTh = mTh;
  p.sTm.translation() = Eigen::Vector3d(0.5, 0.0, 0.06);  // a handle motion of 1 m moves the probe 1 m
  return p;
}

Eigen::Isometry3d handAt(ScriptedOperator& op, double t, const Eigen::Isometry3d& mTh) {
  const Action a = op.act(teleopPercept(t, mTh));
  Eigen::Isometry3d h = Eigen::Isometry3d::Identity();
  h.translation() = a.hand.position_m;
  h.linear() = a.hand.orientation.toRotationMatrix();
  return h;
}

/// The script's own hand target at script time t (sTp = identity, no press above 2 mm).
Eigen::Isometry3d scriptTarget(double t) {
  double force;
  return teleopPercept(0.0, {}).sTm.inverse() * scriptedProbePose(script(), t, &force);
}

struct Move {
  double arrive_s = -1.0, peak_mps = 0.0, peak_radps = 0.0;
};

/// Feeds percepts every dt with the stylus held at `held`; when does the hand reach the first
/// waypoint, and how fast does it move on the way?
Move leadIn(const Eigen::Isometry3d& held, double dt = 0.01) {
  ScriptedOperator op(script(), Eigen::Isometry3d::Identity(), 0.0, 0.004);
  Move m;
  Eigen::Isometry3d prev = handAt(op, 0.0, held);
  EXPECT_LT((prev.translation() - held.translation()).norm(), 1e-9) << "the hand starts where the stylus is";
  const Eigen::Isometry3d first = scriptTarget(0.0);
  for (double t = dt; t < 8.0 && m.arrive_s < 0.0; t += dt) {
    const Eigen::Isometry3d h = handAt(op, t, held);
    m.peak_mps = std::max(m.peak_mps, (h.translation() - prev.translation()).norm() / dt);
    m.peak_radps = std::max(m.peak_radps, Eigen::AngleAxisd(prev.linear().transpose() * h.linear()).angle() / dt);
    prev = h;
    const double angle = Eigen::AngleAxisd(first.linear().transpose() * h.linear()).angle();
    if ((h.translation() - first.translation()).norm() < 1e-5 && angle < 1e-4) m.arrive_s = t;
  }
  return m;
}

TEST(ScriptedOperator, MovesToTheFirstWaypointAtAPersonsSpeed) {
  // 12 cm away, turned like the first waypoint: the translation sets the time
  Eigen::Isometry3d held = scriptTarget(0.0);
  held.translation() += Eigen::Vector3d(0.10, 0.04, 0.05);
  const double dist = 0.10 * std::sqrt(1.0 + 0.16 + 0.25);
  const Move m = leadIn(held);
  std::printf("lead-in %.3f m: arrives after %.2f s, peak %.3f m/s\n", dist, m.arrive_s, m.peak_mps);
  ASSERT_GT(m.arrive_s, 0.0) << "the hand never reached the first waypoint";
  EXPECT_NEAR(m.arrive_s, dist / ScriptedOperator::kLeadInSpeedMps, 0.02);
  EXPECT_LT(m.peak_mps, 1.5 * ScriptedOperator::kLeadInSpeedMps * 1.01);  // smoothstep: 1.5x the mean
  // at the same place but turned by 1.2 rad: the rotation sets the time
  Eigen::Isometry3d turned = scriptTarget(0.0);
  turned.linear() = turned.linear() * Eigen::AngleAxisd(1.2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Move r = leadIn(turned);
  std::printf("lead-in 1.2 rad: arrives after %.2f s, peak %.3f rad/s\n", r.arrive_s, r.peak_radps);
  EXPECT_NEAR(r.arrive_s, 1.2 / ScriptedOperator::kLeadInRateRadps, 0.02);
  EXPECT_LT(r.peak_radps, 1.5 * ScriptedOperator::kLeadInRateRadps * 1.01);
}

TEST(ScriptedOperator, TheScriptStartsOnArrivalWithItsOwnSpacing) {
  Eigen::Isometry3d held = scriptTarget(0.0);
  held.translation().x() += 0.08;
  const double lead = 0.08 / ScriptedOperator::kLeadInSpeedMps;
  ScriptedOperator op(script(), Eigen::Isometry3d::Identity(), 0.0, 0.004);
  EXPECT_EQ(op.act(teleopPercept(0.0, held)).step, "lead-in");
  for (double t : {0.0, 1.0, 2.0})  // script time t = lead + t
    EXPECT_LT((handAt(op, lead + t, held).translation() - scriptTarget(t).translation()).norm(), 1e-6) << t;
  // a stylus already at the first waypoint: no lead-in
  ScriptedOperator at(script(), Eigen::Isometry3d::Identity(), 0.0, 0.004);
  EXPECT_EQ(at.act(teleopPercept(0.0, scriptTarget(0.0))).step, "script");
  EXPECT_LT((handAt(at, 1.0, scriptTarget(0.0)).translation() - scriptTarget(1.0).translation()).norm(), 1e-9);
}

}  // namespace
}  // namespace vhmmt::chain
