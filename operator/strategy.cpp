// Sonographer strategy: the task phases. Decisions are taken when no submovement runs and an
// observation that reflects the last move is usable (preview in VH-MMT, delayed live otherwise).
#include <algorithm>
#include <cmath>

#include "operator/sonographer.hpp"

namespace vhmmt::op {
namespace {
Eigen::Vector2d lateralAxis(double psi) { return {std::cos(psi), std::sin(psi)}; }
Eigen::Vector2d elevationalAxis(double psi) { return {std::sin(psi), -std::cos(psi)}; }
}  // namespace

const std::string& Sonographer::stepVessel() const {
  const TaskStep s = rec_.step();
  return (s == TaskStep::kSweepBranch || s == TaskStep::kLongBranch) ? cfg_.task.branch_vessel
                                                                     : cfg_.task.large_vessel;
}

Eigen::Vector2d Sonographer::beliefDirection(const std::string& vessel) const {
  const VesselLayout& v = layout_.vessel(vessel);
  const Eigen::Vector2d d = (v.centerline.back() - v.centerline.front()).head<2>().normalized();
  const double a = std::atan2(d.y(), d.x()) + belief_yaw_[vessel == cfg_.task.branch_vessel];
  return {std::cos(a), std::sin(a)};
}

double Sonographer::vesselAngle(const std::string& vessel) const {
  const Eigen::Vector2d d = beliefDirection(vessel);
  return std::atan2(d.y(), d.x());
}

double Sonographer::transverseAngle(const std::string& vessel) const {
  return vesselAngle(vessel) + M_PI / 2;
}

Eigen::Vector3d Sonographer::beliefPoint(const std::string& vessel, double x, double psi) const {
  const Eigen::Vector3d c = centerlineAtX(layout_.vessel(vessel), x);
  const Eigen::Vector2d d = beliefDirection(vessel), n(-d.y(), d.x());
  const Eigen::Vector2d xy = c.head<2>() + belief_offset_[vessel == cfg_.task.branch_vessel] * n;
  return {xy.x(), xy.y(), psi};
}

const Lumen* Sonographer::targetLumen(const ImageObservation& o) const {
  const TaskStep s = rec_.step() == TaskStep::kLongLarge ? TaskStep::kSweepLarge : rec_.step();
  return rec_.sweptLumen(o, s);
}

void Sonographer::enterStep(TaskStep s, double t) {
  motor_.setSweepVelocity(Eigen::Vector2d::Zero());
  confirm_live_ = false;
  search_k_ = 0;
  check_tries_ = 0;
  sweep_stopped_ = false;
  switch (s) {
    case TaskStep::kLongLarge:
    case TaskStep::kLongBranch: phase_ = Phase::kGross; break;
    case TaskStep::kSweepLarge:
    case TaskStep::kSweepBranch: phase_ = Phase::kRotateT; break;
    case TaskStep::kCentreBif: phase_ = Phase::kCentreBif; break;
    case TaskStep::kDone: phase_ = Phase::kIdle; break;
  }
  status_ = stepName(s);
}

bool Sonographer::moveBy(const Eigen::Vector3d& dq, double width_m, double t) {
  const Eigen::Vector3d q = motor_.q(t);
  const double use = cfg_.workspace_use;
  double f = 1.0;
  if (!insideWorkspace(handOf(q + dq, motor_.depth()), use)) {
    double lo = 0.0, hi = 1.0;
    for (int i = 0; i < 12; ++i) {
      const double m = 0.5 * (lo + hi);
      (insideWorkspace(handOf(q + m * dq, motor_.depth()), use) ? lo : hi) = m;
    }
    f = lo;
    if (f < 0.3) {
      startIndexing(t);
      return false;
    }
  }
  const double T = motor_.moveBy(f * dq, width_m, t);
  awaiting_s_ = t + T;
  return f >= 1.0;
}

bool Sonographer::moveTo(const Eigen::Vector3d& goal, double width_m, double t) {
  const Eigen::Vector3d q = motor_.q(t);
  Eigen::Vector3d dq = goal - q;
  // an image flipped left-right is the same view: of the two rolls, the nearer one, kept within
  // +-90 deg of the roll teleoperation started with (the hand's and the arm's comfortable range:
  // the Panda's last joint cannot turn the probe a full turn)
  double psi = q.z() + std::remainder(dq.z(), M_PI);
  if (psi - psi0_ > M_PI / 2 + 1e-6) psi -= M_PI;
  if (psi - psi0_ < -M_PI / 2 - 1e-6) psi += M_PI;
  psi = rollTheWristCanFollow(q.z(), psi);
  dq.z() = psi - q.z();
  return moveBy(dq, width_m, t);
}

double Sonographer::rollTheWristCanFollow(double psi_now, double psi) const {
  // turning the last joint by d turns the probe about the surface normal by c d
  const double c = wrist_axis_s_.dot(sTp_.linear().col(2));
  if (wrist_max_ <= wrist_min_ || std::fabs(c) < 0.5) return psi;
  // the console's wrist angle goes with the measured roll, not with the commanded one
  const double from_measured = std::remainder(psi_now - wrist_psi_, 2 * M_PI);
  auto inside = [&](double target) {
    const double q7 = wrist_q_ + (from_measured + target - psi_now) / c;
    return q7 > wrist_min_ + cfg_.wrist_margin_rad && q7 < wrist_max_ - cfg_.wrist_margin_rad;
  };
  if (inside(psi)) return psi;
  const double other = psi + (psi > psi_now ? -M_PI : M_PI);
  return inside(other) ? other : psi;
}

void Sonographer::correctLateral(double off, double width_m, double t) {
  const double psi = motor_.q(t).z();
  Eigen::Vector3d dq = Eigen::Vector3d::Zero();
  dq.head<2>() = off * lateralAxis(psi);
  rec_.addCorrection();
  moveBy(dq, width_m, t);
}

void Sonographer::accept(bool from_preview, double t) {
  if (vh_ && from_preview) {
    confirm_live_ = true;  // the preview says yes; the live image must show it too
    return;
  }
  confirm_live_ = false;
  not_before_s_ = t + subject_.view_check_s;
}

double Sonographer::longitudinalX(bool branch) const {
  const double half_w = last_width_m_ > 0 ? 0.5 * last_width_m_ : 0.019;
  return branch ? cfg_.task.branch_view_x_m : layout_.view_switch_x_m - half_w - cfg_.task.view_margin_m;
}

void Sonographer::gross(double t) {
  const bool branch = rec_.step() == TaskStep::kLongBranch;
  const std::string& v = stepVessel();
  const double x = longitudinalX(branch);
  if (moveTo(beliefPoint(v, x, transverseAngle(v)), 0.005, t)) phase_ = Phase::kCentreT;
}

void Sonographer::rotateTo(double psi, Phase next, double t) {
  const Eigen::Vector3d q = motor_.q(t);
  if (moveTo(Eigen::Vector3d(q.x(), q.y(), psi), 0.1 * kRotationLeverM, t)) {
    phase_ = next;
    check_tries_ = 0;
    check_origin_ = Eigen::Vector3d(q.x(), q.y(), psi);
  }
}

void Sonographer::uncoupled(double t) {
  // pressing harder has not brought the image (probe over an edge, a gap in the gel): the view
  // is lost, so move on with the search pattern; otherwise keep pressing (regulateCoupling)
  const bool at_most = subject_.force_target_n + motor_.forceOffset() + cfg_.coupling_force_step_n > cfg_.max_felt_force_n;
  if (at_most && felt_n_ >= 0.8 * motor_.forceTarget())
    search(t);
}

void Sonographer::search(double t) {
  if (search_k_ == 0) search_origin_ = motor_.q(t);
  ++search_k_;
  if (search_k_ > cfg_.search_max_steps) search_k_ = 1;
  const double off = cfg_.search_step_m * ((search_k_ + 1) / 2) * (search_k_ % 2 ? 1.0 : -1.0);
  Eigen::Vector3d goal = search_origin_;
  goal.head<2>() += off * lateralAxis(search_origin_.z());
  moveTo(goal, 0.005, t);
}

void Sonographer::centreTransverse(const ImageObservation& o, bool from_preview, double t) {
  if (!o.coupled) return uncoupled(t);
  const Lumen* l = targetLumen(o);
  if (!l) return search(t);
  search_k_ = 0;
  const double off = noisy(l->lateral_m), tol = subject_.centre_tolerance_m;
  if (std::fabs(off) > tol) return correctLateral(off, 2 * tol, t);
  accept(from_preview, t);
  if (confirm_live_) return;
  if (rec_.step() == TaskStep::kSweepLarge) startSweep();
  else phase_ = Phase::kRotateL;
}

void Sonographer::checkLongitudinal(const ImageObservation& o, bool from_preview, double t) {
  if (!o.coupled) return uncoupled(t);
  const bool branch = rec_.step() == TaskStep::kLongBranch;
  const double r = rec_.radius(branch);
  // the view must lie where the task wants it (left of the marker / on the branch)
  const double x_goal = longitudinalX(branch), x_now = motor_.q(t).x();
  if (std::fabs(x_now - x_goal) > 0.0025) {
    const Eigen::Vector2d d = beliefDirection(stepVessel());
    Eigen::Vector3d dq = Eigen::Vector3d::Zero();
    dq.head<2>() = d * (x_goal - x_now) / d.x();
    check_origin_.head<2>() += dq.head<2>();
    return void(moveBy(dq, 0.003, t));
  }
  if (o.longitudinal && o.lumen[0].half_height_m >= 0.6 * r) {
    if (vh_ && from_preview) confirm_live_ = true;
    return;  // hold still: the live image shows the view
  }
  confirm_live_ = false;
  if (++check_tries_ > 6) {  // lost it: back to the transverse view and centre again
    phase_ = Phase::kCentreT;
    const Eigen::Vector3d q = motor_.q(t);
    moveTo(Eigen::Vector3d(q.x(), q.y(), transverseAngle(stepVessel())), 0.1 * kRotationLeverM, t);
    return;
  }
  // elevational search around where the view was set up: +1.5, -1.5, +3, -3, ... mm
  const double off = 0.0015 * ((check_tries_ + 1) / 2) * (check_tries_ % 2 ? 1.0 : -1.0);
  Eigen::Vector3d goal = check_origin_;
  goal.head<2>() += off * elevationalAxis(check_origin_.z());
  moveTo(goal, 0.002, t);
}

void Sonographer::startSweep() {
  phase_ = Phase::kSweep;
  sweep_stopped_ = false;
  motor_.setSweepVelocity(subject_.sweep_speed_mps * beliefDirection(stepVessel()));
}

void Sonographer::sweep(const ImageObservation& o, bool from_preview, const chain::Percept& p, double t) {
  const TaskStep s = rec_.step();
  const bool at_end = s == TaskStep::kSweepLarge
                          ? o.bifurcation
                          : (vh_ ? motor_.q(t).x() : probeInP(p.sTu_measured).x()) >=
                                layout_.sweep_min_x_m[1] + 0.002;
  if (at_end) {
    motor_.setSweepVelocity(Eigen::Vector2d::Zero());
    if (!sweep_stopped_) stopped_at_s_ = t;
    sweep_stopped_ = true;
    confirm_live_ = true;
    // the live view since the stop shows tissue but not the branch (the probe drifted onto the
    // large vessel on the way): search across the image for it where the sweep ended
    if (s == TaskStep::kSweepBranch && !from_preview && o.coupled && o.capture_time_s >= stopped_at_s_ &&
        !targetLumen(o))
      search(t);
    return;
  }
  if (sweep_stopped_ && !from_preview && o.capture_time_s < stopped_at_s_) return;
  confirm_live_ = false;
  const Lumen* l = targetLumen(o);
  if (!l) {
    if (o.coupled && s == TaskStep::kSweepBranch && o.n_lumens > 0) return startSweep();
    motor_.setSweepVelocity(Eigen::Vector2d::Zero());
    return search(t);
  }
  search_k_ = 0;
  startSweep();
  const double off = noisy(l->lateral_m), tol = subject_.centre_tolerance_m;
  if (std::fabs(off) > tol) correctLateral(off, 2 * tol, t);
}

void Sonographer::centreBifurcation(const ImageObservation& o, bool from_preview, double t) {
  if (!o.coupled) return uncoupled(t);
  const Eigen::Vector2d along = beliefDirection(cfg_.task.large_vessel);
  Eigen::Vector3d dq = Eigen::Vector3d::Zero();
  if (o.bifurcation) {
    if (o.n_lumens == 2 && lumenGap(o) > 0.7 * cfg_.task.bif_max_gap_m) {
      dq.head<2>() = -0.003 * along;  // past the fork: back towards it
      return void(moveBy(dq, 0.002, t));
    }
    const double c = o.n_lumens == 2 ? 0.5 * (o.lumen[0].lateral_m + o.lumen[1].lateral_m)
                                     : o.lumen[0].lateral_m;
    const double off = noisy(c), tol = subject_.centre_tolerance_m;
    if (std::fabs(off) > tol) return correctLateral(off, 2 * tol, t);
    return accept(from_preview, t);
  }
  if (o.n_lumens == 0) return search(t);
  const double r_mid = 0.5 * (rec_.radius(false) + rec_.radius(true));
  dq.head<2>() = (o.lumen[0].ellipse.semi_major_m > r_mid ? 0.003 : -0.003) * along;
  moveBy(dq, 0.002, t);
}

const ImageObservation* Sonographer::observation(double t, bool* from_preview) const {
  bool preview_recent = false;
  for (auto it = obs_.rbegin(); it != obs_.rend(); ++it)
    if (it->preview) {
      preview_recent = it->avail_s > t - 1.0;
      break;
    }
  *from_preview = vh_ && !confirm_live_ && preview_recent;
  if (*from_preview) return usable(t, true, awaiting_s_);
  return usable(t, false, awaiting_s_ + subject_.wait_factor * delay_shown_s_);
}

void Sonographer::decide(const chain::Percept& p, double t, double dt) {
  if (motor_.moving(t) || t < not_before_s_) return;
  if (!insideWorkspace(handOf(motor_.q(t), motor_.depth()), std::min(0.97, cfg_.workspace_use + 0.1)))
    return startIndexing(t);
  const std::string& v = stepVessel();
  switch (phase_) {
    case Phase::kGross: return gross(t);
    case Phase::kRotateT:
      return rotateTo(transverseAngle(v),
                      rec_.step() == TaskStep::kSweepLarge ? Phase::kGotoStart : Phase::kSweep, t);
    case Phase::kGotoStart:
      if (moveTo(beliefPoint(v, layout_.sweep_min_x_m[0] - 0.004, transverseAngle(v)), 0.005, t))
        phase_ = Phase::kCentreT;
      return;
    case Phase::kRotateL: return rotateTo(vesselAngle(v), Phase::kCheckL, t);
    default: break;
  }
  if (phase_ == Phase::kSweep && !sweep_stopped_ && motor_.submovements() > 0 && search_k_ == 0)
    startSweep();
  bool from_preview = false;
  const ImageObservation* o = observation(t, &from_preview);
  if (!o) return rec_.addWaiting(dt);
  switch (phase_) {
    case Phase::kCentreT: return centreTransverse(*o, from_preview, t);
    case Phase::kCheckL: return checkLongitudinal(*o, from_preview, t);
    case Phase::kSweep: return sweep(*o, from_preview, p, t);
    case Phase::kCentreBif: return centreBifurcation(*o, from_preview, t);
    default: return;
  }
}

}  // namespace vhmmt::op
