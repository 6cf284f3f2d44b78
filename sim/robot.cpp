#include "sim/robot.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace vhmmt::sim {

using ctrl::Vec7;

// ctrl::ModelInterface on MuJoCo. Queries at an arbitrary RobotState use a private mjData so
// the simulation state is never disturbed.
class SimModel : public ctrl::ModelInterface {
 public:
  explicit SimModel(World& w) : w_(w), d_(mj_makeData(w.model())) {}
  ~SimModel() override { mj_deleteData(d_); }

  Eigen::Isometry3d pose(const ctrl::RobotState& s) const override {
    load(s);
    return bodyPose(w_.flangeBodyId());
  }
  ctrl::Jac zeroJacobian(const ctrl::RobotState& s) const override {
    load(s);
    const mjModel* m = w_.model();
    std::vector<double> jp(3 * m->nv), jr(3 * m->nv);
    mj_jacBody(m, d_, jp.data(), jr.data(), w_.flangeBodyId());
    ctrl::Jac J;
    for (int r = 0; r < 3; ++r)
      for (int i = 0; i < 7; ++i) {
        J(r, i) = jp[r * m->nv + w_.dofAdr(i)];
        J(3 + r, i) = jr[r * m->nv + w_.dofAdr(i)];
      }
    // the base frame s may be placed anywhere in the world: express in s
    const Eigen::Matrix3d R_sw = w_.wTs().linear().transpose();
    J.topRows<3>() = R_sw * J.topRows<3>();
    J.bottomRows<3>() = R_sw * J.bottomRows<3>();
    return J;
  }
  ctrl::Mat7 mass(const ctrl::RobotState& s) const override {
    load(s);
    const mjModel* m = w_.model();
    std::vector<double> M(m->nv * m->nv);
    mj_fullM(m, M.data(), d_->qM);
    ctrl::Mat7 out;
    for (int i = 0; i < 7; ++i)
      for (int j = 0; j < 7; ++j) out(i, j) = M[w_.dofAdr(i) * m->nv + w_.dofAdr(j)];
    return out;
  }
  Vec7 coriolis(const ctrl::RobotState& s) const override {
    // qfrc_bias = C(q,dq) dq + g(q): subtract gravity (bias at zero velocity)
    return bias(s, true) - bias(s, false);
  }
  Vec7 gravity(const ctrl::RobotState& s) const override { return bias(s, false); }

 private:
  void load(const ctrl::RobotState& s, bool with_velocity = true) const {
    const mjModel* m = w_.model();
    mju_copy(d_->qpos, w_.data()->qpos, m->nq);
    mju_copy(d_->mocap_pos, w_.data()->mocap_pos, 3 * m->nmocap);
    mju_copy(d_->mocap_quat, w_.data()->mocap_quat, 4 * m->nmocap);
    mju_zero(d_->qvel, m->nv);
    for (int i = 0; i < 7; ++i) {
      d_->qpos[w_.qposAdr(i)] = s.q[i];
      if (with_velocity) d_->qvel[w_.dofAdr(i)] = s.dq[i];
    }
    mj_kinematics(m, d_);
    mj_comPos(m, d_);
    mj_crb(m, d_);
  }
  Vec7 bias(const ctrl::RobotState& s, bool with_velocity) const {
    load(s, with_velocity);
    const mjModel* m = w_.model();
    mj_comVel(m, d_);
    mj_rne(m, d_, 0, d_->qfrc_bias);
    Vec7 out;
    for (int i = 0; i < 7; ++i) out[i] = d_->qfrc_bias[w_.dofAdr(i)];
    return out;
  }
  Eigen::Isometry3d bodyPose(int id) const {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond(d_->xquat[4 * id], d_->xquat[4 * id + 1], d_->xquat[4 * id + 2], d_->xquat[4 * id + 3])
                     .toRotationMatrix();
    T.translation() = Eigen::Vector3d(d_->xpos[3 * id], d_->xpos[3 * id + 1], d_->xpos[3 * id + 2]);
    return w_.wTs().inverse() * T;
  }

