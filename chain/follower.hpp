// The follower rig: MuJoCo world, the libfranka-like robot and the scenario's controller
// (Algorithm 1 or Cartesian impedance), stepped one control period at a time. Models are loaded
// once per run (Models::load) and shared by every rig a run builds (calibration, sweep,
// teleoperation).
#pragma once

#include <algorithm>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "chain/spec.hpp"
#include "chain/summary.hpp"
#include "comm/validate.hpp"
#include "controllers/cartesian_impedance.hpp"
#include "controllers/joint_impedance.hpp"
#include "sim/robot.hpp"
#include "sim/world.hpp"

namespace vhmmt::chain {

/// The run's models, loaded once: the URDF's kinematics and the phantom (with the scenario's
/// contact-stiffness override applied).
struct Models {
  std::string urdf_path;
  std::shared_ptr<const ctrl::Kinematics> kin;
  std::shared_ptr<const sim::PhantomSpec> phantom;
  /// @throws vhmmt::ConfigError / std::runtime_error naming the file.
  static Models load(const Scenario& s);
};

struct RigOptions {
  std::string mjcf_out_path;                      ///< where the scene MJCF is written ("" = temp)
  std::optional<std::array<double, 7>> initial_q; ///< overrides the scenario's start
  std::function<void(sim::WorldConfig&)> customize;  ///< e.g. calibration markers
};

class Follower {
 public:
  /// Without robot.initial_q (or opt.initial_q) the robot starts at the IK solution of the
  /// first waypoint. @throws std::runtime_error (unreachable first waypoint, model errors).
  Follower(const Scenario& s, const Models& m, const RigOptions& opt = {});

  /// A goal flange pose sTf (base frame) stamped `utime` (robot clock, us); `tag` identifies it
  /// (e.g. goal_pose_t.seq) and comes back from goalTag() once the controller really uses it.
  void submitGoal(utime_t utime, const Eigen::Isometry3d& sTf, int64_t tag = -1);
  /// The tag of the goal the control loop is executing (-1: none yet).
  int64_t goalTag() const;
  /// One control period. After a robot reflex the rig recovers automatically (the policy of
  /// SafetyConfig::max_reflex_recoveries): the robot's error recovery, a fresh controller
  /// holding compliantly from the measured pose, goals ignored until the force has been below
  /// the limit for reflex_quiet_s. Returns false (and sets reflex() to the cause) once the
  /// policy gives up: one reflex too many, or no quiet within reflex_recovery_timeout_s.
  bool step();
  /// True while recovering from a reflex (goals are dropped and counted).
  bool recovering() const { return recovering_; }

  sim::World& world() { return *world_; }
  const sim::World& world() const { return *world_; }
  sim::Robot& robot() { return *robot_; }
  const ctrl::Kinematics& kinematics() const { return *kin_; }
  /// The controller's counters, those of controllers replaced by recoveries included.
  ctrl::SafetyCounters counters() const;
  const ctrl::SafetyConfig& safetyConfig() const;
  /// The controller's stiffness along the surface normal (N/m): the Cartesian impedance's
  /// k_trans_normal; +inf for Algorithm 1 (stiff: its drift compensation holds the goal).
  double normalStiffness() const;
  /// How far a probe-face goal sTu (base frame) may still move inward along the surface normal
  /// before the controller's motion guard rejects it (m; ctrl::guardRoom).
  double guardRoom(const Eigen::Isometry3d& sTu) const {
    return ctrl::guardRoom(safetyConfig(), sTu.translation());
  }
  const std::string& reflex() const { return reflex_; }
  /// The last reflex the rig recovered from ("" if none).
  const std::string& lastRecoveredReflex() const { return last_reflex_; }
  /// Every reflex the rig recovered from, in order (time, cause, force, limit).
  const std::vector<RecoveredReflex>& recoveredReflexes() const { return recovered_; }
  utime_t now() const { return world_->timeUs(); }
  Eigen::Isometry3d sTw() const { return world_->wTs().inverse(); }
  /// Probe pose the given flange goal corresponds to (world frame): wTs sTf fTu.
  Eigen::Isometry3d probeGoalInWorld(const Eigen::Isometry3d& sTf) const {
    return world_->wTs() * sTf * kin_->fTu();
  }

 private:
  std::shared_ptr<const ctrl::Kinematics> kin_;
  std::unique_ptr<sim::World> world_;
  std::unique_ptr<sim::Robot> robot_;
  void makeController();                     // a fresh controller from the configs below
  bool recoverFrom(const std::string& why);   // false: the recovery policy gives up
  void updateRecovery();                      // quiet time while recovering
  void logBranchSwitch();                     // a log line for goals held by the IK branch guard

