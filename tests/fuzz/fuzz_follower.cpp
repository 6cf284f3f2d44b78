// libFuzzer target: the follower fed random goal streams. The input is a sequence of 64-byte
// goal records (position, quaternion and a time offset as raw doubles/ints, so NaN, Inf, huge
// and denormal values all occur) for comm::GoalValidator and the Algorithm-1 controller, which
// runs a few control cycles after each goal on a point-mass stand-in of the robot (no MuJoCo)
// pressing on a plane. The commanded torques must stay finite and within the limits.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "comm/validate.hpp"
#include "controllers/joint_impedance.hpp"

using namespace vhmmt;

namespace {
const ctrl::Kinematics& kin() {
  static const ctrl::Kinematics k = ctrl::Kinematics::fromUrdf(VHMMT_SOURCE_DIR "/models/panda/panda_probe.urdf");
  return k;
}
/// Kinematics from the URDF, unit mass matrix, no gravity and no Coriolis.
class PointModel : public ctrl::ModelInterface {
 public:
  Eigen::Isometry3d pose(const ctrl::RobotState& s) const override { return kin().forward(s.q); }
  ctrl::Jac zeroJacobian(const ctrl::RobotState& s) const override { return kin().jacobian(s.q); }
  ctrl::Mat7 mass(const ctrl::RobotState&) const override { return ctrl::Mat7::Identity(); }
  ctrl::Vec7 coriolis(const ctrl::RobotState&) const override { return ctrl::Vec7::Zero(); }
  ctrl::Vec7 gravity(const ctrl::RobotState&) const override { return ctrl::Vec7::Zero(); }
};
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static PointModel model;
  if (size < 2) return 0;
  ctrl::JointImpedanceConfig cfg;
  cfg.safety.force_limit_n = 2.0 + data[0] % 39;
  cfg.safety.surface_plane = data[1] & 1;
  cfg.safety.surface_point = Eigen::Vector3d(0.5, 0, 0.06);
  cfg.ik.max_attempts = 1;  // one Newton attempt: keeps an execution short
  cfg.ik.use_sqp = false;
  cfg.ik.newton_max_iterations = 8;
  cfg.ik_latency_us = 0;
  ctrl::JointImpedanceController ctl(kin(), model, cfg);
  comm::GoalLimits gl;
  gl.fresh.max_age_us = (data[1] & 2) ? -1 : 200000;
  comm::GoalValidator val(gl, "GOAL_POSE", 1000000, [](const std::string&) {});
  ctrl::RobotState s;
  s.q << 0, 0, 0, -1.5708, 0, 1.5708, -0.7854;
  const ctrl::Vec7 tau_max = cfg.safety.tau_max;
  cfg.feedforward_goal_velocity = data[1] & 4;
  const size_t n_goals = std::min<size_t>((size - 2) / 64, 4);
  for (size_t i = 0; i < n_goals; ++i) {
    const uint8_t* r = data + 2 + 64 * i;
    vhmmt_msgs::goal_pose_t g{};
    std::memcpy(g.position, r, 24);
    std::memcpy(g.orientation, r + 24, 32);
    int64_t dt;
    std::memcpy(&dt, r + 56, 8);
    g.utime = s.time_us + dt % 100000;
    g.seq = int64_t(i) + 1;
    g.mode = 4;
    const bool use_validator = !(r[63] & 1);
    if (!use_validator || val.check(g, s.time_us) == comm::Reject::None) {
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.translation() = Eigen::Vector3d(g.position[0], g.position[1], g.position[2]);
      const Eigen::Quaterniond q(g.orientation[0], g.orientation[1], g.orientation[2], g.orientation[3]);
      if (q.coeffs().allFinite() && q.norm() > 1e-9) T.linear() = q.normalized().toRotationMatrix();
      else T.matrix()(0, 0) = g.orientation[0];  // a broken rotation for the controller's own checks
      ctl.submitGoal(g.utime, T, g.seq);
    }
    for (int k = 0; k < 2; ++k) {
      // the plane z = 0.06 pushes back on the probe face with 5000 N/m
      const Eigen::Isometry3d sTf = kin().forward(s.q);  // once per cycle: the costliest call
      const double depth = 0.06 - (sTf * kin().fTu()).translation().z();
      s.O_F_ext_hat_K.setZero();
      if (depth > 0) s.O_F_ext_hat_K[2] = 5000.0 * depth;
      Eigen::Map<Eigen::Matrix4d>(s.O_T_EE.data()) = sTf.matrix();
      const ctrl::Torques t = ctl.update(s, 0.001);
      for (int j = 0; j < 7; ++j)
        if (!std::isfinite(t.tau[j]) || std::fabs(t.tau[j]) > tau_max[j] + 1e-9) std::abort();
      s.dq += 0.001 * t.tau;
      s.q += 0.001 * s.dq;
      s.time_us += 1000;
      s.tau_J_d = t.tau;
    }
  }
  return 0;
}
