// Cartesian impedance controller of the flange (the paper's first follower controller):
//   tau = J^T (K e - D J dq) + N^T tau_0 + tau_g + tau_c + tau_f_est
// with e = [p_goal - p; rotation vector of R_goal R^T] (base frame), K and D block-diagonal and
// adjustable along a surface normal n (stiffness along n may be lower than in the tangent
// plane: gentle, compliant contact), D = 2 zeta sqrt(K) (unit-mass form of libfranka's example),
// Khatib's dynamically consistent null-space projector N = I - J^T Jbar^T,
// Jbar = M^-1 J^T (J M^-1 J^T)^-1, and PD null-space control tau_0 = k0 (q_rest - q) - d0 dq.
// Gravity and Coriolis come from the Model; friction from the controller's own imperfect model
// (the source of the drift the paper reports). The safety layer as in Algorithm 1.
//
// submitGoal: lockstep mode (default) from the control thread; with `threaded` from ONE other
// thread (a lock-free newest-value queue).
#pragma once

#include <memory>

#include "controllers/friction.hpp"
#include "controllers/goal_queue.hpp"
#include "controllers/kinematics.hpp"
#include "controllers/safety.hpp"

namespace vhmmt::ctrl {

struct CartesianImpedanceConfig {
  double k_trans = 1000.0;        ///< N/m in the surface (tangent) plane
  double k_trans_normal = 300.0;  ///< N/m along the surface normal
  double k_rot = 50.0;            ///< Nm/rad about the tangent axes
  double k_rot_normal = 30.0;     ///< Nm/rad about the normal
  double damping_ratio = 1.0;     ///< D = 2 zeta sqrt(K)
  Eigen::Vector3d surface_normal = Eigen::Vector3d::UnitZ();  ///< n in the base frame
  Vec7 q_rest = (Vec7() << 0, 0, 0, -1.5708, 0, 1.5708, -0.7854).finished();  ///< rad
  double k_null = 10.0;  ///< Nm/rad
  double d_null = 6.3;   ///< Nm s/rad (2 sqrt(k_null))
  /// Task-space error saturation (m, rad): bounds the spring force after big goal jumps. Along
  /// the surface normal the translation error may reach max(max_error_m, safety.force_limit_n /
  /// k_trans_normal) (an ellipsoid; the direction is kept): the normal spring can press up to the
  /// force limit, as deep as the motion guard lets a goal go (docs/safety.md), and no further.
  double max_error_m = 0.05;
  double max_error_rad = 0.5;
  /// First-order filter of the goal pose (time constant, s); 0 = none.
  double goal_filter_s = 0.01;
  bool compensate_coriolis = true;
  /// Friction estimate: evaluated at the measured velocity here (there is no desired joint
  /// velocity); use_desired_velocity is ignored.
  FrictionCompensationConfig friction;
  SafetyConfig safety;
  bool threaded = false;
  double period_s = 0.001;
};

class CartesianImpedanceController {
 public:
  CartesianImpedanceController(Kinematics kin, const ModelInterface& model,
                               CartesianImpedanceConfig cfg = {});
  /// Goal flange pose sTf (base frame) stamped utime (us).
  void submitGoal(int64_t utime, const Eigen::Isometry3d& sTf_goal, int64_t tag = -1);
  /// Tag of the goal in use (the last accepted one; -1 none): publish as ROBOT_STATE.goal_seq.
  int64_t goalTag() const { return goal_tag_; }
  /// Change the surface normal (base frame) and stiffnesses; control thread.
  void setSurfaceNormal(const Eigen::Vector3d& n);
  void setStiffness(double k_trans, double k_trans_normal, double k_rot, double k_rot_normal);
  Torques update(const RobotState& s, double period_s);
  ControlCallback callback() {
    return [this](const RobotState& s, double p) { return update(s, p); };
  }
  SafetyCounters counters() const;
  /// Goals the motion guard rejected (counters().rejected_guard), without copying the counters.
  uint64_t guardRejections() const { return c_.rejected_guard; }

  struct Telemetry {
    Eigen::Isometry3d goal = Eigen::Isometry3d::Identity();  ///< filtered goal + back-off
    Vec6 error = Vec6::Zero();
    Vec7 tau = Vec7::Zero();
    Vec7 tau_null = Vec7::Zero();
    bool holding = false;
    bool reapproach = false;  ///< the tracked pose is on its way to the goal (limited speed)
  };
  const Telemetry& telemetry() const { return tel_; }
  const CartesianImpedanceConfig& config() const { return cfg_; }

 private:
  struct Goal {
    int64_t utime = 0;
    Eigen::Isometry3d sTf = Eigen::Isometry3d::Identity();
    int64_t tag = -1;
  };
  void consider(const Goal& g, const Eigen::Isometry3d& sTf, int64_t now);
  void startReapproach(const Eigen::Isometry3d& sTf);  // from the measured flange pose sTf
  void stepReapproach(double dt);  // the tracked pose ref_ towards goal_ at the limited speed
  /// This tick's impedance target (base frame) from the measured flange pose sTf: the newest
  /// accepted goal, then the goal watchdog, the re-approach, the goal filter and the force back-off.
  Eigen::Isometry3d updateTarget(const RobotState& s, const Eigen::Isometry3d& sTf, double dt);

  Kinematics kin_;
  const ModelInterface& model_;
  CartesianImpedanceConfig cfg_;
  Safety safety_;
  GoalStream stream_{safety_.config()};
  NewestQueue<Goal> queue_;
  bool initialized_ = false;
  Eigen::Isometry3d goal_ = Eigen::Isometry3d::Identity();      // accepted goal
  Eigen::Isometry3d ref_ = Eigen::Isometry3d::Identity();       // tracked: goal_, or on its way
  double ramp_ = 0.0;  // re-approach speed as a fraction of the limit (0..1)
  Eigen::Isometry3d filtered_ = Eigen::Isometry3d::Identity();  // filtered goal
  int64_t last_goal_us_ = 0;
  int64_t goal_tag_ = -1;
  SafetyCounters c_;
  Telemetry tel_;
};

}  // namespace vhmmt::ctrl
