#include "controllers/safety.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

#include "controllers/kinematics.hpp"

namespace vhmmt::ctrl {

std::string SafetyCounters::summary() const {
  std::ostringstream os;
  os << "goals " << goals_received << " received, " << goals_accepted << " accepted; rejected: "
     << rejected_invalid << " invalid, " << rejected_stale << " stale, " << rejected_jump
     << " jump, " << rejected_ik << " ik; watchdog holds " << watchdog_holds << "; clips: velocity "
     << velocity_clips << ", joint margin " << joint_margin_clips << ", torque " << torque_clips
     << ", torque rate " << torque_rate_clips << "; force-limit cycles " << force_limit_cycles
     << "; non-finite commands " << nonfinite_commands << "; guard " << rejected_guard
     << "; force-cap cycles " << force_cap_cycles << ", approach brakes " << approach_brake_cycles
     << ", re-approaches " << reapproaches << " (" << tracking_reapproaches
     << " held back); reflex recoveries " << reflex_recoveries << " (" << goals_dropped_recovering
     << " goals dropped meanwhile); IK branch switches held " << rejected_ik_branch;
  return os.str();
}

SafetyCounters& SafetyCounters::operator+=(const SafetyCounters& o) {
  const std::pair<uint64_t*, uint64_t> sums[] = {
      {&goals_received, o.goals_received}, {&goals_accepted, o.goals_accepted},
      {&rejected_invalid, o.rejected_invalid}, {&rejected_stale, o.rejected_stale},
      {&rejected_no_state, o.rejected_no_state}, {&rejected_jump, o.rejected_jump},
      {&rejected_ik, o.rejected_ik}, {&watchdog_holds, o.watchdog_holds},
      {&velocity_clips, o.velocity_clips}, {&joint_margin_clips, o.joint_margin_clips},
      {&torque_clips, o.torque_clips}, {&torque_rate_clips, o.torque_rate_clips},
      {&force_limit_cycles, o.force_limit_cycles}, {&nonfinite_commands, o.nonfinite_commands},
      {&feedforward_stops, o.feedforward_stops}, {&rejected_guard, o.rejected_guard},
      {&force_cap_cycles, o.force_cap_cycles}, {&approach_brake_cycles, o.approach_brake_cycles},
      {&reapproaches, o.reapproaches}, {&tracking_reapproaches, o.tracking_reapproaches},
      {&reflex_recoveries, o.reflex_recoveries},
      {&goals_dropped_recovering, o.goals_dropped_recovering},
      {&rejected_ik_branch, o.rejected_ik_branch}};
  for (const auto& [a, b] : sums) *a += b;
  return *this;
}

bool isJump(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double max_m, double max_rad, double* dp,
            double* dr) {
  const Vec6 e = poseError(a, b);
  const double p = e.head<3>().norm(), r = e.tail<3>().norm();
  if (dp) *dp = p;
  if (dr) *dr = r;
  return (max_m > 0 && p > max_m) || (max_rad > 0 && r > max_rad);
}

Safety::GoalVerdict Safety::checkGoal(int64_t goal_utime, const Eigen::Isometry3d& g,
                                      const Eigen::Isometry3d& sTf_ref, int64_t now_us,
                                      std::string* why) const {
  const Eigen::Matrix3d R = g.linear();
  const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (!g.matrix().allFinite() || orth > 1e-6 || R.determinant() < 0) {
    if (why) {
      std::ostringstream os;
      os << "goal at t=" << goal_utime << " us is not a finite rigid transform (|R^T R - I|max="
         << orth << ")";
      *why = os.str();
    }
    return GoalVerdict::kInvalid;
  }
  if (cfg_.goal_max_age_s > 0) {
    const double age = 1e-6 * double(now_us - goal_utime);
    if (age > cfg_.goal_max_age_s) {
      if (why) {
        std::ostringstream os;
        os << "goal at t=" << goal_utime << " us is " << age << " s old (max "
           << cfg_.goal_max_age_s << " s)";
        *why = os.str();
      }
      return GoalVerdict::kStale;
    }
  }
  if (cfg_.max_goal_jump_m > 0 || cfg_.max_goal_jump_rad > 0) {
    double dp = 0, dr = 0;
    if (isJump(g, sTf_ref, cfg_.max_goal_jump_m, cfg_.max_goal_jump_rad, &dp, &dr)) {
      if (why) {
        std::ostringstream os;
        os << "goal at t=" << goal_utime << " us jumps " << dp << " m / " << dr
           << " rad from the jump reference (max " << cfg_.max_goal_jump_m << " m / "
           << cfg_.max_goal_jump_rad << " rad)";
        *why = os.str();
      }
      return GoalVerdict::kJump;
    }
  }
  return GoalVerdict::kAccept;
}

bool GoalStream::confirm(const Eigen::Isometry3d& g) {
  const bool continuous = candidate_n_ > 0 && !isJump(g, candidate_, max_m_, max_rad_, nullptr, nullptr);
  candidate_n_ = continuous ? candidate_n_ + 1 : 1;
  candidate_ = g;
  return confirm_n_ > 0 && candidate_n_ > confirm_n_;
}

void GoalStream::accepted(const Eigen::Isometry3d& g) {
  ref_ = g;
  have_ref_ = true;
  candidate_n_ = 0;
}

void Safety::count(GoalVerdict v, SafetyCounters& c) const {
  ++c.goals_received;
  switch (v) {
    case GoalVerdict::kAccept: break;
    case GoalVerdict::kInvalid: ++c.rejected_invalid; break;
    case GoalVerdict::kStale: ++c.rejected_stale; break;
    case GoalVerdict::kJump: ++c.rejected_jump; break;
    case GoalVerdict::kGuard: ++c.rejected_guard; break;
  }
}

bool Safety::clampJoints(Vec7& q, const Vec7& q_min, const Vec7& q_max) const {
  bool clipped = false;
  for (int i = 0; i < kDof; ++i) {
    const double lo = q_min[i] + cfg_.joint_margin_rad, hi = q_max[i] - cfg_.joint_margin_rad;
    if (!std::isfinite(q[i])) {
      q[i] = 0.5 * (lo + hi);
      clipped = true;
    } else if (q[i] < lo) {
      q[i] = lo;
      clipped = true;
    } else if (q[i] > hi) {
      q[i] = hi;
      clipped = true;
    }
  }
  return clipped;
}

bool Safety::saturateVelocity(Vec7& dq) const {
  bool clipped = false;
  for (int i = 0; i < kDof; ++i) {
    if (!std::isfinite(dq[i])) {
      dq[i] = 0;
      clipped = true;
    } else if (std::fabs(dq[i]) > cfg_.dq_max[i]) {
      dq[i] = std::copysign(cfg_.dq_max[i], dq[i]);
      clipped = true;
    }
  }
  return clipped;
}

Vec7 Safety::limitTorque(const Vec7& tau_in, double dt, SafetyCounters& c) {
  Vec7 tau = tau_in;
  if (!have_last_) {
    tau_last_ = Vec7::Zero();
    have_last_ = true;
  }
  bool nonfinite = false, rate = false, mag = false;
  const double dmax = cfg_.limit_fraction * cfg_.tau_rate_max * dt;
  for (int i = 0; i < kDof; ++i) {
    if (!std::isfinite(tau[i])) {
      tau[i] = tau_last_[i];
      nonfinite = true;
    }
    const double lim = cfg_.limit_fraction * cfg_.tau_max[i];
    if (std::fabs(tau[i]) > lim) {
      tau[i] = std::copysign(lim, tau[i]);
      mag = true;
    }
    const double d = tau[i] - tau_last_[i];
    if (std::fabs(d) > dmax) {
      tau[i] = tau_last_[i] + std::copysign(dmax, d);
      rate = true;
    }
  }
  c.nonfinite_commands += nonfinite;
  c.torque_clips += mag;
  c.torque_rate_clips += rate;
  tau_last_ = tau;
  return tau;
}

double pressDepthAtLimit(double force_n, double k_controller_n_per_m, double k_surface_n_per_m) {
  if (!(k_controller_n_per_m > 0)) return std::numeric_limits<double>::infinity();
  const double stretch = force_n / k_controller_n_per_m;  // 0 for an infinitely stiff controller
  const double compression = k_surface_n_per_m > 0 ? force_n / k_surface_n_per_m : 0.0;
  return stretch + compression;
}

Eigen::Vector2d footprintCoordinates(const Eigen::Vector3d& d, const Eigen::Vector3d& normal,
                                     const Eigen::Vector3d& x_axis) {
  const Eigen::Vector3d n = normal.normalized();
  Eigen::Vector3d x = x_axis - n.dot(x_axis) * n;
  if (x.norm() < 1e-9) return d.head<2>();  // an axis along the normal: base axes
  x.normalize();
  return {x.dot(d), n.cross(x).dot(d)};
}

double allowedPenetration(const SafetyConfig& c, const Eigen::Vector3d& p_u) {
  const Eigen::Vector2d a = footprintCoordinates(p_u - c.surface_point, c.surface_normal, c.surface_x_axis);
  const bool over = (a.cwiseAbs() - c.surface_half_extent).maxCoeff() <= 0;
  return over ? c.max_penetration_m : 0.0;
}

double guardRoom(const SafetyConfig& c, const Eigen::Vector3d& p_u) {
  if (!c.surface_plane) return std::numeric_limits<double>::infinity();
  const double h = c.surface_normal.normalized().dot(p_u - c.surface_point);
  return h + allowedPenetration(c, p_u);
}

bool Safety::guardGoal(const Eigen::Isometry3d& g, const Eigen::Isometry3d& fTu,
                       std::string* why) const {
  const Eigen::Vector3d pf = g.translation(), pu = (g * fTu).translation();
  std::ostringstream os;
  auto inKeepout = [&](const Eigen::Vector3d& p) {
    return p.head<2>().norm() < cfg_.base_keepout_radius_m && p.z() < cfg_.base_keepout_top_m;
  };
  if (cfg_.surface_plane && guardRoom(cfg_, pu) < 0) {
    const double h = cfg_.surface_normal.normalized().dot(pu - cfg_.surface_point);
    const double allowed = allowedPenetration(cfg_, pu);
    os << "probe face " << -h << " m below the surface (max " << allowed << " m"
       << (allowed > 0 || cfg_.max_penetration_m <= 0 ? "" : " beside the footprint") << ")";
  }
  if (os.tellp() == 0 && pu.z() < cfg_.floor_z_m)
    os << "probe face at z=" << pu.z() << " m below the floor (" << cfg_.floor_z_m << " m)";
  if (os.tellp() == 0 && cfg_.reach_max_m > 0 && (pf - cfg_.shoulder).norm() > cfg_.reach_max_m)
    os << "flange " << (pf - cfg_.shoulder).norm() << " m from the shoulder (reach "
       << cfg_.reach_max_m << " m)";
  if (os.tellp() == 0 && cfg_.base_keepout_radius_m > 0 && (inKeepout(pf) || inKeepout(pu)))
    os << "goal inside the base keep-out (r " << cfg_.base_keepout_radius_m << " m, top "
       << cfg_.base_keepout_top_m << " m)";
  if (os.tellp() == 0) return true;
  if (why) *why = os.str();
  return false;
}

bool Safety::capNeeded(const Eigen::Isometry3d& sTu, const Eigen::Vector3d& force) const {
  if (!cfg_.force_cap || !(cfg_.force_limit_n > 0)) return false;
  if (force.allFinite() && force.norm() > cfg_.contact_detect_n) return true;
  return cfg_.surface_plane &&
         cfg_.surface_normal.normalized().dot(sTu.translation() - cfg_.surface_point) <
             cfg_.approach_zone_m;
}

double Safety::inwardSpeedLimit(const Eigen::Vector3d& n, const Eigen::Matrix3d& Linv_p) const {
  const double v = std::min(cfg_.approach_speed_mps, cfg_.approach_speed_per_n * cfg_.force_limit_n);
  const double k = cfg_.surface_stiffness_n_per_m;
  if (!(k > 0)) return v;
  const double m_n = 1.0 / std::max(n.dot(Linv_p * n), 1e-9);  // effective mass along n (kg)
  return std::min(v, (1.0 - cfg_.force_cap_fraction) * cfg_.force_limit_n / std::sqrt(k * m_n));
}

Vec7 Safety::capForce(const Vec7& tau_task, const Jac& J, const Mat7& M, const Vec7& dq,
                      const Eigen::Isometry3d& sTu, const Eigen::Vector3d& force,
                      SafetyCounters& c) {
  cap_pull_.setZero();
  if (!capNeeded(sTu, force)) return tau_task;
  const double f = force.allFinite() ? force.norm() : 0.0;
  const bool contact = f > cfg_.contact_detect_n;
  const Eigen::Vector3d n = contact ? Eigen::Vector3d(force / f) : cfg_.surface_normal.normalized();
  // height above the plane (0 in contact or without a plane): the funnel opens with it
  const double h = !contact && cfg_.surface_plane
                       ? std::max(0.0, n.dot(sTu.translation() - cfg_.surface_point))
                       : 0.0;
  // dynamically consistent force at u: F = Lambda J M^-1 tau, Lambda = (J M^-1 J^T)^-1
  const Eigen::LDLT<Mat7> Mldlt(M);
  const Eigen::Matrix<double, kDof, 6> MinvJt = Mldlt.solve(J.transpose());
  Eigen::Matrix<double, 6, 6> Linv = J * MinvJt;
  Linv.diagonal().array() += 1e-6;
  const Vec6 F_cmd = Linv.ldlt().solve(MinvJt.transpose() * tau_task);
  const double push = -n.dot(F_cmd.head<3>());
  const double cap = cfg_.force_cap_fraction * cfg_.force_limit_n;
  const double allowed =
      cap + cfg_.approach_push_per_m * h - cfg_.force_cap_gain * std::max(0.0, f - cap);
  double pull = 0.0;  // force (N) added along +n
  if (push > allowed) {
    pull = push - allowed;
    ++c.force_cap_cycles;
  }
  const double v_in = -n.dot((J * dq).head<3>());
  const double v_max = inwardSpeedLimit(n, Linv.topLeftCorner<3, 3>()) + cfg_.approach_speed_per_m * h;
  if (v_in > v_max) {
    pull += cfg_.contact_damping_ns_per_m * (v_in - v_max);
    ++c.approach_brake_cycles;
  }
  if (pull <= 0.0) return tau_task;
  cap_pull_ = pull * n;
  return tau_task + J.topRows<3>().transpose() * cap_pull_;
}

Eigen::Vector3d Safety::updateBackoff(const Eigen::Vector3d& force, double dt, SafetyCounters& c) {
  const double f = force.allFinite() ? force.norm() : 0.0;
  const bool over = cfg_.force_limit_n > 0 && f > cfg_.force_limit_n;
  if (over || cap_pull_.squaredNorm() > 0) {
    if (over) {
      ++c.force_limit_cycles;
      backoff_ += dt * cfg_.backoff_rate_m_per_ns * (f - cfg_.force_limit_n) * (force / f);
    }
    backoff_ += dt * cfg_.cap_windup_rate_m_per_ns * cap_pull_;  // anti-windup of the cap
    const double n = backoff_.norm();
    if (n > cfg_.backoff_max_m) backoff_ *= cfg_.backoff_max_m / n;
  } else if (cfg_.backoff_release_s > 0) {
    backoff_ *= std::max(0.0, 1.0 - dt / cfg_.backoff_release_s);
  } else {
    backoff_.setZero();
  }
  return backoff_;
}

}  // namespace vhmmt::ctrl
