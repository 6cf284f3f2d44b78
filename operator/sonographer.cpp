// Sonographer: perception queue, hand output, indexing and the per-call loop (act).
// The task strategy (phases) is in strategy.cpp.
#include "operator/sonographer.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace vhmmt::op {

Sonographer::Sonographer(const PhantomLayout& layout, const SonographerConfig& cfg)
    : layout_(layout), cfg_(cfg), subject_(cfg.subject), motor_(cfg.subject, cfg.seed ^ 0xA11CEull),
      rec_(layout, cfg.task), rng_(cfg.seed) {
  for (int i = 0; i < 2; ++i) {
    belief_offset_[i] = subject_.layout_error_m * n01_(rng_);
    belief_yaw_[i] = subject_.yaw_noise_rad * n01_(rng_);
  }
}

Eigen::Isometry3d Sonographer::pTu(const Eigen::Vector3d& q, double depth) const {
  const double c = std::cos(q.z()), s = std::sin(q.z());
  Eigen::Matrix3d R;
  R.col(0) << c, s, 0;   // u x: lateral
  R.col(1) << s, -c, 0;  // u y: elevational
  R.col(2) << 0, 0, -1;  // u z: into the gel
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() << q.x(), q.y(), -depth;
  return T;
}

Eigen::Vector3d Sonographer::handOf(const Eigen::Vector3d& q, double depth) const {
  return (sTm_.inverse() * sTp_ * pTu(q, depth)).translation();
}

Eigen::Vector3d Sonographer::probeInP(const Eigen::Isometry3d& sTu) const {
  const Eigen::Isometry3d T = sTp_.inverse() * sTu;
  const Eigen::Vector3d ux = T.linear().col(0);
  return Eigen::Vector3d(T.translation().x(), T.translation().y(), std::atan2(ux.y(), ux.x()));
}

bool Sonographer::insideWorkspace(const Eigen::Vector3d& m, double use) const {
  for (int i = 0; i < 3; ++i)
    if (std::fabs(m[i] - ws_centre_[i]) > use * ws_half_[i]) return false;
  return true;
}

bool Sonographer::init(const chain::Percept& p, double t) {
  if (!p.points_s || !estimatePhantomPose(*p.points_s, &sTp_)) return false;
  sTm_ = p.sTm;
  const Eigen::Vector3d q0 = probeInP(p.sTu_commanded);
  const double depth0 = -(sTp_.inverse() * p.sTu_commanded).translation().z();
  motor_.reset(q0, depth0, t);
  psi0_ = q0.z();
  t0_s_ = t;
  rec_.start(t);
  enterStep(TaskStep::kLongLarge, t);
  initialised_ = true;
  return true;
}

void Sonographer::perceive(const chain::Percept& p, double t) {
  const double r_large = rec_.radius(false);
  if (!p.live_us.image.empty() && p.live_us.seq != last_live_seq_) {
    last_live_seq_ = p.live_us.seq;
    ImageObservation o = observeImage(p.live_us, t, r_large, cfg_.perception);
    if (o.shown) last_width_m_ = o.width_m;
    const Eigen::Vector3d m = probeInP(p.sTu_measured);
    const bool sweeping = phase_ == Phase::kSweep;
    if (rec_.onLive(o, ProbeInP{m.x(), m.y(), m.z()}, sweeping, t) && !rec_.finished())
      enterStep(rec_.step(), t);
    obs_.push_back({t + subject_.reaction_time_s, false, o});
  }
  const bool preview_shown = vh_ && !p.preview.image.empty() &&
                             (p.preview.mask.empty() ||
                              p.preview.mask.at<uchar>(p.preview.mask.rows / 2, p.preview.mask.cols / 2) > 0);
  if (preview_shown && p.preview.seq != last_preview_seq_) {
    last_preview_seq_ = p.preview.seq;
    obs_.push_back({t + subject_.reaction_time_s, true, observeImage(p.preview, t, r_large, cfg_.perception)});
  }
  while (obs_.size() > 2 && obs_.front().avail_s < t - 3.0) obs_.pop_front();
}

