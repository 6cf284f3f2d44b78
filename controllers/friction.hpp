// The controller's own (deliberately imperfect) model of the Panda's joint friction, used for
// friction compensation in tau_cf. Sigmoid model of Gaz et al. (RA-L 2019), docs/facts.md:
//   tau_f(dq) = p1 / (1 + exp(-p2 (dq + p3))) - p1 / (1 + exp(-p2 p3))      (Nm)
// The estimate is scaled by `scale` (default 0.8: the controller under-estimates the friction
// the simulated robot has by 20 %, which is what made the paper's Cartesian controller drift).
#pragma once

#include <array>
#include <cmath>

#include "controllers/robot_api.hpp"

namespace vhmmt::ctrl {

struct FrictionCompensationConfig {
  bool enabled = true;
  std::array<double, kDof> p1{0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489};
  std::array<double, kDof> p2{5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336};
  std::array<double, kDof> p3{0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047,
                              0.0035526};
  double scale = 0.8;  ///< multiplies the whole estimate (1 = the simulated robot's model)
  /// Evaluate the model at the desired velocity (true, smooth: no chattering at rest) or at the
  /// measured velocity (false).
  bool use_desired_velocity = true;

  /// Torque (Nm) the motors must add to overcome friction at joint velocity dq (rad/s).
  Vec7 torque(const Vec7& dq) const {
    Vec7 t = Vec7::Zero();
    if (!enabled) return t;
    for (int i = 0; i < kDof; ++i)
      t[i] = scale * (p1[i] / (1 + std::exp(-p2[i] * (dq[i] + p3[i]))) -
                      p1[i] / (1 + std::exp(-p2[i] * p3[i])));
    return t;
  }
};

}  // namespace vhmmt::ctrl
