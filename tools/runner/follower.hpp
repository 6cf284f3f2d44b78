// The follower side in lockstep: MuJoCo world, the libfranka-like robot and the scenario's
// controller (Algorithm 1 or Cartesian impedance), stepped one control period at a time.
#pragma once

#include <algorithm>
#include <functional>
#include <memory>
#include <string>

#include "controllers/cartesian_impedance.hpp"
#include "controllers/joint_impedance.hpp"
#include "sim/robot.hpp"
#include "sim/world.hpp"
#include "tools/runner/scenario.hpp"

namespace vhmmt::runner {

class Follower {
 public:
  /// Builds the world (scene MJCF written to out_dir/scene.xml), robot and controller. Without
  /// robot.initial_q the robot starts at the IK solution of the first waypoint.
  /// @throws std::runtime_error (unreachable first waypoint, model errors).
  /// `customize` may add to the scene before it is built (e.g. calibration markers).
  Follower(const Scenario& s, const std::string& out_dir,
           const std::function<void(sim::WorldConfig&)>& customize = {});

  /// A goal flange pose sTf (base frame) stamped `utime` (robot clock, us).
  void submitGoal(utime_t utime, const Eigen::Isometry3d& sTf);
  /// One control period. Returns false (and sets reflex()) if the robot stopped the motion.
  bool step();

  sim::World& world() { return *world_; }
  const sim::World& world() const { return *world_; }
  sim::Robot& robot() { return *robot_; }
  const ctrl::Kinematics& kinematics() const { return kin_; }
  ctrl::SafetyCounters counters() const;
  const std::string& reflex() const { return reflex_; }
  utime_t now() const { return world_->timeUs(); }
  /// Probe pose the given flange goal corresponds to (world frame): wTs sTf fTu.
  Eigen::Isometry3d probeGoalInWorld(const Eigen::Isometry3d& sTf) const {
    return world_->wTs() * sTf * kin_.fTu();
  }

 private:
  ctrl::Kinematics kin_;
  std::unique_ptr<sim::World> world_;
  std::unique_ptr<sim::Robot> robot_;
  std::unique_ptr<ctrl::JointImpedanceController> alg1_;
  std::unique_ptr<ctrl::CartesianImpedanceController> cart_;
  ctrl::ControlCallback callback_;
  std::string reflex_;
};

/// The force-pressing admittance of scripted follower motion: moves the goal along -z_p until
/// the measured normal force equals the target.
struct ForceLoop {
  double gain, max_depth, offset = 0.0;
  double update(double target_n, double measured_n, double dt) {
    if (target_n > 0.0)
      offset = std::clamp(offset + dt * gain * (target_n - measured_n), -0.01, max_depth);
    else
      offset -= std::clamp(offset, -0.02 * dt, 0.02 * dt);
    return offset;
  }
};

/// Orientation of u in p for a waypoint: "probe down" (u's z along -z_p, u's x along x_p) then
/// the waypoint's roll-pitch-yaw about u's axes.
Eigen::Matrix3d probeOrientation(const Eigen::Vector3d& rpy);

/// The scripted probe goal: pTu interpolated between waypoints (smoothstep in position, slerp in
/// orientation) and the force target of the current segment.
Eigen::Isometry3d scriptedProbePose(const std::vector<Waypoint>& wps, double t_s, double* force_n);

}  // namespace vhmmt::runner
