#include "chain/follower.hpp"

#include <filesystem>
#include <memory>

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
  if (!r0.success) throw std::runtime_error(s.source + ": the first waypoint is unreachable (" + r0.message + ")");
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
  auto guarded = [&g](ctrl::SafetyConfig& sc) {
    sc.surface_plane = true;
    sc.surface_point = g.point_s;
    sc.surface_normal = g.normal_s;
    sc.surface_half_extent = g.half_extent;
  };
  if (s.controller == "cartesian_impedance") {
    auto cfg = s.cartesianConfig();
    guarded(cfg.safety);  // the same motion guards and force cap as Algorithm 1
    cfg.surface_normal = (wc.wTs.inverse().linear() * m.phantom->wTp.linear()).col(2);
    for (int i = 0; i < 7; ++i) cfg.q_rest[i] = wc.initial_q[i];
    cart_ = std::make_unique<ctrl::CartesianImpedanceController>(*kin_, robot_->model(), cfg);
    callback_ = cart_->callback();
  } else {
    auto cfg = s.algorithm1Config();
    guarded(cfg.safety);
    alg1_ = std::make_unique<ctrl::JointImpedanceController>(*kin_, robot_->model(), cfg);
    callback_ = alg1_->callback();
  }
}

void Follower::submitGoal(utime_t utime, const Eigen::Isometry3d& sTf, int64_t tag) {
  if (alg1_) alg1_->submitGoal(utime, sTf, tag);
  if (cart_) cart_->submitGoal(utime, sTf, tag);
}

int64_t Follower::goalTag() const { return alg1_ ? alg1_->goalTag() : cart_->goalTag(); }

double forceReflexThreshold(double force_limit_n) {
  return force_limit_n + 0.5 * std::max(0.1 * force_limit_n, 1.0);
}

SurfaceGuard surfaceGuard(const sim::PhantomSpec& ph, const Eigen::Isometry3d& wTs) {
  SurfaceGuard g;
  const Eigen::Isometry3d sTp = wTs.inverse() * ph.wTp;
  g.point_s = sTp.translation();
  g.normal_s = sTp.linear().col(2);
  g.half_extent = (0.5 * ph.size_m.head<2>() - Eigen::Vector2d::Constant(0.005)).cwiseMax(0.0);
  return g;
}

bool Follower::step() {
  if (!reflex_.empty()) return false;
  try {
    robot_->controlOnce(callback_);
  } catch (const ctrl::ControlException& e) {
    reflex_ = e.what();
    return false;
  }
  return true;
}

ctrl::SafetyCounters Follower::counters() const { return alg1_ ? alg1_->counters() : cart_->counters(); }

}  // namespace vhmmt::chain