  World& w_;
  mjData* d_;
};

namespace {
// splitmix64 -> uniform -> Box-Muller: deterministic sensor noise
double gauss(uint64_t& s) {
  auto next = [&s]() {
    uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return double((z ^ (z >> 31)) >> 11) * 0x1.0p-53;
  };
  const double u1 = std::max(next(), 1e-300), u2 = next();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}
}  // namespace

Robot::Robot(World& world, const RobotConfig& cfg)
    : world_(world), cfg_(cfg), model_(std::make_unique<SimModel>(world)), rng_state_(cfg.seed) {
  const double r = cfg.control_period_s / world.model()->opt.timestep;
  substeps_ = static_cast<int>(std::lround(r));
  if (substeps_ < 1 || std::abs(r - substeps_) > 1e-9) {
    std::ostringstream os;
    os << "control period " << cfg.control_period_s << " s is not a whole multiple of the physics timestep "
       << world.model()->opt.timestep << " s";
    throw std::runtime_error(os.str());
  }
  sample();
}

Robot::~Robot() = default;

const ctrl::ModelInterface& Robot::model() const { return *model_; }

void Robot::sample() {
  const mjData* d = world_.data();
  state_.time_us = world_.timeUs();
  for (int i = 0; i < 7; ++i) {
    state_.q[i] = d->qpos[world_.qposAdr(i)];
    state_.dq[i] = d->qvel[world_.dofAdr(i)];
    if (cfg_.q_noise_rad > 0) state_.q[i] += cfg_.q_noise_rad * gauss(rng_state_);
    // link-side torque: motor torque minus what friction took (what a joint torque sensor sees)
    state_.tau_J[i] = d->ctrl[i] - world_.frictionTorque()[i];
    if (cfg_.tau_noise_nm > 0) state_.tau_J[i] += cfg_.tau_noise_nm * gauss(rng_state_);
  }
  const Eigen::Isometry3d sTf = world_.wTs().inverse() * world_.flangePose();
  Eigen::Map<Eigen::Matrix4d>(state_.O_T_EE.data()) = sTf.matrix();
  // external wrench at the probe face, base frame (the simulator's contact, as a well-calibrated
  // F/T estimate would give it)
  const ContactState& c = world_.contact();
  const Eigen::Matrix3d R_sw = world_.wTs().linear().transpose();
  state_.O_F_ext_hat_K.head<3>() = R_sw * c.force_w;
  state_.O_F_ext_hat_K.tail<3>() = R_sw * c.torque_w;
}

ctrl::RobotState Robot::readOnce() {
  sample();
  return state_;
}

void Robot::control(const ctrl::ControlCallback& callback) {
  while (controlOnce(callback)) {
  }
}

void Robot::stop(const std::string& why) {
  if (reflex_.empty()) reflex_ = why;
  // brakes: the arm stays where it is (velocities zeroed, no torque beyond holding)
  std::array<double, 7> q{}, dq{};
  world_.q(q.data());
  world_.setJointState(q.data(), dq.data());
  sample();
  throw ctrl::ControlException(reflex_);
}

