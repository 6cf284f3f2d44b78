#include "chain/scripted_operator.hpp"

#include <algorithm>

#include "chain/follower.hpp"

namespace vhmmt::chain {

ScriptedOperator::ScriptedOperator(std::vector<Waypoint> waypoints, const Eigen::Isometry3d& sTp_script,
                                   double align_time_s, double press_depth_m)
    : wps_(std::move(waypoints)), sTp_(sTp_script), align_s_(align_time_s), press_m_(press_depth_m) {}

Eigen::Isometry3d ScriptedOperator::scriptHand(const Eigen::Isometry3d& sTm, double t) const {
  double force;
  Eigen::Isometry3d pTu = scriptedProbePose(wps_, t, &force);
  if (pTu.translation().z() < 0.002) pTu.translation().z() -= press_m_;
  return sTm.inverse() * sTp_ * pTu;
}

Eigen::Isometry3d ScriptedOperator::handAt(const Percept& p, double t) {
  const Eigen::Isometry3d first = scriptHand(p.sTm, 0.0);
  if (lead_s_ < 0.0) {  // teleoperation begins: move from where the stylus is
    lead_from_ = p.device.mTh;
    const double dist = (first.translation() - lead_from_.translation()).norm();
    const double angle = Eigen::AngleAxisd(lead_from_.linear().transpose() * first.linear()).angle();
    lead_s_ = std::max(dist / kLeadInSpeedMps, angle / kLeadInRateRadps);
  }
  if (t >= lead_s_) return scriptHand(p.sTm, t - lead_s_);
  const double u = t / lead_s_, s = u * u * (3.0 - 2.0 * u);
  Eigen::Isometry3d h = Eigen::Isometry3d::Identity();
  h.translation() = lead_from_.translation() + s * (first.translation() - lead_from_.translation());
  h.linear() = Eigen::Quaterniond(lead_from_.linear()).slerp(s, Eigen::Quaterniond(first.linear())).toRotationMatrix();
  return h;
}

Action ScriptedOperator::act(const Percept& p) {
  Action a;
  if (start_ < 0) start_ = p.utime;
  if (p.fsm_state != expert::TeleopState::Teleoperation) {
    a.hand = alignmentHand(p);
    a.step = "alignment";
    return a;
  }
  // the script's clock: time since the phase started, less the time allowed for alignment
  const double t = std::max(0.0, toSeconds(p.utime - start_) - align_s_);
  const Eigen::Isometry3d mTh = handAt(p, t);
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
