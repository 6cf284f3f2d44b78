#include "chain/follower.hpp"

#include <filesystem>
#include <limits>
#include <memory>
#include <sstream>

#include "controllers/ik.hpp"

namespace vhmmt::chain {

Eigen::Matrix3d probeOrientation(const Eigen::Vector3d& rpy) {
  const Eigen::Matrix3d down = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d extra = (Eigen::AngleAxisd(rpy[2], Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(rpy[1], Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(rpy[0], Eigen::Vector3d::UnitX()))
                                    .toRotationMatrix();
  return down * extra;
}

Eigen::Isometry3d scriptedProbePose(const std::vector<Waypoint>& wps, double t, double* force_n) {
  if (wps.empty()) throw std::invalid_argument("scriptedProbePose: no waypoints");
  size_t i = 0;
  while (i + 1 < wps.size() && wps[i + 1].t_s <= t) ++i;
  const Waypoint& a = wps[i];
  *force_n = a.force_n;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  if (i + 1 >= wps.size() || t <= a.t_s) {
    T.linear() = probeOrientation(a.rpy);
    T.translation() = a.xyz_p;
    return T;
  }
  const Waypoint& b = wps[i + 1];
  const double u = (t - a.t_s) / (b.t_s - a.t_s);
  const double s = u * u * (3.0 - 2.0 * u);  // smoothstep: zero velocity at the waypoints
  const Eigen::Quaterniond qa(probeOrientation(a.rpy)), qb(probeOrientation(b.rpy));
  T.linear() = qa.slerp(s, qb).toRotationMatrix();
  T.translation() = (1.0 - s) * a.xyz_p + s * b.xyz_p;
  return T;
}

Models Models::load(const Scenario& s) {
  Models m;
  m.urdf_path = s.urdf_path;
  m.kin = std::make_shared<const ctrl::Kinematics>(ctrl::Kinematics::fromUrdf(s.urdf_path));
  sim::PhantomSpec ph = sim::PhantomSpec::load(s.phantom_path);
  if (s.contact_stiffness_n_per_m > 0) ph.contact.stiffness_n_per_m = s.contact_stiffness_n_per_m;
  m.phantom = std::make_shared<const sim::PhantomSpec>(std::move(ph));
  return m;
}

namespace {

/// The start configuration: IK of the first waypoint from the home pose.
std::array<double, 7> startAtFirstWaypoint(const Scenario& s, const Models& m, const Eigen::Isometry3d& wTs) {
  double f0;
  const Eigen::Isometry3d sTf0 =
      wTs.inverse() * m.phantom->wTp * scriptedProbePose(s.waypoints, 0.0, &f0) * m.kin->fTu().inverse();
  ctrl::Vec7 home;
  for (int i = 0; i < 7; ++i) home[i] = s.initial_q[i];
  ctrl::IkConfig ikc = s.algorithm1.ik;
  ikc.joint_margin_rad = s.safety.joint_margin_rad;
  const ctrl::InverseKinematics ik(*m.kin, ikc);
  const ctrl::IkResult r0 = ik.solve(sTf0, home, s.seed);
  if (!r0.success) throw ConfigError(s.source + ": the first waypoint is unreachable (" + r0.message + ")");
  std::array<double, 7> q;
  for (int i = 0; i < 7; ++i) q[i] = r0.q[i];
  return q;
}

}  // namespace

Follower::Follower(const Scenario& s, const Models& m, const RigOptions& opt) : kin_(m.kin) {
  sim::WorldConfig wc;
  wc.urdf_path = m.urdf_path;
  wc.phantom = m.phantom;
  wc.kinematics = m.kin;
  wc.timestep_s = 1.0 / s.rates.physics_hz;
  wc.initial_q = s.initial_q;
  wc.friction.scale = s.friction_scale;
  wc.mjcf_out_path = opt.mjcf_out_path;
  if (opt.initial_q) wc.initial_q = *opt.initial_q;
  else if (!s.initial_q_given) wc.initial_q = startAtFirstWaypoint(s, m, wc.wTs);
  if (opt.customize) opt.customize(wc);
  world_ = std::make_unique<sim::World>(wc);
  sim::RobotConfig rc;
  rc.control_period_s = 1.0 / s.rates.control_hz;
  rc.limit_rate = s.limit_rate;
  rc.seed = s.seed;
  rc.force_reflex_n = forceReflexThreshold(s.safety.force_limit_n);
  robot_ = std::make_unique<sim::Robot>(*world_, rc);
  const SurfaceGuard g = surfaceGuard(*m.phantom, wc.wTs);
  // the same motion guards and force cap for both controllers; the normal spring sets the depth
  if (s.controller == "cartesian_impedance") {
    cart_cfg_ = s.cartesianConfig();
    cart_cfg_->surface_normal = (wc.wTs.inverse().linear() * m.phantom->wTp.linear()).col(2);
    for (int i = 0; i < 7; ++i) cart_cfg_->q_rest[i] = wc.initial_q[i];
  } else {
    alg1_cfg_ = s.algorithm1Config();
  }
  guardSurface(g, normalStiffness(), cart_cfg_ ? cart_cfg_->safety : alg1_cfg_->safety);
  makeController();
}

void Follower::makeController() {
  branch_seen_ = 0;
  alg1_.reset();
  cart_.reset();
  if (cart_cfg_) {
    cart_ = std::make_unique<ctrl::CartesianImpedanceController>(*kin_, robot_->model(),
                                                                 *cart_cfg_);
    callback_ = cart_->callback();
  } else {
    alg1_ = std::make_unique<ctrl::JointImpedanceController>(*kin_, robot_->model(), *alg1_cfg_);
    callback_ = alg1_->callback();
  }
}

void Follower::submitGoal(utime_t utime, const Eigen::Isometry3d& sTf, int64_t tag) {
  if (recovering_) {
    ++replaced_.goals_dropped_recovering;
    return;
  }
  if (alg1_) alg1_->submitGoal(utime, sTf, tag);
  if (cart_) cart_->submitGoal(utime, sTf, tag);
}

int64_t Follower::goalTag() const { return alg1_ ? alg1_->goalTag() : cart_->goalTag(); }

void accumulateContact(const sim::ContactState& c, FollowerFigures& f) {
  f.max_contact_force_n = std::max(f.max_contact_force_n, c.force_w.norm());
  f.max_normal_force_n = std::max(f.max_normal_force_n, c.normal_force_n);
  f.max_indentation_m = std::max(f.max_indentation_m, c.indentation_m);
}

double forceReflexThreshold(double force_limit_n) {
  return force_limit_n + 0.5 * std::max(0.1 * force_limit_n, 1.0);
}

void guardSurface(const SurfaceGuard& g, double k_normal_n_per_m, ctrl::SafetyConfig& sc) {
  sc.surface_plane = true;
  sc.surface_point = g.point_s;
  sc.surface_normal = g.normal_s;
  sc.surface_half_extent = g.half_extent;
  sc.surface_x_axis = g.x_axis_s;
  sc.surface_stiffness_n_per_m = g.stiffness_n_per_m;
  // goals down to where the spring reaches the force limit ask for no more than the limit
  sc.max_penetration_m = std::max(
      sc.max_penetration_m, ctrl::pressDepthAtLimit(sc.force_limit_n, k_normal_n_per_m, g.stiffness_n_per_m));
}

SurfaceGuard surfaceGuard(const sim::PhantomSpec& ph, const Eigen::Isometry3d& wTs) {
  SurfaceGuard g;
  const Eigen::Isometry3d sTp = wTs.inverse() * ph.wTp;
  g.point_s = sTp.translation();
  g.normal_s = sTp.linear().col(2);
  g.x_axis_s = sTp.linear().col(0);
  g.half_extent = (0.5 * ph.size_m.head<2>() - Eigen::Vector2d::Constant(0.005)).cwiseMax(0.0);
  g.stiffness_n_per_m = ph.contact.stiffness_n_per_m;
  return g;
}

bool Follower::step() {
  if (!reflex_.empty()) return false;
  // a recovered robot steps in the same period (bounded: every reflex uses up one recovery)
  for (;;) {
    try {
      robot_->controlOnce(callback_);
      break;
    } catch (const ctrl::ControlException& e) {
      if (!recoverFrom(e.what())) return false;
    }
  }
  if (recovering_) updateRecovery();
  if (alg1_ && alg1_->branchSwitches() != branch_seen_) logBranchSwitch();
  logGuardRejections();
  return reflex_.empty();
}

void Follower::logGuardRejections() {
  // every control period: the controller's own counter, not the whole counters() struct
  const uint64_t n = replaced_.rejected_guard + (alg1_ ? alg1_->guardRejections() : cart_->guardRejections());
  if (n == guard_seen_) return;
  guard_seen_ = n;
  std::ostringstream os;
  os << "follower: t=" << 1e-6 * double(now()) << " s: goal rejected by the motion guard (below the phantom's "
     << "surface or the floor, out of the arm's reach, or in the base keep-out): holding the last accepted goal ("
     << n << " so far)";
  log_.log("goal_guard", os.str(), now());
}

void Follower::logBranchSwitch() {
  branch_seen_ = alg1_->branchSwitches();
  std::ostringstream os;
  os << "follower: t=" << 1e-6 * double(now()) << " s: IK solution switched arm branches (more than "
     << alg1_cfg_->safety.max_ik_step_rad << " rad from the previous solution and the measured q): goal "
     << "not used, holding compliantly (" << counters().rejected_ik_branch << " so far)";
  log_.log("ik_branch", os.str(), now());
}

const ctrl::SafetyConfig& Follower::safetyConfig() const {
  return alg1_cfg_ ? alg1_cfg_->safety : cart_cfg_->safety;
}

double Follower::normalStiffness() const {
  return cart_cfg_ ? cart_cfg_->k_trans_normal : std::numeric_limits<double>::infinity();
}

bool Follower::recoverFrom(const std::string& why) {
  const ctrl::SafetyConfig& sc = safetyConfig();
  const uint64_t done = replaced_.reflex_recoveries;
  if (done >= static_cast<uint64_t>(std::max(0, sc.max_reflex_recoveries))) {
    reflex_ = done == 0 ? why
                        : why + " (after " + std::to_string(done) + " recoveries, the maximum)";
    return false;
  }
  replaced_ += alg1_ ? alg1_->counters() : cart_->counters();  // they stay in the totals
  ++replaced_.reflex_recoveries;
  last_reflex_ = why;
  // the stopped robot's state: the force it stopped at (the reflex sampled it)
  recovered_.push_back({1e-6 * double(now()), why, robot_->lastState().O_F_ext_hat_K.head<3>().norm(),
                        sc.force_limit_n});
  robot_->recover();
  makeController();  // starts from the measured state and holds there
  recovering_ = true;
  recovering_s_ = quiet_s_ = 0.0;
  return true;
}

void Follower::updateRecovery() {
  const ctrl::SafetyConfig& sc = safetyConfig();
  const double dt = robot_->config().control_period_s;
  const double f = robot_->lastState().O_F_ext_hat_K.head<3>().norm();
  recovering_s_ += dt;
  quiet_s_ = f < sc.force_limit_n ? quiet_s_ + dt : 0.0;
  if (quiet_s_ >= sc.reflex_quiet_s) {
    recovering_ = false;  // re-armed: the next goal is re-approached from here
  } else if (recovering_s_ > sc.reflex_recovery_timeout_s) {
    std::ostringstream os;
    os << "reflex recovery: contact force " << f << " N still above the limit "
       << sc.force_limit_n << " N " << sc.reflex_recovery_timeout_s << " s after: " << last_reflex_;
    reflex_ = os.str();
  }
}

ctrl::SafetyCounters Follower::counters() const {
  ctrl::SafetyCounters c = alg1_ ? alg1_->counters() : cart_->counters();
  c += replaced_;
  return c;
}

}  // namespace vhmmt::chain
