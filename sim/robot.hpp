// sim::Robot: the libfranka-shaped robot on top of sim::World.
//
// Implements ctrl::RobotInterface: RobotState sampled each cycle, a Model computed from MuJoCo
// (mass, Coriolis, gravity, Jacobians; joint friction is NOT included, as on the real robot),
// and a 1 kHz torque loop. Like the Panda's reflexes, it enforces torque and torque-rate limits
// and joint limits: with limit_rate (libfranka's default) the command is rate-limited and
// clipped; without, a violation throws ctrl::ControlException naming joint, value and limit.
#pragma once

#include <array>
#include <cmath>
#include <memory>
#include <string>

#include "controllers/robot_api.hpp"
#include "sim/world.hpp"

namespace vhmmt::sim {

struct RobotConfig {
  double control_period_s = 0.001;  ///< 1 kHz; physics sub-steps = period / world timestep
  bool limit_rate = true;           ///< saturate torque rate/limits instead of stopping
  std::array<double, 7> tau_max{87, 87, 87, 87, 12, 12, 12};  ///< Nm
  double tau_rate_max = 1000.0;                                ///< Nm/s
  double joint_limit_margin_rad = 0.0;  ///< reflex when a joint goes beyond its limit - margin
  /// Cartesian contact reflex (libfranka's collision behaviour): when |O_F_ext_hat_K force|
  /// exceeds this (N) the robot stops the motion (ControlException naming the force and the
  /// threshold) and brakes: the joints are frozen where they are. <= 0 disables.
  double force_reflex_n = 0.0;
  /// After recover() the contact reflex tolerates the force present at the recovery plus this
  /// fraction of it (the first control cycle after the stop may still add a little) until the
  /// force has fallen below force_reflex_n: a recovered robot may relieve the force it stopped
  /// at, not press harder.
  double recovery_force_margin = 0.05;
  /// Sensor noise on q (rad) and tau_J (Nm), std-dev; deterministic with the seed.
  double q_noise_rad = 0.0;
  double tau_noise_nm = 0.0;
  uint64_t seed = 1;
};

class SimModel;  // ctrl::ModelInterface on MuJoCo

class Robot : public ctrl::RobotInterface {
 public:
  Robot(World& world, const RobotConfig& cfg);
  ~Robot() override;

  ctrl::RobotState readOnce() override;
  const ctrl::ModelInterface& model() const override;
  /// Loops controlOnce until the callback returns motion_finished. @throws ControlException.
  void control(const ctrl::ControlCallback& callback) override;
  /// One control cycle: sample state, call back, enforce limits, step the physics for one
  /// control period. Returns false when the callback finished the motion.
  /// @throws ctrl::ControlException on a reflex (the robot then holds: zero extra torque).
  bool controlOnce(const ctrl::ControlCallback& callback);

  /// Non-empty after a reflex: its message. A stopped robot stays braked (controlOnce throws).
  const std::string& reflex() const { return reflex_; }
  /// libfranka's automaticErrorRecovery(): clears the reflex; the next command starts afresh
  /// (no torque-rate reference). The caller restarts its controller. Until the contact force
  /// is below force_reflex_n again, the reflex threshold is the force now times
  /// 1 + recovery_force_margin (the stop left the probe pressed in).
  void recover() {
    reflex_.clear();
    have_last_ = false;
    const double f = state_.O_F_ext_hat_K.head<3>().norm();
    recovery_force_n_ = std::isfinite(f) ? f : 0.0;
  }
  /// Number of times torque/rate limiting clipped the command (limit_rate mode).
  uint64_t clippedCycles() const { return clipped_cycles_; }
  const ctrl::RobotState& lastState() const { return state_; }
  World& world() { return world_; }
  const RobotConfig& config() const { return cfg_; }

 private:
  void sample();
  [[noreturn]] void stop(const std::string& why);  // reflex: brake the joints, throw

  World& world_;
  RobotConfig cfg_;
  std::unique_ptr<SimModel> model_;
  ctrl::RobotState state_;
  ctrl::Vec7 tau_last_ = ctrl::Vec7::Zero();
  bool have_last_ = false;
  uint64_t clipped_cycles_ = 0;
  uint64_t rng_state_;
  int substeps_ = 1;
  std::string reflex_;
  double recovery_force_n_ = 0.0;  // force at the last recover() while still above the threshold
};

}  // namespace vhmmt::sim
