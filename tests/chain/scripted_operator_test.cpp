// The scripted operator's hand: at teleoperation start it moves from where the stylus is to the
// first waypoint at a person's speed (it used to hand the device a target ~10 cm away at once,
// which the device slewed in ~60 ms: the goals then jumped past the link's guard), and then
// follows the script with the waypoints' own spacing. Where a target lies outside the device's
// workspace it indexes (the follower held, the stylus moved back) instead of handing the device a
// point beyond its end stops.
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

// The script's clock starts when the alignment ends: the time allowed for it, or the station's
// alignment if that takes longer (a long delay brings the measured probe late). It used to start
// align_time_s after the first percept whatever the station did, so an alignment that ended later
// began the lead-in part of the way through: at 1.5 s each way the hand target jumped ~8 cm at
// once and the probe followed at 1 m/s (command tracking RMS 14 mm, 2.4 mm now).
TEST(ScriptedOperator, ALateAlignmentStartsTheLeadInFromItsBeginning) {
  Eigen::Isometry3d held = scriptTarget(0.0);
  held.translation().x() += 0.08;
  const double align_s = 1.0, aligned_at = 2.5;  // the station's alignment ends 1.5 s late
  ScriptedOperator op(script(), Eigen::Isometry3d::Identity(), align_s, 0.004);
  Percept p = teleopPercept(0.0, held);
  p.fsm_state = expert::TeleopState::Alignment;
  EXPECT_EQ(op.act(p).step, "alignment");
  EXPECT_LT((handAt(op, aligned_at, held).translation() - held.translation()).norm(), 1e-9)
      << "the first target in teleoperation is where the stylus is";
  const double lead = 0.08 / ScriptedOperator::kLeadInSpeedMps;
  const Eigen::Isometry3d mid = handAt(op, aligned_at + 0.5 * lead, held);
  EXPECT_NEAR((mid.translation() - held.translation()).norm(), 0.04, 1e-6) << "half the way at half the time";
  EXPECT_LT((handAt(op, aligned_at + lead + 1.0, held).translation() - scriptTarget(1.0).translation()).norm(), 1e-6);
  // an alignment within the time allowed: the script starts at align_time_s, as before
  ScriptedOperator early(script(), Eigen::Isometry3d::Identity(), align_s, 0.004);
  EXPECT_EQ(early.act(p).step, "alignment");  // the phase begins at 0
  EXPECT_LT((handAt(early, 0.5, held).translation() - held.translation()).norm(), 1e-9);
  EXPECT_LT((handAt(early, align_s + lead + 1.0, held).translation() - scriptTarget(1.0).translation()).norm(), 1e-6);
}

/// The station's side of indexing, kinematically: the handle is where the hand puts it; while the
/// index button is held the probe stays at the pose of the press, and on release the mapping is
/// re-offset so that the handle commands that pose (the paper's T_off update, translation only).
struct KinematicStation {
  Eigen::Isometry3d sTm = teleopPercept(0.0, {}).sTm;
  Eigen::Isometry3d mTh = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d held_sTu = Eigen::Isometry3d::Identity();
  bool indexing = false;
  int indexings = 0;
  Percept percept(double t) const {
    Percept p = teleopPercept(t, mTh);
    p.sTm = sTm;
    p.fsm_state = indexing ? expert::TeleopState::Indexing : expert::TeleopState::Teleoperation;
    p.workspace_half_extent_m = Eigen::Vector3d(0.080, 0.060, 0.060);
    return p;
  }
  Eigen::Isometry3d commanded() const { return indexing ? held_sTu : sTm * mTh; }
  void apply(const Action& a) {
    const bool press = (a.hand.buttons & expert::kButtonIndex) != 0;
    if (press && !indexing) held_sTu = sTm * mTh, ++indexings;
    mTh.translation() = a.hand.position_m;
    mTh.linear() = a.hand.orientation.toRotationMatrix();
    if (!press && indexing) sTm = held_sTu * mTh.inverse();
    indexing = press;
  }
};

TEST(ScriptedOperator, IndexesInsteadOfLeavingTheWorkspace) {
  // a first waypoint 12 cm away and a second 20 mm on: the lead-in alone leaves the 120 mm box
  KinematicStation st;
  Eigen::Isometry3d start = scriptTarget(0.0);
  start.translation() += Eigen::Vector3d(0.10, 0.04, 0.05);
  st.mTh = start;
  st.mTh.translation() = Eigen::Vector3d::Zero();  // the stylus at the workspace centre
  st.sTm.translation() += start.translation();      // commanding the probe 12 cm from the waypoint
  ScriptedOperator op(script(), Eigen::Isometry3d::Identity(), 0.0, 0.004);
  const double dt = 1.0 / 30.0;
  Eigen::Vector3d prev = st.commanded().translation();
  double worst_step = 0.0, worst_out = -1.0;
  for (double t = 0.0; t < 8.0; t += dt) {
    const Action a = op.act(st.percept(t));
    const Eigen::Vector3d over = a.hand.position_m.cwiseAbs() - Eigen::Vector3d(0.080, 0.060, 0.060);
    worst_out = std::max(worst_out, over.maxCoeff());
    st.apply(a);
    worst_step = std::max(worst_step, (st.commanded().translation() - prev).norm());
    prev = st.commanded().translation();
  }
  std::printf("indexings %d, largest probe step %.2f mm per %.0f ms, stylus at most %.1f mm inside the end stops\n",
              st.indexings, 1e3 * worst_step, 1e3 * dt, -1e3 * worst_out);
  EXPECT_GE(st.indexings, 1);
  EXPECT_LT(worst_out, 0.0) << "a stylus target beyond the end stops";
  // no jump at a release: the probe never moves faster than the lead-in's smoothstep peak
  EXPECT_LT(worst_step, 1.5 * ScriptedOperator::kLeadInSpeedMps * dt * 1.05);
  // and the script is carried out: the probe ends at the last waypoint
  const Eigen::Isometry3d last_s = teleopPercept(0.0, {}).sTm * scriptTarget(10.0);
  EXPECT_LT((st.commanded().translation() - last_s.translation()).norm(), 1e-6);
}

}  // namespace
}  // namespace vhmmt::chain
