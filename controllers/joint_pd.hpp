// The joint impedance law (the last line of the paper's Algorithm 1):
//   tau = K_p (q_d - q_m) + K_d (dq_d - dq_m) + tau_g + tau_cf
// with gravity tau_g and Coriolis tau_c from the robot's Model and an optional friction
// estimate. Plain function over libfranka-shaped types: runs unchanged on a real Panda
// (there, leave tau_g out: the robot adds gravity itself).
#pragma once

#include "controllers/robot_api.hpp"

namespace vhmmt::ctrl {

struct JointImpedanceGains {
  /// docs/facts.md example gains (libfranka joint impedance example): Nm/rad and Nm s/rad.
  Vec7 K_p = (Vec7() << 600, 600, 600, 600, 250, 150, 50).finished();
  Vec7 K_d = (Vec7() << 50, 50, 50, 50, 30, 25, 15).finished();
};

/// tau for desired (q_d, dq_d). `tau_friction` is the controller's friction estimate (Nm).
inline Vec7 jointImpedanceTorque(const JointImpedanceGains& g, const RobotState& s,
                                 const ModelInterface& model, const Vec7& q_d, const Vec7& dq_d,
                                 const Vec7& tau_friction = Vec7::Zero()) {
  return g.K_p.cwiseProduct(q_d - s.q) + g.K_d.cwiseProduct(dq_d - s.dq) + model.gravity(s) +
         model.coriolis(s) + tau_friction;
}

}  // namespace vhmmt::ctrl