const ImageObservation* Sonographer::usable(double t, bool preview, double after_s) const {
  for (auto it = obs_.rbegin(); it != obs_.rend(); ++it) {
    if (it->preview != preview || it->avail_s > t) continue;
    return it->o.capture_time_s >= after_s ? &it->o : nullptr;
  }
  return nullptr;
}

void Sonographer::regulateCoupling(double felt_n, double t) {
  // judged on the live image only: the preview is a re-sliced sweep and always shows tissue
  const double after = std::max(press_changed_s_ + cfg_.press_settle_s, awaiting_s_) +
                       subject_.wait_factor * delay_shown_s_;
  const ImageObservation* o = usable(t, false, after);
  if (!o || !o->shown || o->coupled) return;
  if (felt_n < 0.8 * motor_.forceTarget()) return;  // still pressing towards the aim
  motor_.addForceOffset(cfg_.coupling_force_step_n, cfg_.max_felt_force_n);
  press_changed_s_ = t;
  ++coupling_steps_;
}

void Sonographer::startIndexing(double t) {
  idx_.stage = 1;
  idx_.t0_s = t;
  idx_.from_m = handOf(motor_.q(t), motor_.depth());
  idx_.to_m = ws_centre_;
  idx_.orientation = hand_q_;
  const double D = (idx_.to_m - idx_.from_m).norm();
  idx_.duration_s = subject_.reaction_time_s + fittsTime(subject_.fitts_a_s, subject_.fitts_b_s_per_bit, D, 0.02);
  rec_.addIndexing();
  status_ = "indexing";
}

chain::Action Sonographer::handAction(double t) {
  chain::Action a;
  a.step = stepName(rec_.step());
  if (idx_.stage > 0) {
    const double s = idx_.stage == 1 ? minimumJerk((t - idx_.t0_s) / idx_.duration_s) : 1.0;
    a.hand.position_m = idx_.from_m + s * (idx_.to_m - idx_.from_m);
    a.hand.orientation = idx_.orientation;
    a.hand.buttons = idx_.stage == 1 ? expert::kButtonIndex : 0u;
    return a;
  }
  const Eigen::Vector3d q = motor_.qWithTremor(t);
  const Eigen::Isometry3d mTh = sTm_.inverse() * sTp_ * pTu(q, motor_.depth());
  a.hand.position_m = mTh.translation();
  a.hand.orientation = Eigen::Quaterniond(mTh.linear()).normalized();
  hand_q_ = a.hand.orientation;
  const Eigen::Vector3d plan = handOf(motor_.q(t), motor_.depth());
  if (std::isfinite(last_hand_.x())) rec_.addPath((plan - last_hand_).norm());
  last_hand_ = plan;
  return a;
}

void Sonographer::stepIndexing(double t) {
  if (idx_.stage == 1 && t >= idx_.t0_s + idx_.duration_s) {
    idx_.stage = 2;  // release the button; the chain re-indexes T_off (new sTm next percept)
    idx_.t0_s = t;
  } else if (idx_.stage == 2 && t >= idx_.t0_s + 0.1) {
    idx_.stage = 0;
    last_hand_ = Eigen::Vector3d::Constant(std::nan(""));
  }
}

