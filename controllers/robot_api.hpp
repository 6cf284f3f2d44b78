// The libfranka-shaped boundary between a controller and a robot.
//
// Controllers in controllers/ see the robot only through these types, exactly as a controller on
// a real Panda sees libfranka: a plain RobotState, a Model answering mass/coriolis/gravity/
// Jacobians, and a 1 kHz torque callback. sim::Robot implements RobotInterface on MuJoCo.
//
// One deliberate difference from libfranka: the commanded Torques are the TOTAL desired joint
// torques, gravity included (the paper's Eq. tau_c = ... + tau_g + tau_cf). The real robot
// adds gravity itself; set Torques accordingly when porting.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>

namespace vhmmt::ctrl {

constexpr int kDof = 7;
using Vec7 = Eigen::Matrix<double, kDof, 1>;
using Mat7 = Eigen::Matrix<double, kDof, kDof>;
using Jac = Eigen::Matrix<double, 6, kDof>;  // rows: linear (m/s), angular (rad/s), base frame
using Vec6 = Eigen::Matrix<double, 6, 1>;

/// Snapshot of the robot, sampled at the start of a control cycle. SI units, base frame "s".
struct RobotState {
  Vec7 q = Vec7::Zero();        ///< measured joint positions (rad)
  Vec7 dq = Vec7::Zero();       ///< measured joint velocities (rad/s)
  Vec7 q_d = Vec7::Zero();      ///< last desired joint positions reported by the controller (rad)
  Vec7 dq_d = Vec7::Zero();     ///< last desired joint velocities (rad/s)
  Vec7 tau_J = Vec7::Zero();    ///< measured link-side joint torques (Nm)
  Vec7 tau_J_d = Vec7::Zero();  ///< last commanded joint torques, after rate limiting (Nm)
  /// sTf: flange pose in the base frame, 4x4 column-major (as libfranka's O_T_EE).
  std::array<double, 16> O_T_EE{};
  /// Estimated external wrench on the probe (u frame origin) in the base frame: force (N),
  /// torque (Nm). Sign: the wrench the environment applies to the robot.
  Vec6 O_F_ext_hat_K = Vec6::Zero();
  int64_t time_us = 0;  ///< robot time (microseconds)
  uint64_t control_cycle = 0;

  Eigen::Isometry3d sTf() const {
    Eigen::Isometry3d T;
    T.matrix() = Eigen::Map<const Eigen::Matrix4d>(O_T_EE.data());
    return T;
  }
};

/// Commanded joint torques for one cycle (Nm), gravity included (see the file comment).
struct Torques {
  Vec7 tau = Vec7::Zero();
  bool motion_finished = false;  ///< true ends control(), as libfranka's MotionFinished
  /// Optional: the controller's desired joint state, reported back in RobotState::q_d/dq_d.
  Vec7 q_d = Vec7::Constant(std::numeric_limits<double>::quiet_NaN());
  Vec7 dq_d = Vec7::Constant(std::numeric_limits<double>::quiet_NaN());
};

/// Dynamics and kinematics queries at a given state (libfranka's franka::Model).
class ModelInterface {
 public:
  virtual ~ModelInterface() = default;
  /// sTf: flange in base.
  virtual Eigen::Isometry3d pose(const RobotState& s) const = 0;
  /// 6x7 geometric Jacobian of the flange origin, base frame.
  virtual Jac zeroJacobian(const RobotState& s) const = 0;
  virtual Mat7 mass(const RobotState& s) const = 0;
  /// Coriolis and centrifugal torques C(q,dq) dq (Nm). Friction is NOT included.
  virtual Vec7 coriolis(const RobotState& s) const = 0;
  /// Gravity torques (Nm): the torque that holds the arm still.
  virtual Vec7 gravity(const RobotState& s) const = 0;
};

/// Thrown when the robot stops a motion (a "reflex"): torque, torque-rate or joint limit
/// violated, or a non-finite command. The message names the joint, the value and the limit.
class ControlException : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

using ControlCallback = std::function<Torques(const RobotState&, double period_s)>;

/// The robot (libfranka's franka::Robot), 1 kHz torque control.
class RobotInterface {
 public:
  virtual ~RobotInterface() = default;
  virtual RobotState readOnce() = 0;
  virtual const ModelInterface& model() const = 0;
  /// Runs callback every control period until it returns motion_finished.
  /// @throws ControlException on a reflex.
  virtual void control(const ControlCallback& callback) = 0;
};

}  // namespace vhmmt::ctrl