  std::optional<ctrl::JointImpedanceConfig> alg1_cfg_;
  std::optional<ctrl::CartesianImpedanceConfig> cart_cfg_;
  std::unique_ptr<ctrl::JointImpedanceController> alg1_;
  std::unique_ptr<ctrl::CartesianImpedanceController> cart_;
  ctrl::ControlCallback callback_;
  std::string reflex_, last_reflex_;
  std::vector<RecoveredReflex> recovered_;
  ctrl::SafetyCounters replaced_;  // counters of the controllers replaced by a recovery
  bool recovering_ = false;
  double recovering_s_ = 0.0, quiet_s_ = 0.0;
  uint64_t branch_seen_ = 0;  // branch switches of the current controller already logged
  uint64_t guard_seen_ = 0;   // guard rejections (all controllers of the run) already logged
  void logGuardRejections();
  comm::RateLimitedLog log_;
};

/// The contact figures of one control cycle: peak |F| (max_contact_force_n, as the force limit
/// and the reflex measure it), peak normal force, peak indentation.
void accumulateContact(const sim::ContactState& c, FollowerFigures& f);

/// The robot's contact-force reflex (libfranka-like) above the controller's limit: the cap holds
/// the force at the limit, the reflex stops the motion if it ever is exceeded by this margin.
double forceReflexThreshold(double force_limit_n);

/// The motion guards' surface: the phantom's top (point, outward normal in s) and the footprint
/// half extents inside which pressing below it is allowed (2 cm in from the edges).
struct SurfaceGuard {
  Eigen::Vector3d point_s = Eigen::Vector3d::Zero(), normal_s = Eigen::Vector3d::UnitZ();
  Eigen::Vector2d half_extent = Eigen::Vector2d::Zero();
  Eigen::Vector3d x_axis_s = Eigen::Vector3d::UnitX();  ///< the block's long axis (the footprint's x)
  double stiffness_n_per_m = 0.0;  ///< the surface's full-face contact stiffness
};
SurfaceGuard surfaceGuard(const sim::PhantomSpec& ph, const Eigen::Isometry3d& wTs);

/// Configures the controller's motion guard on the surface g for a controller of normal
/// stiffness k_normal_n_per_m (N/m; +inf: stiff). The allowed goal penetration is the larger of
/// sc.max_penetration_m (the floor) and the depth at which that controller presses
/// sc.force_limit_n on the surface (ctrl::pressDepthAtLimit): deeper goals ask for more than
/// the limit and are rejected.
void guardSurface(const SurfaceGuard& g, double k_normal_n_per_m, ctrl::SafetyConfig& sc);

/// The force-pressing admittance of scripted follower motion: moves the goal along -z_p until
/// the measured normal force equals the target, at most max_depth below the scripted path (< 0:
/// no cap of its own, Scenario::max_press_depth_m) and never into the region the motion guard
/// rejects: `room` is how far the path's goal may move inward before the guard rejects it
/// (Follower::guardRoom of the path's probe-face goal), so the loop never asks for more than the
/// force limit. Its time constant is 1 / (gain k), k the series stiffness of the controller
/// along the normal and the surface (Algorithm 1: the surface's; docs/safety.md).
struct ForceLoop {
  static constexpr double kMaxLift = 0.01;      ///< at most this far above the path (m)
  static constexpr double kRelax = 0.02;        ///< back to the path without a target (m/s)
  static constexpr double kGuardMargin = 1e-5;  ///< stays this far inside the guard (m, rounding)
  double gain, max_depth, offset = 0.0;
  double update(double target_n, double measured_n, double dt, double room) {
    double deepest = room - kGuardMargin;
    if (max_depth >= 0) deepest = std::min(deepest, max_depth);
    if (target_n > 0.0) {
      offset += dt * gain * (target_n - measured_n);
      offset = std::clamp(offset, -kMaxLift, std::max(deepest, -kMaxLift));
    } else {  // relaxing back to the path (never lifted above it for the guard's sake)
      offset = std::min(offset - std::clamp(offset, -kRelax * dt, kRelax * dt), std::max(deepest, 0.0));
    }
    return offset;
  }
};

/// Orientation of u in p for a waypoint: "probe down" (u's z along -z_p, u's x along x_p) then
/// the waypoint's roll-pitch-yaw about u's axes.
Eigen::Matrix3d probeOrientation(const Eigen::Vector3d& rpy);

/// The scripted probe goal: pTu interpolated between waypoints (smoothstep in position, slerp in
/// orientation) and the force target of the current segment.
Eigen::Isometry3d scriptedProbePose(const std::vector<Waypoint>& wps, double t_s, double* force_n);

}  // namespace vhmmt::chain
