#include "expert/haptic_device.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace vhmmt::expert {

namespace {
void require(bool ok, const char* what, double v, const char* rule) {
  if (!ok) {
    std::ostringstream os;
    os << what << " = " << v << ": " << rule;
    throw std::invalid_argument(os.str());
  }
}
/// Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 and its derivative, s in [0, 1].
double mj(double s) { return s * s * s * (10.0 + s * (-15.0 + 6.0 * s)); }
double mjd(double s) { return 30.0 * s * s * (1.0 - s) * (1.0 - s); }
}  // namespace

// ---------------------------------------------------------------------------------------------
HandTrajectory::HandTrajectory(std::vector<Waypoint> waypoints) : wp_(std::move(waypoints)) {
  if (wp_.empty()) throw std::invalid_argument("HandTrajectory: no waypoints");
  for (std::size_t i = 0; i < wp_.size(); ++i) {
    const auto& w = wp_[i];
    if (!std::isfinite(w.t_s) || !w.position_m.allFinite() || !w.orientation.coeffs().allFinite() ||
        w.orientation.norm() < 1e-9) {
      std::ostringstream os;
      os << "HandTrajectory: waypoint " << i << " has a non-finite time, position or orientation";
      throw std::invalid_argument(os.str());
    }
    wp_[i].orientation.normalize();
    if (i > 0 && !(w.t_s > wp_[i - 1].t_s)) {
      std::ostringstream os;
      os << "HandTrajectory: waypoint " << i << " time " << w.t_s << " s is not after " << wp_[i - 1].t_s << " s";
      throw std::invalid_argument(os.str());
    }
  }
}

HandTarget HandTrajectory::sample(double t) const {
  HandTarget out;
  if (t <= wp_.front().t_s || wp_.size() == 1) {
    out.position_m = wp_.front().position_m;
    out.orientation = wp_.front().orientation;
    out.buttons = wp_.front().buttons;
    return out;
  }
  if (t >= wp_.back().t_s) {
    out.position_m = wp_.back().position_m;
    out.orientation = wp_.back().orientation;
    out.buttons = wp_.back().buttons;
    return out;
  }
  const auto it = std::upper_bound(wp_.begin(), wp_.end(), t, [](double tt, const Waypoint& w) { return tt < w.t_s; });
  const Waypoint& b = *it;
  const Waypoint& a = *(it - 1);
  const double T = b.t_s - a.t_s;
  const double s = (t - a.t_s) / T;
  const double k = mj(s);
  out.position_m = a.position_m + k * (b.position_m - a.position_m);
  out.velocity_mps = (mjd(s) / T) * (b.position_m - a.position_m);
  out.orientation = a.orientation.slerp(k, b.orientation);
  out.buttons = a.buttons;
  return out;
}

// ---------------------------------------------------------------------------------------------
vhmmt_msgs::haptic_device_state_t toMsg(const HapticDeviceState& s, const std::string& device) {
  vhmmt_msgs::haptic_device_state_t m;
  m.utime = s.utime;
  m.seq = s.seq;
  const Eigen::Vector3d p = s.mTh.translation();
  const Eigen::Quaterniond q(s.mTh.rotation());
  for (int i = 0; i < 3; ++i) {
    m.position[i] = p[i];
    m.velocity[i] = s.velocity_mps[i];
    m.force[i] = s.force_n[i];
  }
  m.orientation[0] = q.w();
  m.orientation[1] = q.x();
  m.orientation[2] = q.y();
  m.orientation[3] = q.z();
  m.buttons = static_cast<int32_t>(s.buttons);
  m.device = device;
  return m;
}

HapticDeviceState fromMsg(const vhmmt_msgs::haptic_device_state_t& m) {
  auto check = [](const double* v, int n, const char* field) {
    for (int i = 0; i < n; ++i)
      if (!std::isfinite(v[i])) {
        std::ostringstream os;
        os << "haptic_device_state_t." << field << "[" << i << "] = " << v[i] << " is not finite";
        throw std::invalid_argument(os.str());
      }
  };
  check(m.position, 3, "position");
  check(m.orientation, 4, "orientation");
  check(m.velocity, 3, "velocity");
  check(m.force, 3, "force");
  Eigen::Quaterniond q(m.orientation[0], m.orientation[1], m.orientation[2], m.orientation[3]);
  if (std::abs(q.norm() - 1.0) > 1e-3) {
    std::ostringstream os;
    os << "haptic_device_state_t.orientation has norm " << q.norm() << ", expected a unit quaternion";
    throw std::invalid_argument(os.str());
  }
  HapticDeviceState s;
  s.utime = m.utime;
  s.seq = m.seq;
  s.mTh = Eigen::Isometry3d::Identity();
  s.mTh.linear() = q.normalized().toRotationMatrix();
  s.mTh.translation() = Eigen::Vector3d(m.position[0], m.position[1], m.position[2]);
  s.velocity_mps = Eigen::Vector3d(m.velocity[0], m.velocity[1], m.velocity[2]);
  s.force_n = Eigen::Vector3d(m.force[0], m.force[1], m.force[2]);
  s.buttons = static_cast<std::uint32_t>(m.buttons);
  return s;
}

