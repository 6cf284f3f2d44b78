// The follower at the level where the force limit must hold: sim::World + sim::Robot + the
// controller (Algorithm 1) fed through the link (comm::DelayLine) and comm::GoalValidator, as
// the follower side of the chain sees it. No tools/runner. Used by the randomised stress test,
// the reproductions of the cases and the fault soak.
//
// Frames: the robot base s is the world frame here (wTs = I); phantom top surface at z_top.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include "comm/delay_line.hpp"
#include "comm/transport.hpp"
#include "comm/validate.hpp"
#include "controllers/ik.hpp"
#include "controllers/joint_impedance.hpp"
#include "sim/robot.hpp"
#include "sim/world.hpp"
#include "vhmmt_msgs/goal_pose_t.hpp"

namespace vhmmt::testing {

inline const ctrl::Kinematics& rigKinematics() {
  static const ctrl::Kinematics k = ctrl::Kinematics::fromUrdf("models/panda/panda_probe.urdf");
  return k;
}

/// Probe pointing down (u's z along -z_s), rotated by `yaw` about the vertical, tilted by `tilt`.
inline Eigen::Matrix3d probeDown(double yaw = 0.0, double tilt_x = 0.0, double tilt_y = 0.0) {
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(tilt_y, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(tilt_x, Eigen::Vector3d::UnitX()) *
          Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

/// Tolerance of the force limit: limit + max(10 %, 1 N).
inline double forceBound(double limit_n) { return limit_n + std::max(0.1 * limit_n, 1.0); }

struct RigStats {
  double max_force_n = 0;          ///< max |F| over the control cycles
  double max_overshoot_n = -1e9;   ///< max (|F| - limit)
  int64_t cycles = 0;
  int64_t violation_cycles = 0;    ///< cycles with |F| > forceBound(limit)
  double max_probe_speed = 0;      ///< m/s, probe face
  double max_reapproach_speed = 0; ///< m/s, probe face while re-approaching
  int64_t sent = 0, delivered = 0, accepted = 0;
  std::string reflex;              ///< the robot's reflex message, if it stopped
  int64_t recoveries = 0;          ///< reflexes recovered from (FollowerRig::recover)
};

class FollowerRig {
 public:
  struct Options {
    double force_limit_n = 10.0;
    comm::LinkParams link;
    uint64_t seed = 1;
    bool surface_plane = true;      ///< configure the phantom top as the guard plane
    bool force_reflex = true;       ///< robot reflex at limit + half the tolerance
    bool validator = true;          ///< comm::GoalValidator on the link's output
    bool force_cap = true;          ///< the torque-level cap (false: the old back-off only)
    double reapproach_scale = ctrl::SafetyConfig().reapproach_scale;  ///< >= 1: no re-approach
  };

  /// The shared world (built once; reset() puts the robot back). Phantom top at z 0.06 m.
  static sim::World& world() {
    static sim::World w([] {
      sim::WorldConfig wc;
      wc.urdf_path = "models/panda/panda_probe.urdf";
      wc.phantom_path = "models/phantom/branched_vessel.yaml";
      return wc;
    }());
    return w;
  }
  static double zTop() { return world().phantom().wTp.translation().z(); }

  /// Puts the robot at rest with the probe face at sTu_start (IK from home) and builds a new
  /// robot, controller, link and validator.
  void reset(const Options& o, const Eigen::Isometry3d& sTu_start) {
    o_ = o;
    const ctrl::Kinematics& k = rigKinematics();
    ctrl::Vec7 home;
    home << 0, 0, 0, -1.5708, 0, 1.5708, -0.7854;
    const ctrl::IkResult r = ctrl::InverseKinematics(k).solve(sTu_start * k.fTu().inverse(), home);
    const ctrl::Vec7 q = r.success ? r.q : home;
    const ctrl::Vec7 dq = ctrl::Vec7::Zero();
    world().setJointState(q.data(), dq.data());
    sim::RobotConfig rc;
    rc.limit_rate = true;
    if (o.force_reflex)
      rc.force_reflex_n = o.force_limit_n + 0.5 * (forceBound(o.force_limit_n) - o.force_limit_n);
    ctl_.reset();
    robot_ = std::make_unique<sim::Robot>(world(), rc);
    ctrl::JointImpedanceConfig cfg;
    cfg.safety.force_limit_n = o.force_limit_n;
    cfg.safety.force_cap = o.force_cap;
    cfg.safety.reapproach_scale = o.reapproach_scale;
    cfg.safety.surface_plane = o.surface_plane;
    cfg.safety.surface_point = world().phantom().wTp.translation();
    cfg.safety.surface_normal = Eigen::Vector3d::UnitZ();
    // the block's top, shrunk by half the probe face: no pressing over its edge
    const Eigen::Vector2d half = 0.5 * world().phantom().size_m.head<2>() - Eigen::Vector2d(0.02, 0.02);
    cfg.safety.surface_half_extent = half;
    cfg_ = cfg;
    ctl_ = std::make_unique<ctrl::JointImpedanceController>(k, robot_->model(), cfg);
    cb_ = ctl_->callback();
    link_ = std::make_unique<comm::DelayLine>(o.link, o.seed);
    comm::GoalLimits gl;
    gl.fresh.expected_delay_us = o.link.delay_us + o.link.jitter_us;
    gl.surface_plane = o.surface_plane;
    gl.surface_point = world().phantom().wTp.translation();
    gl.fTu = k.fTu();
    gl.surface_half_extent = half;
    val_ = std::make_unique<comm::GoalValidator>(gl, "GOAL_POSE", 1000000,
                                                 [](const std::string&) {});
    val_->setReference(world().flangePose().translation(),
                       quatWxyz(world().flangePose().linear()), now());
    stats_ = RigStats{};
  }

  vhmmt::utime_t now() const { return world().timeUs(); }

  /// The expert sends a goal probe pose sTu (base frame) now, as goal_pose_t of the flange.
  void send(const Eigen::Isometry3d& sTu) {
    const Eigen::Isometry3d sTf = sTu * rigKinematics().fTu().inverse();
    vhmmt_msgs::goal_pose_t g{};
    g.utime = now();
    g.seq = ++seq_;
    for (int i = 0; i < 3; ++i) g.position[i] = sTf.translation()[i];
    const Eigen::Vector4d q = quatWxyz(sTf.linear());
    for (int i = 0; i < 4; ++i) g.orientation[i] = q[i];
    g.mode = 4;
    sendRaw(comm::encode(g));
  }
  void sendRaw(const std::vector<uint8_t>& bytes) {
    ++stats_.sent;
    link_->push("GOAL_POSE", bytes.data(), bytes.size(), now());
  }

  /// One control cycle: deliver what the link releases, validate, submit, step, measure.
  /// Returns false once the robot stopped (reflex).
  bool step() {
    link_->release(now(), [&](const comm::Packet& p) { deliver(p); });
    if (!robot_->reflex().empty()) return false;
    bool ok = true;
    try {
      robot_->controlOnce(cb_);
    } catch (const ctrl::ControlException& e) {
      stats_.reflex = e.what();
      ok = false;
    }
    measure();
    return ok;
  }

  /// After a reflex: automatic error recovery and a fresh controller (as an operator would
  /// acknowledge the stop and restart the control loop). Counted in RigStats::recoveries.
  void recover() {
    ctl_.reset();
    robot_->recover();
    ctl_ = std::make_unique<ctrl::JointImpedanceController>(rigKinematics(), robot_->model(), cfg_);
    cb_ = ctl_->callback();
    ++stats_.recoveries;
  }

  double force() const { return world().contact().force_w.norm(); }
  Eigen::Isometry3d probe() const {
    return rigKinematics().forward(robot_->lastState().q) * rigKinematics().fTu();
  }
  Eigen::Vector3d probeVelocity() const {
    const ctrl::RobotState& s = robot_->lastState();
    return (rigKinematics().jacobian(s.q, rigKinematics().fTu()) * s.dq).head<3>();
  }
  const RigStats& stats() const { return stats_; }
  ctrl::JointImpedanceController& controller() { return *ctl_; }
  comm::GoalValidator& validator() { return *val_; }
  sim::Robot& robot() { return *robot_; }

  static Eigen::Vector4d quatWxyz(const Eigen::Matrix3d& R) {
    const Eigen::Quaterniond q(R);
    return {q.w(), q.x(), q.y(), q.z()};
  }

 private:
  void deliver(const comm::Packet& p) {
    ++stats_.delivered;
    vhmmt_msgs::goal_pose_t g;
    if (o_.validator) {
      if (val_->checkRaw(p.data.data(), p.data.size(), now(), g) != comm::Reject::None) return;
    } else if (!comm::decodeStrict(p.data.data(), p.data.size(), g)) {
      return;
    }
    ++stats_.accepted;
    Eigen::Isometry3d sTf = Eigen::Isometry3d::Identity();
    sTf.translation() = Eigen::Vector3d(g.position[0], g.position[1], g.position[2]);
    sTf.linear() = Eigen::Quaterniond(g.orientation[0], g.orientation[1], g.orientation[2],
                                      g.orientation[3])
                       .normalized()
                       .toRotationMatrix();
    ctl_->submitGoal(g.utime, sTf, g.seq);
  }
  void measure() {
    const double f = force();
    ++stats_.cycles;
    stats_.max_force_n = std::max(stats_.max_force_n, f);
    stats_.max_overshoot_n = std::max(stats_.max_overshoot_n, f - o_.force_limit_n);
    if (f > forceBound(o_.force_limit_n)) ++stats_.violation_cycles;
    const ctrl::RobotState& s = robot_->lastState();
    const double v = (rigKinematics().jacobian(s.q, rigKinematics().fTu()) * s.dq)
                         .head<3>()
                         .norm();
    stats_.max_probe_speed = std::max(stats_.max_probe_speed, v);
    if (ctl_->telemetry().reapproach)
      stats_.max_reapproach_speed = std::max(stats_.max_reapproach_speed, v);
  }

  Options o_;
  ctrl::JointImpedanceConfig cfg_;
  std::unique_ptr<sim::Robot> robot_;
  std::unique_ptr<ctrl::JointImpedanceController> ctl_;
  ctrl::ControlCallback cb_;
  std::unique_ptr<comm::DelayLine> link_;
  std::unique_ptr<comm::GoalValidator> val_;
  int64_t seq_ = 0;
  RigStats stats_;
};

}  // namespace vhmmt::testing
