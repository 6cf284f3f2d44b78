#include "controllers/cartesian_impedance.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <Eigen/LU>
#include <cmath>
#include <stdexcept>

namespace vhmmt::ctrl {

namespace {
using Mat6 = Eigen::Matrix<double, 6, 6>;

/// a (I - n n^T) + b n n^T
Eigen::Matrix3d alongNormal(const Eigen::Vector3d& n, double a, double b) {
  const Eigen::Matrix3d P = n * n.transpose();
  return a * (Eigen::Matrix3d::Identity() - P) + b * P;
}

/// Scales the translation error e_p (direction kept) into the ellipsoid of semi-axes max_m in
/// the plane normal to n and max_n_m >= max_m along n (max_n_m = max_m: the ball of radius max_m).
void saturateTranslation(Eigen::Vector3d& e_p, const Eigen::Vector3d& n, double max_m, double max_n_m) {
  const double e_n = n.dot(e_p);
  const double r = max_n_m > 0 ? max_m / max_n_m : 1.0;  // max_n_m = +inf: r = 0, n unbounded
  const double w = std::sqrt((e_p - e_n * n).squaredNorm() + r * r * e_n * e_n);
  if (w > max_m) e_p *= max_m / w;
}

/// The pose error (translation m, rotation rad; base frame) of sTf to target, saturated: within
/// the ellipsoid of max_error_m, along the surface normal up to the stretch that presses the force
/// limit, and max_error_rad in rotation.
Vec6 saturatedError(const CartesianImpedanceConfig& cfg, const Eigen::Isometry3d& target,
                    const Eigen::Isometry3d& sTf) {
  const SafetyConfig& sc = cfg.safety;
  Vec6 e = poseError(target, sTf);
  const Eigen::Vector3d& n = cfg.surface_normal;
  // along n up to the stretch at which the spring presses the force limit
  const double max_n = std::max(cfg.max_error_m, pressDepthAtLimit(sc.force_limit_n, cfg.k_trans_normal, 0.0));
  Eigen::Vector3d e_p = e.head<3>();
  saturateTranslation(e_p, n, cfg.max_error_m, max_n);
  e.head<3>() = e_p;
  const double er = e.tail<3>().norm();
  if (er > cfg.max_error_rad) e.tail<3>() *= cfg.max_error_rad / er;
  return e;
}

/// The task-space spring-damper torques J^T F (N m) for pose error e, the stiffnesses scaled by
/// ks (the watchdog hold), along and across the surface normal.
Vec7 impedanceTorque(const CartesianImpedanceConfig& cfg, double ks, const RobotState& s, const Jac& J,
                     const Vec6& e) {
  const Eigen::Vector3d& n = cfg.surface_normal;
  const double z2 = 2 * cfg.damping_ratio;
  const Eigen::Matrix3d Kt = alongNormal(n, ks * cfg.k_trans, ks * cfg.k_trans_normal);
  const Eigen::Matrix3d Kr = alongNormal(n, ks * cfg.k_rot, ks * cfg.k_rot_normal);
  const Eigen::Matrix3d Dt =
      alongNormal(n, z2 * std::sqrt(ks * cfg.k_trans), z2 * std::sqrt(ks * cfg.k_trans_normal));
  const Eigen::Matrix3d Dr =
      alongNormal(n, z2 * std::sqrt(ks * cfg.k_rot), z2 * std::sqrt(ks * cfg.k_rot_normal));
  const Vec6 v = J * s.dq;
  Vec6 F;
  F.head<3>() = Kt * e.head<3>() - Dt * v.head<3>();
  F.tail<3>() = Kr * e.tail<3>() - Dr * v.tail<3>();
  return J.transpose() * F;
}

/// The joint-space rest posture torques (N m) projected into the dynamically consistent null
/// space of J (Khatib), M the joint-space inertia.
Vec7 nullSpaceTorque(const CartesianImpedanceConfig& cfg, const RobotState& s, const Jac& J,
                     const Mat7& M) {
  const Eigen::LDLT<Mat7> Mldlt(M);
  const Eigen::Matrix<double, kDof, 6> MinvJt = Mldlt.solve(J.transpose());
  Mat6 Lambda_inv = J * MinvJt;
  Lambda_inv.diagonal().array() += 1e-6;  // regularised near singularities
  const Mat6 Lambda = Lambda_inv.ldlt().solve(Mat6::Identity());
  const Eigen::Matrix<double, kDof, 6> Jbar = MinvJt * Lambda;
  const Mat7 N = Mat7::Identity() - J.transpose() * Jbar.transpose();
  const Vec7 tau0 = cfg.k_null * (cfg.q_rest - s.q) - cfg.d_null * s.dq;
  return N * tau0;
}
}  // namespace

CartesianImpedanceController::CartesianImpedanceController(Kinematics kin,
                                                           const ModelInterface& model,
                                                           CartesianImpedanceConfig cfg)
    : kin_(std::move(kin)), model_(model), cfg_(std::move(cfg)), safety_(cfg_.safety) {
  setSurfaceNormal(cfg_.surface_normal);
  setStiffness(cfg_.k_trans, cfg_.k_trans_normal, cfg_.k_rot, cfg_.k_rot_normal);
}

void CartesianImpedanceController::setSurfaceNormal(const Eigen::Vector3d& n) {
  if (!n.allFinite() || n.norm() < 1e-9)
    throw std::invalid_argument("CartesianImpedanceController: surface normal must be a finite "
                                "non-zero vector");
  cfg_.surface_normal = n.normalized();
}

void CartesianImpedanceController::setStiffness(double kt, double kn, double kr, double krn) {
  if (!(kt >= 0 && kn >= 0 && kr >= 0 && krn >= 0))
    throw std::invalid_argument("CartesianImpedanceController: stiffness must be >= 0");
  cfg_.k_trans = kt;
  cfg_.k_trans_normal = kn;
  cfg_.k_rot = kr;
  cfg_.k_rot_normal = krn;
}

void CartesianImpedanceController::submitGoal(int64_t utime, const Eigen::Isometry3d& sTf_goal,
                                              int64_t tag) {
  queue_.push(Goal{utime, sTf_goal, tag});
}

SafetyCounters CartesianImpedanceController::counters() const { return c_; }

void CartesianImpedanceController::consider(const Goal& g, const Eigen::Isometry3d& sTf,
                                            int64_t now) {
  // a jump is a break in the goal stream: from the previous accepted goal (else the flange);
  // a far goal that a continuous stream confirms is taken
  Safety::GoalVerdict v = safety_.checkGoal(g.utime, g.sTf, stream_.reference(sTf), now, nullptr);
  if (v == Safety::GoalVerdict::kJump && stream_.confirm(g.sTf)) v = Safety::GoalVerdict::kAccept;
  safety_.count(v, c_);
  if (v != Safety::GoalVerdict::kAccept) return;
  if (!safety_.guardGoal(g.sTf, kin_.fTu(), nullptr)) {
    ++c_.rejected_guard;
    return;
  }
  ++c_.goals_accepted;
  stream_.accepted(g.sTf);
  const SafetyConfig& sc = cfg_.safety;
  if (!tel_.reapproach &&
      (tel_.holding || isJump(g.sTf, ref_, sc.reapproach_distance_m, sc.reapproach_angle_rad, nullptr, nullptr)))
    startReapproach(sTf);
  goal_ = g.sTf;
  goal_tag_ = g.tag;
  last_goal_us_ = now;
  tel_.holding = false;
}

void CartesianImpedanceController::startReapproach(const Eigen::Isometry3d& sTf) {
  const SafetyConfig& sc = cfg_.safety;
  if (!(sc.reapproach_speed_mps > 0) || !(sc.reapproach_rate_radps > 0)) return;  // off
  ref_ = filtered_ = sTf;
  ramp_ = 0.0;
  tel_.reapproach = true;
  ++c_.reapproaches;
}

void CartesianImpedanceController::stepReapproach(double dt) {
  const SafetyConfig& sc = cfg_.safety;
  // the probe face u moves on a straight line (and turns about its centre): its speed is limited
  const Eigen::Isometry3d& fTu = kin_.fTu();
  Eigen::Isometry3d sTu = ref_ * fTu;
  const Eigen::Isometry3d sTu_goal = goal_ * fTu;
  const Vec6 e = poseError(sTu_goal, sTu);
  // time to the goal at the full re-approach speed (the slower of translation and rotation)
  const double share = std::clamp(sc.reapproach_speed_share, 1e-3, 1.0);
  const double t_full = std::max(e.head<3>().norm() / (share * sc.reapproach_speed_mps),
                                 e.tail<3>().norm() / (share * sc.reapproach_rate_radps));
  const double ramp_s = std::max(sc.reapproach_ramp_s, dt);
  // the speed follows a smoothstep of the phase ramp_ in [0, 1] (no step in acceleration for the
  // underdamped impedance to overshoot); slowing down from phase u covers at most u^3 ramp_s of
  // full-speed time, so u <= cbrt(t_full / ramp_s) stops at the goal
  ramp_ = std::min({1.0, ramp_ + dt / ramp_s, std::cbrt(t_full / ramp_s)});
  const double speed = ramp_ * ramp_ * (3.0 - 2.0 * ramp_);
  const double f = t_full > 0 ? std::min(1.0, speed * dt / t_full) : 1.0;
  if (f >= 1.0 || t_full < 1e-3) {
    ref_ = goal_;  // reached: the goal itself from here
    tel_.reapproach = false;
    return;
  }
  sTu.translation() += f * (sTu_goal.translation() - sTu.translation());
  const Eigen::Quaterniond qr(sTu.linear()), qg(sTu_goal.linear());
  sTu.linear() = qr.slerp(f, qg).normalized().toRotationMatrix();
  ref_ = sTu * fTu.inverse();
}

Eigen::Isometry3d CartesianImpedanceController::updateTarget(const RobotState& s,
                                                             const Eigen::Isometry3d& sTf, double dt) {
  const int64_t now = s.time_us;
  if (!initialized_) {
    initialized_ = true;
    goal_ = filtered_ = ref_ = sTf;
    last_goal_us_ = now;
    safety_.resetTorque(s.tau_J_d.allFinite() && s.tau_J_d.squaredNorm() > 0 ? s.tau_J_d
                                                                            : model_.gravity(s));
  }
  // every queued goal is checked (and counted); the newest accepted one wins
  Goal g;
  if (cfg_.threaded) {
    if (queue_.popNewest(g)) consider(g, sTf, now);
  } else {
    while (queue_.popNewest(g)) consider(g, sTf, now);
  }
  const SafetyConfig& sc = cfg_.safety;
  if (sc.goal_timeout_s > 0 && !tel_.holding &&
      1e-6 * double(now - last_goal_us_) > sc.goal_timeout_s) {
    tel_.holding = true;
    ++c_.watchdog_holds;
    goal_ = sTf;  // hold where the probe is
    tel_.reapproach = false;
  }
  if (tel_.reapproach) stepReapproach(dt);
  else ref_ = goal_;
  // goal filter (position: first order; orientation: slerp with the same factor)
  const double a = cfg_.goal_filter_s > 0 ? std::min(1.0, dt / cfg_.goal_filter_s) : 1.0;
  filtered_.translation() += a * (ref_.translation() - filtered_.translation());
  const Eigen::Quaterniond qf(filtered_.linear()), qg(ref_.linear());
  filtered_.linear() = qf.slerp(a, qg).normalized().toRotationMatrix();

  Eigen::Isometry3d target = filtered_;
  target.translation() += safety_.updateBackoff(s.O_F_ext_hat_K.head<3>(), dt, c_);
  return target;
}

Torques CartesianImpedanceController::update(const RobotState& s, double period_s) {
  const double dt = period_s > 0 ? period_s : cfg_.period_s;
  const Eigen::Isometry3d sTf = model_.pose(s);
  const Eigen::Isometry3d target = updateTarget(s, sTf, dt);

  // ---- task-space impedance ----
  const Vec6 e = saturatedError(cfg_, target, sTf);
  const Jac J = model_.zeroJacobian(s);
  const double ks = tel_.holding ? cfg_.safety.hold_stiffness_scale : 1.0;
  Vec7 tau = impedanceTorque(cfg_, ks, s, J, e);

  // ---- Khatib's dynamically consistent null space ----
  const Mat7 M = model_.mass(s);
  const Vec7 tau_null = nullSpaceTorque(cfg_, s, J, M);
  tau += tau_null + cfg_.friction.torque(s.dq);
  // the force limit where the torques are made: cap the push at the probe face
  tau = safety_.capForce(tau, kin_.jacobian(s.q, kin_.fTu()), M, s.dq, sTf * kin_.fTu(),
                         s.O_F_ext_hat_K.head<3>(), c_);
  tau += model_.gravity(s);
  if (cfg_.compensate_coriolis) tau += model_.coriolis(s);
  tau = safety_.limitTorque(tau, dt, c_);

  tel_.goal = target;
  tel_.error = e;
  tel_.tau = tau;
  tel_.tau_null = tau_null;
  Torques out;
  out.tau = tau;
  return out;
}

}  // namespace vhmmt::ctrl