namespace {

/// Throws the reflex ControlException on a non-finite torque command (N m).
void checkFinite(const Vec7& tau) {
  for (int i = 0; i < 7; ++i) {
    if (!std::isfinite(tau[i])) {
      std::ostringstream os;
      os << "reflex: non-finite torque command on joint " << i + 1 << " (" << tau[i] << ")";
      throw ctrl::ControlException(os.str());
    }
  }
}

/// Limits the torque command (N m) to the rate tau_rate_max from the last command tau_last (none on
/// the first cycle) and to tau_max; true if clipped. Without limit_rate a violation throws the
/// reflex ControlException instead.
bool limitTorque(const RobotConfig& cfg, const Vec7* tau_last, Vec7& tau) {
  bool clipped = false;
  const double dtau_max = cfg.tau_rate_max * cfg.control_period_s;
  for (int i = 0; i < 7; ++i) {
    const double prev = tau_last ? (*tau_last)[i] : tau[i];
    if (std::abs(tau[i] - prev) > dtau_max + 1e-12) {
      if (!cfg.limit_rate) {
        std::ostringstream os;
        os << "reflex: torque rate on joint " << i + 1 << " is " << (tau[i] - prev) / cfg.control_period_s
           << " Nm/s, limit " << cfg.tau_rate_max << " Nm/s";
        throw ctrl::ControlException(os.str());
      }
      tau[i] = prev + std::copysign(dtau_max, tau[i] - prev);
      clipped = true;
    }
    if (std::abs(tau[i]) > cfg.tau_max[i]) {
      if (!cfg.limit_rate) {
        std::ostringstream os;
        os << "reflex: torque on joint " << i + 1 << " is " << tau[i] << " Nm, limit " << cfg.tau_max[i] << " Nm";
        throw ctrl::ControlException(os.str());
      }
      tau[i] = std::copysign(cfg.tau_max[i], tau[i]);
      clipped = true;
    }
  }
  return clipped;
}

/// Throws the reflex ControlException if a joint is outside its limits (less the margin, rad).
void checkJointLimits(const World& world, const RobotConfig& cfg) {
  const mjModel* m = world.model();
  for (int i = 0; i < 7; ++i) {
    const int jid = m->dof_jntid[world.dofAdr(i)];
    const double lo = m->jnt_range[2 * jid] + cfg.joint_limit_margin_rad;
    const double hi = m->jnt_range[2 * jid + 1] - cfg.joint_limit_margin_rad;
    const double q = world.data()->qpos[world.qposAdr(i)];
    if (q < lo - 1e-9 || q > hi + 1e-9) {
      std::ostringstream os;
      os << "reflex: joint " << i + 1 << " at " << q << " rad is outside its limits [" << lo << ", " << hi << "]";
      throw ctrl::ControlException(os.str());
    }
  }
}

}  // namespace

bool Robot::controlOnce(const ctrl::ControlCallback& callback) {
  if (!reflex_.empty()) throw ctrl::ControlException(reflex_);
  sample();
  if (cfg_.force_reflex_n > 0) {
    const double f = state_.O_F_ext_hat_K.head<3>().norm();
    if (f <= cfg_.force_reflex_n) recovery_force_n_ = 0.0;  // relieved: the normal threshold again
    const double relieving = recovery_force_n_ * (1.0 + cfg_.recovery_force_margin);
    const double thr = recovery_force_n_ > 0 ? std::max(cfg_.force_reflex_n, relieving)
                                             : cfg_.force_reflex_n;
    if (!(f <= thr)) {
      std::ostringstream os;
      os << "reflex: cartesian_reflex: contact force " << f << " N above the threshold " << thr
         << " N";
      stop(os.str());
    }
  }
  ctrl::Torques cmd = callback(state_, cfg_.control_period_s);
  Vec7 tau = cmd.tau;
  checkFinite(tau);
  if (limitTorque(cfg_, have_last_ ? &tau_last_ : nullptr, tau)) ++clipped_cycles_;
  // joint position limits (reflex, as the Panda's)
  checkJointLimits(world_, cfg_);
  tau_last_ = tau;
  have_last_ = true;
  state_.tau_J_d = tau;
  if (std::isfinite(cmd.q_d[0])) state_.q_d = cmd.q_d;
  if (std::isfinite(cmd.dq_d[0])) state_.dq_d = cmd.dq_d;
  for (int s = 0; s < substeps_; ++s) world_.step(tau.data());
  return !cmd.motion_finished;
}

}  // namespace vhmmt::sim