SdkFrame toSdk(const HapticDeviceState& s) {
  SdkFrame f{};
  Eigen::Matrix4d T = s.mTh.matrix();
  T.block<3, 1>(0, 3) *= 1000.0;
  Eigen::Map<Eigen::Matrix4d>(f.transform_mm) = T;  // column-major, as Eigen
  for (int i = 0; i < 3; ++i) f.velocity_mm_s[i] = 1000.0 * s.velocity_mps[i];
  f.buttons = static_cast<int>(s.buttons);
  return f;
}

HapticDeviceState fromSdk(const SdkFrame& f, utime_t utime) {
  HapticDeviceState s;
  const Eigen::Matrix4d T = Eigen::Map<const Eigen::Matrix4d>(f.transform_mm);
  if (!T.allFinite()) throw std::invalid_argument("SdkFrame.transform_mm has non-finite entries");
  s.utime = utime;
  s.mTh = Eigen::Isometry3d::Identity();
  s.mTh.linear() = Eigen::Quaterniond(T.block<3, 3>(0, 0)).normalized().toRotationMatrix();
  s.mTh.translation() = 1e-3 * T.block<3, 1>(0, 3);
  s.velocity_mps = 1e-3 * Eigen::Vector3d(f.velocity_mm_s[0], f.velocity_mm_s[1], f.velocity_mm_s[2]);
  s.buttons = static_cast<std::uint32_t>(f.buttons);
  return s;
}

// ---------------------------------------------------------------------------------------------
HapticDevice::HapticDevice(const HapticDeviceConfig& cfg, const HandConfig& hand) : cfg_(cfg), hand_(hand) {
  require((cfg.workspace_half_extent_m.array() > 0.0).all(), "HapticDeviceConfig.workspace_half_extent_m (min)",
          cfg.workspace_half_extent_m.minCoeff(), "must be > 0");
  require(cfg.peak_force_n > 0.0, "HapticDeviceConfig.peak_force_n", cfg.peak_force_n, "must be > 0");
  require(cfg.continuous_force_n > 0.0 && cfg.continuous_force_n <= cfg.peak_force_n,
          "HapticDeviceConfig.continuous_force_n", cfg.continuous_force_n, "must be in (0, peak_force_n]");
  require(cfg.thermal_time_constant_s > 0.0, "HapticDeviceConfig.thermal_time_constant_s",
          cfg.thermal_time_constant_s, "must be > 0");
  require(cfg.servo_period_s > 0.0, "HapticDeviceConfig.servo_period_s", cfg.servo_period_s, "must be > 0");
  require(cfg.substeps >= 1, "HapticDeviceConfig.substeps", cfg.substeps, "must be >= 1");
  require(cfg.linkage_mass_kg + hand.mass_kg > 0.0, "HapticDeviceConfig.linkage_mass_kg + HandConfig.mass_kg",
          cfg.linkage_mass_kg + hand.mass_kg, "must be > 0");
  require(hand.stiffness_n_per_m >= 0.0, "HandConfig.stiffness_n_per_m", hand.stiffness_n_per_m, "must be >= 0");
  require(hand.damping_n_s_per_m >= 0.0, "HandConfig.damping_n_s_per_m", hand.damping_n_s_per_m, "must be >= 0");
  require(hand.orientation_time_constant_s >= 0.0, "HandConfig.orientation_time_constant_s",
          hand.orientation_time_constant_s, "must be >= 0");
  reset(Eigen::Isometry3d::Identity());
}

void HapticDevice::reset(const Eigen::Isometry3d& mTh, utime_t utime) {
  const Eigen::Vector3d lo = cfg_.workspace_center_m - cfg_.workspace_half_extent_m;
  const Eigen::Vector3d hi = cfg_.workspace_center_m + cfg_.workspace_half_extent_m;
  x_ = mTh.translation().cwiseMax(lo).cwiseMin(hi);
  v_.setZero();
  q_ = Eigen::Quaterniond(mTh.rotation()).normalized();
  force_sq_avg_ = 0.0;
  state_ = HapticDeviceState{};
  state_.utime = utime;
  state_.mTh = Eigen::Isometry3d::Identity();
  state_.mTh.linear() = q_.toRotationMatrix();
  state_.mTh.translation() = x_;
}

