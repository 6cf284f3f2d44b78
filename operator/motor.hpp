// The operator's motor system: Fitts'-law submovements with minimum-jerk profiles and
// signal-dependent end-point noise, physiological tremor, and pressing regulated from the felt
// force. The planned probe motion lives in the estimated phantom frame p as q = (x, y, psi):
// the probe-face centre on the surface and its rotation about the beam (psi = angle of the image's
// lateral axis u x from p x). Depth is the force regulator's business.
#pragma once

#include <Eigen/Core>
#include <random>

#include "operator/subject.hpp"

namespace vhmmt::op {

/// MT = a + b log2(D / W + 1) (s).
double fittsTime(double a_s, double b_s_per_bit, double distance_m, double width_m);
/// Minimum-jerk position profile s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, tau clamped to [0, 1].
double minimumJerk(double tau);

/// Effective distance of a rotation about the beam for Fitts' law: the probe face's half length
/// swept by the angle (m/rad).
constexpr double kRotationLeverM = 0.02;
/// Below this felt force the hand is in free space and approaches the surface at kApproachSpeedMps.
constexpr double kContactForceN = 0.05;
constexpr double kApproachSpeedMps = 0.01;
/// Nobody presses the probe deeper than this below where the surface was expected (m).
constexpr double kMaxDepthM = 0.015;

/// One planned move of q, executed with a minimum-jerk profile.
struct Submovement {
  Eigen::Vector3d delta = Eigen::Vector3d::Zero();  ///< (dx, dy, dpsi) actually executed (noisy)
  double t0_s = 0.0, duration_s = 0.0;
  bool active = false;
  double progress(double t_s) const {
    return duration_s > 0 ? minimumJerk((t_s - t0_s) / duration_s) : 1.0;
  }
  bool done(double t_s) const { return !active || t_s >= t0_s + duration_s; }
};

class MotorSystem {
 public:
  MotorSystem(const SubjectParams& s, std::uint64_t seed);

  void reset(const Eigen::Vector3d& q, double depth_m, double t_s);
  /// Starts a submovement towards q + intended (tolerance width_m for Fitts' law). The executed
  /// move has signal-dependent noise. Finishes any running move first. Returns its duration.
  double moveBy(const Eigen::Vector3d& intended, double width_m, double t_s);
  /// Continuous sweep velocity of (x, y) in p (m/s), added to the base position.
  void setSweepVelocity(const Eigen::Vector2d& v_mps) { sweep_v_ = v_mps; }
  /// Advances to t: integrates the sweep (with velocity noise) and the pressing loop.
  void update(double t_s, double felt_force_n, bool frozen);
  bool moving(double t_s) const { return !move_.done(t_s); }
  double moveEnd() const { return move_.t0_s + move_.duration_s; }

  /// Planned q now (no tremor) and with tremor (what the hand does).
  Eigen::Vector3d q(double t_s) const;
  Eigen::Vector3d qWithTremor(double t_s) const;
  double depth() const { return depth_m_; }
  double forceTarget() const { return force_aim_n_; }
  /// Presses harder (or lighter) from now on: adds dn (N, felt) to the aimed force, which stays
  /// within [0.1 N, max_n]. The strategy calls it when the live image shows no coupling.
  void addForceOffset(double dn, double max_n) {
    force_offset_n_ = std::clamp(force_offset_n_ + dn, 0.0, std::max(0.0, max_n - s_.force_target_n));
  }
  double forceOffset() const { return force_offset_n_; }
  int submovements() const { return submovements_; }

 private:
  void finishMove();

  SubjectParams s_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> n01_{0.0, 1.0};
  Eigen::Vector3d base_ = Eigen::Vector3d::Zero();
  Submovement move_;
  Eigen::Vector2d sweep_v_ = Eigen::Vector2d::Zero();
  double depth_m_ = 0.0;        ///< probe face below the surface (m, + = pressing)
  double force_drift_ = 0.0;    ///< OU deviation of the aimed force (fraction of the mean)
  double force_aim_n_ = 0.0;
  double force_offset_n_ = 0.0;  ///< added after uncoupled images (N, felt)
  double t_last_ = 0.0;
  double tremor_phase_[2] = {0.0, 0.0};
  int submovements_ = 0;
};

}  // namespace vhmmt::op
