#include "tools/runner/follower.hpp"

#include <filesystem>

#include "controllers/ik.hpp"

namespace vhmmt::runner {
namespace fs = std::filesystem;

Eigen::Matrix3d probeOrientation(const Eigen::Vector3d& rpy) {
  const Eigen::Matrix3d down = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d extra = (Eigen::AngleAxisd(rpy[2], Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(rpy[1], Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(rpy[0], Eigen::Vector3d::UnitX()))
                                    .toRotationMatrix();
  return down * extra;
}

Eigen::Isometry3d scriptedProbePose(const std::vector<Waypoint>& wps, double t, double* force_n) {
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

Follower::Follower(const Scenario& s, const std::string& out_dir,
                   const std::function<void(sim::WorldConfig&)>& customize)
    : kin_(ctrl::Kinematics::fromUrdf(s.urdf_path)) {
  sim::WorldConfig wc;
  wc.urdf_path = s.urdf_path;
  wc.phantom_path = s.phantom_path;
  wc.timestep_s = 1.0 / s.rates.physics_hz;
  wc.initial_q = s.initial_q;
  wc.friction.scale = s.friction_scale;
  wc.mjcf_out_path = (fs::path(out_dir) / "scene.xml").string();
  const sim::PhantomSpec ph = sim::PhantomSpec::load(s.phantom_path);
  if (s.contact_stiffness_n_per_m > 0) {
    wc.override_contact = true;
    wc.contact = ph.contact;
    wc.contact.stiffness_n_per_m = s.contact_stiffness_n_per_m;
  }
  if (!s.initial_q_given) {
    // start at the first waypoint: IK from the home pose
    double f0;
    const Eigen::Isometry3d sTf0 = wc.wTs.inverse() * ph.wTp * scriptedProbePose(s.waypoints, 0.0, &f0) * kin_.fTu().inverse();
    ctrl::Vec7 home;
    for (int i = 0; i < 7; ++i) home[i] = s.initial_q[i];
    ctrl::IkConfig ikc = s.algorithm1.ik;
    ikc.joint_margin_rad = s.algorithm1.safety.joint_margin_rad;
    const ctrl::InverseKinematics ik(kin_, ikc);
    const ctrl::IkResult r0 = ik.solve(sTf0, home, s.seed);
    if (!r0.success) throw std::runtime_error(s.source + ": the first waypoint is unreachable (" + r0.message + ")");
    for (int i = 0; i < 7; ++i) wc.initial_q[i] = r0.q[i];
  }
  if (customize) customize(wc);
  world_ = std::make_unique<sim::World>(wc);
  sim::RobotConfig rc;
  rc.control_period_s = 1.0 / s.rates.control_hz;
  rc.limit_rate = s.limit_rate;
  rc.seed = s.seed;
  robot_ = std::make_unique<sim::Robot>(*world_, rc);
  if (s.controller == "cartesian_impedance") {
    auto cfg = s.cartesian;
    cfg.period_s = rc.control_period_s;
    cfg.surface_normal = (wc.wTs.inverse().linear() * ph.wTp.linear()).col(2);
    for (int i = 0; i < 7; ++i) cfg.q_rest[i] = wc.initial_q[i];
    cart_ = std::make_unique<ctrl::CartesianImpedanceController>(kin_, robot_->model(), cfg);
    callback_ = cart_->callback();
  } else {
    auto cfg = s.algorithm1;
    cfg.period_s = rc.control_period_s;
    alg1_ = std::make_unique<ctrl::JointImpedanceController>(kin_, robot_->model(), cfg);
    callback_ = alg1_->callback();
  }
}

void Follower::submitGoal(utime_t utime, const Eigen::Isometry3d& sTf) {
  if (alg1_) alg1_->submitGoal(utime, sTf);
  if (cart_) cart_->submitGoal(utime, sTf);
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

}  // namespace vhmmt::runner
