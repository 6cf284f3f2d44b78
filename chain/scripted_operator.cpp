#include "chain/scripted_operator.hpp"

#include <algorithm>

#include "chain/follower.hpp"

namespace vhmmt::chain {

ScriptedOperator::ScriptedOperator(std::vector<Waypoint> waypoints, const Eigen::Isometry3d& sTp_script,
                                   double align_time_s, double press_depth_m)
    : wps_(std::move(waypoints)), sTp_(sTp_script), align_s_(align_time_s), press_m_(press_depth_m) {}

Eigen::Isometry3d ScriptedOperator::scriptProbe(double t) const {
  double force;
  Eigen::Isometry3d pTu = scriptedProbePose(wps_, t, &force);
  if (pTu.translation().z() < 0.002) pTu.translation().z() -= press_m_;
  return sTp_ * pTu;
}

// the lead-in is a path of the probe (s), so that an indexing during it leaves it in place
Eigen::Isometry3d ScriptedOperator::probeAt(const Percept& p, double t) {
  const Eigen::Isometry3d first = scriptProbe(0.0);
  if (lead_s_ < 0.0) {  // teleoperation begins: move from where the stylus is
    lead_from_ = p.sTm * p.device.mTh;
    const Eigen::Isometry3d first_m = p.sTm.inverse() * first;  // measured at the stylus, as it moves
    const double dist = (first_m.translation() - p.device.mTh.translation()).norm();
    const double angle = Eigen::AngleAxisd(p.device.mTh.linear().transpose() * first_m.linear()).angle();
    lead_s_ = std::max(dist / kLeadInSpeedMps, angle / kLeadInRateRadps);
  }
  if (t >= lead_s_) return scriptProbe(t - lead_s_);
  const double u = t / lead_s_, s = u * u * (3.0 - 2.0 * u);
  Eigen::Isometry3d h = Eigen::Isometry3d::Identity();
  h.translation() = lead_from_.translation() + s * (first.translation() - lead_from_.translation());
  h.linear() = Eigen::Quaterniond(lead_from_.linear()).slerp(s, Eigen::Quaterniond(first.linear())).toRotationMatrix();
  return h;
}

bool ScriptedOperator::startClutch(const Percept& p, const Eigen::Isometry3d& mTh, double now_s) {
  const Eigen::Vector3d c = p.workspace_center_m, half = kIndexAtFraction * p.workspace_half_extent_m;
  if ((half.array() <= 0.0).any()) return false;  // no workspace known
  const Eigen::Vector3d d = mTh.translation() - c;
  if ((d.array().abs() <= half.array()).all()) return false;
  // on release the target moves with the stylus: from + d' with d' the target's offset now
  const Eigen::Vector3d from = p.device.mTh.translation();
  const Eigen::Vector3d to = (from - d).cwiseMax(c - half).cwiseMin(c + half);
  if ((to - from).norm() < kMinIndexMoveM) return false;
  clutch_ = {1, now_s, (to - from).norm() / kLeadInSpeedMps, from, to, Eigen::Quaterniond(p.device.mTh.linear())};
  return true;
}

bool ScriptedOperator::clutchStep(const Percept& p, double now_s, Action& a) {
  Clutch& c = clutch_;
  a.step = "indexing";
  a.hand.orientation = c.orientation;
  a.hand.position_m = c.to_m;
  if (c.stage == 2) {  // released: the station re-indexes T_off; the next sTm is the new one
    if (p.fsm_state != expert::TeleopState::Teleoperation) return false;
    paused_s_ += now_s - c.t0_s;
    c.stage = 0;
    return true;
  }
  const double u = std::min(1.0, (now_s - c.t0_s) / c.move_s), s = u * u * (3.0 - 2.0 * u);
  a.hand.position_m = c.from_m + s * (c.to_m - c.from_m);
  a.hand.buttons = expert::kButtonIndex;
  const bool settled = u >= 1.0 && (p.device.mTh.translation() - c.to_m).norm() < kIndexSettleM;
  const bool held = p.fsm_state == expert::TeleopState::Indexing;  // the station has seen the press
  const double late = now_s - c.t0_s - c.move_s;  // the station never took the press: give up too
  if ((held && (settled || late > kIndexSettleTimeoutS)) || late > 2.0 * kIndexSettleTimeoutS) {
    c.stage = 2;
    a.hand.buttons = 0;
  }
  return false;
}

Action ScriptedOperator::act(const Percept& p) {
  Action a;
  if (start_ < 0) start_ = p.utime;
  if (p.fsm_state != expert::TeleopState::Teleoperation && p.fsm_state != expert::TeleopState::Indexing) {
    a.hand = alignmentHand(p);
    a.step = "alignment";
    return a;
  }
  const double now = toSeconds(p.utime - start_);
  if (teleop_start_s_ < 0.0) teleop_start_s_ = now;
  if (clutch_.stage > 0 && !clutchStep(p, now, a)) return a;
  // the script's clock: time since the alignment ended (the time allowed for it, or the
  // station's alignment if that took longer: a long delay brings the measured probe late), less
  // the time spent indexing
  const double t = std::max(0.0, now - std::max(align_s_, teleop_start_s_) - paused_s_);
  const Eigen::Isometry3d mTh = p.sTm.inverse() * probeAt(p, t);
  if (startClutch(p, mTh, now)) {
    clutchStep(p, now, a);
    return a;
  }
  a.hand.position_m = mTh.translation();
  a.hand.orientation = Eigen::Quaterniond(mTh.linear());
  a.step = t < lead_s_ ? "lead-in" : "script";
  return a;
}

expert::HandTarget alignmentHand(const Percept& p) {
  expert::HandTarget h;
  const Eigen::Isometry3d want = p.sTm.inverse() * p.sTu_measured;
  h.position_m = p.workspace_center_m;
  h.orientation = Eigen::Quaterniond(want.linear());
  return h;
}

Action AligningOperator::act(const Percept& p) {
  Action a = inner_->act(p);
  if (p.fsm_state == expert::TeleopState::Idle || p.fsm_state == expert::TeleopState::Alignment) {
    a.hand = alignmentHand(p);
    a.step = "alignment";
    a.finished = false;
  }
  return a;
}

}  // namespace vhmmt::chain
