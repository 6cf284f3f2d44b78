#include "operator/motor.hpp"

#include <algorithm>
#include <cmath>

namespace vhmmt::op {

double fittsTime(double a, double b, double D, double W) {
  return a + b * std::log2(std::max(0.0, D) / std::max(W, 1e-6) + 1.0);
}

double minimumJerk(double tau) {
  const double t = std::clamp(tau, 0.0, 1.0);
  return t * t * t * (10.0 + t * (-15.0 + 6.0 * t));
}

MotorSystem::MotorSystem(const SubjectParams& s, std::uint64_t seed) : s_(s), rng_(seed) {
  std::uniform_real_distribution<double> ph(0.0, 2 * M_PI);
  tremor_phase_[0] = ph(rng_);
  tremor_phase_[1] = ph(rng_);
  force_aim_n_ = s_.force_target_n;
}

void MotorSystem::reset(const Eigen::Vector3d& q, double depth_m, double t_s) {
  base_ = q;
  depth_m_ = depth_m;
  move_ = Submovement{};
  sweep_v_.setZero();
  t_last_ = t_s;
}

void MotorSystem::finishMove() {
  if (!move_.active) return;
  base_ += move_.delta;
  move_.active = false;
}

double MotorSystem::moveBy(const Eigen::Vector3d& d, double width_m, double t_s) {
  finishMove();
  const double dist = d.head<2>().norm(), rot = std::fabs(d.z()) * kRotationLeverM;
  const double D = std::max(dist, rot);
  const double T = fittsTime(s_.fitts_a_s, s_.fitts_b_s_per_bit, D, width_m);
  // signal-dependent noise (Harris & Wolpert): SD proportional to the amplitude, and (Meyer et
  // al.'s stochastic submovements) inversely to the duration, relative to a 1-bit move; plus a floor
  const double speed = std::min(1.0, (s_.fitts_a_s + s_.fitts_b_s_per_bit) / T);
  const double sd = s_.motor_noise_floor_m + s_.motor_noise_frac * dist * speed;
  const double sd_rot = s_.motor_noise_frac * std::fabs(d.z()) * speed + 0.25 * s_.yaw_noise_rad;
  Eigen::Vector3d exec = d;
  exec.x() += sd * n01_(rng_);
  exec.y() += sd * n01_(rng_);
  exec.z() += sd_rot * n01_(rng_);
  move_.delta = exec;
  move_.t0_s = t_s;
  move_.duration_s = T;
  move_.active = true;
  ++submovements_;
  return move_.duration_s;
}

void MotorSystem::update(double t, double felt_force_n, bool frozen) {
  const double dt = std::max(0.0, t - t_last_);
  t_last_ = t;
  if (move_.active && move_.done(t)) finishMove();
  if (frozen || dt <= 0) return;
  // sweeping: velocity with signal-dependent lateral noise (a random walk across the path)
  if (sweep_v_.squaredNorm() > 0) {
    const Eigen::Vector2d n(-sweep_v_.y(), sweep_v_.x());
    const double sd = s_.motor_noise_frac * std::sqrt(dt) * 0.01;  // m per sqrt(s) at 1 cm/s scale
    base_.head<2>() += sweep_v_ * dt + n.normalized() * sd * n01_(rng_);
  }
  // aimed force: slow Ornstein-Uhlenbeck drift (time constant 2 s) around the subject's target
  const double tau = 2.0;
  force_drift_ += -force_drift_ * dt / tau + s_.force_variability * std::sqrt(2 * dt / tau) * n01_(rng_);
  force_aim_n_ = std::max(0.1, s_.force_target_n * (1.0 + force_drift_) + force_offset_n_);
  // pressing: integrate the felt force error; free space -> approach at a bounded speed
  const double rate = felt_force_n < kContactForceN
                          ? kApproachSpeedMps
                          : std::clamp(s_.force_gain_m_per_ns * (force_aim_n_ - felt_force_n),
                                       -kApproachSpeedMps, kApproachSpeedMps);
  depth_m_ = std::min(depth_m_ + rate * dt, kMaxDepthM);
}

Eigen::Vector3d MotorSystem::q(double t) const {
  Eigen::Vector3d q = base_;
  if (move_.active) q += move_.progress(t) * move_.delta;
  return q;
}

Eigen::Vector3d MotorSystem::qWithTremor(double t) const {
  Eigen::Vector3d v = q(t);
  const double w = 2 * M_PI * s_.tremor_frequency_hz;
  v.x() += s_.tremor_amplitude_m * std::sin(w * t + tremor_phase_[0]);
  v.y() += s_.tremor_amplitude_m * std::sin(1.07 * w * t + tremor_phase_[1]);
  return v;
}

}  // namespace vhmmt::op