Eigen::Vector3d HapticDevice::clipForce(const Eigen::Vector3d& cmd, bool* saturated) const {
  Eigen::Vector3d f = cmd.allFinite() ? cmd : Eigen::Vector3d::Zero();
  const double limit = std::sqrt(force_sq_avg_) > cfg_.continuous_force_n ? cfg_.continuous_force_n : cfg_.peak_force_n;
  const double n = f.norm();
  const bool sat = n > limit || !cmd.allFinite();
  if (n > limit) f *= limit / n;
  if (saturated) *saturated = sat;
  return f;
}

namespace {

/// Adds the end stops' one-sided spring-damper force (N) to f where the handle at x (m, device
/// base) moving at v (m/s) is outside the box lo..hi; true if it is outside on any axis.
bool addEndStops(const HapticDeviceConfig& cfg, const Eigen::Vector3d& lo,
                 const Eigen::Vector3d& hi, const Eigen::Vector3d& x, const Eigen::Vector3d& v,
                 Eigen::Vector3d& f) {
  bool at_stop = false;
  for (int a = 0; a < 3; ++a) {  // end stops: one-sided spring-damper outside the box
    const double below = lo[a] - x[a], above = x[a] - hi[a];
    if (below > 0.0) {
      f[a] += cfg.endstop_stiffness_n_per_m * below - std::min(0.0, v[a]) * cfg.endstop_damping_n_s_per_m;
      at_stop = true;
    } else if (above > 0.0) {
      f[a] -= cfg.endstop_stiffness_n_per_m * above + std::max(0.0, v[a]) * cfg.endstop_damping_n_s_per_m;
      at_stop = true;
    }
  }
  return at_stop;
}

/// The passive gimbal after one period T (s): a first-order lag (time constant tau_s) from q
/// towards the hand's orientation qh (ignored if not finite or zero).
Eigen::Quaterniond gimbalLag(const Eigen::Quaterniond& q, const Eigen::Quaterniond& qh,
                             double tau_s, double T) {
  Eigen::Quaterniond qt = qh.coeffs().allFinite() && qh.norm() > 1e-9 ? qh.normalized() : q;
  const double alpha = tau_s > 0.0 ? 1.0 - std::exp(-T / tau_s) : 1.0;
  return q.slerp(alpha, qt).normalized();
}

}  // namespace

const HapticDeviceState& HapticDevice::step(const HandTarget& target, const Eigen::Vector3d& force_cmd_n) {
  bool saturated = false;
  const Eigen::Vector3d f_motor = clipForce(force_cmd_n, &saturated);
  state_.thermal_limited = std::sqrt(force_sq_avg_) > cfg_.continuous_force_n;
  const double T = cfg_.servo_period_s;
  // continuous-force (thermal) model: first-order average of |F|^2
  force_sq_avg_ += (T / cfg_.thermal_time_constant_s) * (f_motor.squaredNorm() - force_sq_avg_);

  const double m = cfg_.linkage_mass_kg + hand_.mass_kg;
  const double h = T / cfg_.substeps;
  const Eigen::Vector3d lo = cfg_.workspace_center_m - cfg_.workspace_half_extent_m;
  const Eigen::Vector3d hi = cfg_.workspace_center_m + cfg_.workspace_half_extent_m;
  const Eigen::Vector3d xt = target.position_m.allFinite() ? target.position_m : x_;
  const Eigen::Vector3d vt = target.velocity_mps.allFinite() ? target.velocity_mps : Eigen::Vector3d::Zero();
  bool at_stop = false;
  for (int k = 0; k < cfg_.substeps; ++k) {
    Eigen::Vector3d f = f_motor + hand_.stiffness_n_per_m * (xt - x_) + hand_.damping_n_s_per_m * (vt - v_) -
                        cfg_.viscous_damping_n_s_per_m * v_;
    if (addEndStops(cfg_, lo, hi, x_, v_, f)) at_stop = true;
    v_ += (h / m) * f;  // semi-implicit Euler
    x_ += h * v_;
  }
  // passive gimbal: first-order lag towards the hand's orientation
  q_ = gimbalLag(q_, target.orientation, hand_.orientation_time_constant_s, T);

  state_.utime += fromSeconds(T);
  ++state_.seq;
  Eigen::Vector3d x_rep = x_;
  if (cfg_.position_resolution_m > 0.0)
    for (int a = 0; a < 3; ++a) x_rep[a] = std::round(x_[a] / cfg_.position_resolution_m) * cfg_.position_resolution_m;
  state_.mTh = Eigen::Isometry3d::Identity();
  state_.mTh.linear() = q_.toRotationMatrix();
  state_.mTh.translation() = x_rep;
  state_.velocity_mps = v_;
  state_.buttons = target.buttons;
  state_.force_n = f_motor;
  state_.force_saturated = saturated;
  state_.at_endstop = at_stop;
  return state_;
}

}  // namespace vhmmt::expert