chain::Action Sonographer::act(const chain::Percept& p) {
  const double t = toSeconds(p.utime);
  const double dt = last_t_ > 0 ? t - last_t_ : 0.0;
  last_t_ = t;
  // what the console shows, from the first percept on (a task that never starts still names it)
  delay_shown_s_ = p.delay_s_shown;
  vh_ = p.mode == expert::ConsoleMode::kVHMMT;
  seen_console_ = true;
  const bool teleop = p.fsm_state == expert::TeleopState::Teleoperation ||
                      p.fsm_state == expert::TeleopState::Indexing;
  if (!initialised_ && (!teleop || !init(p, t))) {
    chain::Action hold;
    hold.hand.position_m = p.device.mTh.translation();
    hold.hand.orientation = Eigen::Quaterniond(p.device.mTh.linear());
    hold.step = "waiting";
    return hold;
  }
  ws_centre_ = p.workspace_center_m;
  ws_half_ = p.workspace_half_extent_m;
  perceive(p, t);
  wrist_q_ = p.wrist_q_rad;
  wrist_min_ = p.wrist_min_rad;
  wrist_max_ = p.wrist_max_rad;
  wrist_axis_s_ = p.wrist_axis_s;
  wrist_psi_ = probeInP(p.sTu_measured).z();
  if (!rec_.finished()) rec_.checkTimeout(t);
  const double felt = idx_.stage > 0 ? 0.0 : p.device.force_n.norm();
  felt_n_ = felt;
  seen_force_n_ = p.measured_force_n;
  fsm_state_ = p.fsm_state;
  motor_.update(t, felt, idx_.stage > 0);
  if (idx_.stage == 0) regulateCoupling(felt, t);
  stepIndexing(t);
  if (idx_.stage == 0) sTm_ = p.sTm;  // after a release: the re-indexed mapping
  if (idx_.stage == 0 && !rec_.finished()) decide(p, t, dt);
  rec_.setSubmovements(motor_.submovements());
  chain::Action a = handAction(t);
  a.finished = rec_.finished();
  return a;
}

std::string Sonographer::trace() const {
  char buf[128];
  std::snprintf(buf, sizeof buf, " felt=%.2fN seen_force=%.2fN coupling_steps=%d fsm=%s", felt_n_, seen_force_n_,
                coupling_steps_, expert::toString(fsm_state_));
  return debugLine(last_t_) + buf;
}

std::string Sonographer::debugLine(double t) const {
  const Eigen::Vector3d q = motor_.q(t);
  char buf[256];
  std::snprintf(buf, sizeof buf, "t=%.2f step=%s phase=%d q=(%.4f %.4f %.1fdeg) depth=%.4f aim=%.2fN conf=%d srch=%d idx=%d",
                t, stepName(rec_.step()), int(phase_), q.x(), q.y(), q.z() * 180 / M_PI, motor_.depth(),
                motor_.forceTarget(), int(confirm_live_), search_k_, idx_.stage);
  std::string s = buf;
  if (!obs_.empty()) {
    const ImageObservation& o = obs_.back().o;
    std::snprintf(buf, sizeof buf, " | last(%s) cpl=%d n=%d long=%d bif=%d", obs_.back().preview ? "pv" : "live",
                  int(o.coupled), o.n_lumens, int(o.longitudinal), int(o.bifurcation));
    s += buf;
    for (int i = 0; i < o.n_lumens; ++i) {
      std::snprintf(buf, sizeof buf, " [lat=%.4f d=%.4f hw=%.4f hh=%.4f e=%.2f]", o.lumen[i].lateral_m, o.lumen[i].depth_m,
                    o.lumen[i].half_width_m, o.lumen[i].half_height_m, o.lumen[i].ellipse.eccentricity);
      s += buf;
    }
  }
  return s;
}

nlohmann::json Sonographer::summary() const {
  nlohmann::json j = rec_.summary();
  j["subject"] = toJson(subject_);
  // null if no console frame ever reached the operator
  j["mode"] = seen_console_ ? nlohmann::json(vh_ ? "VHMMT" : "MMT") : nlohmann::json();
  j["delay_s"] = seen_console_ ? nlohmann::json(delay_shown_s_) : nlohmann::json();
  j["pressing"] = {{"coupling_steps", coupling_steps_}, {"force_offset_n", motor_.forceOffset()}};
  return j;
}

}  // namespace vhmmt::op
