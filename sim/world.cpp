#include "sim/world.hpp"

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <unistd.h>

#include "controllers/kinematics.hpp"
#include "sim/mjcf_builder.hpp"

namespace vhmmt::sim {
namespace fs = std::filesystem;

std::array<double, 7> JointFrictionModel::torque(const double* dq) const {
  std::array<double, 7> t{};
  for (int i = 0; i < 7; ++i) {
    t[i] = scale * (p1[i] / (1.0 + std::exp(-p2[i] * (dq[i] + p3[i]))) -
                    p1[i] / (1.0 + std::exp(-p2[i] * p3[i])));
  }
  return t;
}

static Eigen::Isometry3d isoFrom(const double* pos, const double* quat_wxyz) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(quat_wxyz[0], quat_wxyz[1], quat_wxyz[2], quat_wxyz[3]).toRotationMatrix();
  T.translation() = Eigen::Vector3d(pos[0], pos[1], pos[2]);
  return T;
}

World::World(const WorldConfig& cfg) : cfg_(cfg) {
  if (!fs::exists(cfg.urdf_path)) throw std::runtime_error("robot model not found: '" + cfg.urdf_path + "'");
  if (!cfg.phantom && !fs::exists(cfg.phantom_path))
    throw std::runtime_error("phantom definition not found: '" + cfg.phantom_path + "'");
  if (!(cfg.timestep_s > 0.0 && cfg.timestep_s <= 0.002))
    throw std::runtime_error("world timestep " + std::to_string(cfg.timestep_s) + " s is outside (0, 0.002]");
  phantom_ = cfg.phantom ? *cfg.phantom : PhantomSpec::load(cfg.phantom_path);
  if (cfg.override_contact) phantom_.contact = cfg.contact;

  loadScene(buildSceneMjcf(cfg_, phantom_));
  d_ = mj_makeData(m_);

  for (int i = 0; i < 7; ++i) {
    const std::string jn = "panda_joint" + std::to_string(i + 1);
    const int jid = mj_name2id(m_, mjOBJ_JOINT, jn.c_str());
    if (jid < 0) throw std::runtime_error("scene from '" + cfg.urdf_path + "' has no joint '" + jn + "'");
    qpos_adr_[i] = m_->jnt_qposadr[jid];
    dof_adr_[i] = m_->jnt_dofadr[jid];
  }
  probe_body_ = mj_name2id(m_, mjOBJ_BODY, "probe_link");
  flange_body_ = mj_name2id(m_, mjOBJ_BODY, "panda_link8");
  phantom_body_ = mj_name2id(m_, mjOBJ_BODY, kPhantomBody);
  if (probe_body_ < 0 || flange_body_ < 0 || phantom_body_ < 0)
    throw std::runtime_error("scene from '" + cfg.urdf_path + "' lacks probe_link, panda_link8 or phantom");
  phantom_mocap_ = m_->body_mocapid[phantom_body_];

  // fTu and the probe body frame -> u, from the URDF (the one truth)
  fTu_ = cfg.kinematics ? cfg.kinematics->fTu() : ctrl::Kinematics::fromUrdf(cfg.urdf_path).fTu();
  const int us_body = mj_name2id(m_, mjOBJ_BODY, "us_probe");
  if (us_body < 0) throw std::runtime_error("scene from '" + cfg.urdf_path + "' has no body 'us_probe'");

  double q0[7], dq0[7] = {0};
  for (int i = 0; i < 7; ++i) q0[i] = cfg.initial_q[i];
  setJointState(q0, dq0);
  probeBody_T_u_ = bodyPose("probe_link").inverse() * bodyPose("us_probe");
  computeContact();
}

// writes the scene MJCF and loads it. With mjcf_out_path: files in the scene's folder are named
// relative to it, and the file is written whole (a temporary file renamed). Without: a temporary
// file, removed once MuJoCo has read it.
void World::loadScene(std::string xml) {
  const bool keep = !cfg_.mjcf_out_path.empty();
  if (keep) {  // files beside the scene (calibration markers) by relative path: the folder can move
    const std::string dir = fs::absolute(fs::path(cfg_.mjcf_out_path)).parent_path().string() + "/";
    const std::string from = "file=\"" + dir;
    for (size_t at = xml.find(from); at != std::string::npos; at = xml.find(from, at)) xml.replace(at, from.size(), "file=\"");
  }
  static std::atomic<uint64_t> serial{0};
  const std::string tag = std::to_string(::getpid()) + "_" + std::to_string(serial++);
  const std::string tmp = keep ? cfg_.mjcf_out_path + ".part" + tag
                               : (fs::temp_directory_path() / ("vhmmt_scene_" + tag + ".xml")).string();
  {
    std::ofstream f(tmp);
    if (!(f << xml) || !f.flush()) throw std::runtime_error("cannot write the scene MJCF to '" + tmp + "'");
  }
  mjcf_path_ = keep ? cfg_.mjcf_out_path : tmp;
  if (keep) fs::rename(tmp, mjcf_path_);
  char err[1024] = "";
  m_ = mj_loadXML(mjcf_path_.c_str(), nullptr, err, sizeof(err));
  if (!keep) fs::remove(tmp);
  if (!m_)
    throw std::runtime_error("MuJoCo could not load the scene generated from the robot '" + cfg_.urdf_path +
                             "' and the phantom '" + (cfg_.phantom ? std::string("(given)") : cfg_.phantom_path) +
                             "' (" + mjcf_path_ + "): " + err);
}

World::~World() {
  if (d_) mj_deleteData(d_);
  if (m_) mj_deleteModel(m_);
}

utime_t World::timeUs() const { return static_cast<utime_t>(std::llround(d_->time * 1e6)); }

void World::forward() { mj_forward(m_, d_); }

void World::q(double* out) const {
  for (int i = 0; i < 7; ++i) out[i] = d_->qpos[qpos_adr_[i]];
}
void World::dq(double* out) const {
  for (int i = 0; i < 7; ++i) out[i] = d_->qvel[dof_adr_[i]];
}

void World::setJointState(const double* q, const double* dq) {
  for (int i = 0; i < 7; ++i) {
    d_->qpos[qpos_adr_[i]] = q[i];
    d_->qvel[dof_adr_[i]] = dq[i];
  }
  mj_forward(m_, d_);
  computeContact();
}

Eigen::Isometry3d World::bodyPose(const std::string& name) const {
  const int id = mj_name2id(m_, mjOBJ_BODY, name.c_str());
  if (id < 0) throw std::runtime_error("no body named '" + name + "' in the scene");
  return isoFrom(d_->xpos + 3 * id, d_->xquat + 4 * id);
}

Eigen::Isometry3d World::flangePose() const {
  return isoFrom(d_->xpos + 3 * flange_body_, d_->xquat + 4 * flange_body_);
}

Eigen::Isometry3d World::probePose() const {
  return isoFrom(d_->xpos + 3 * probe_body_, d_->xquat + 4 * probe_body_) * probeBody_T_u_;
}

Eigen::Isometry3d World::phantomPose() const {
  return isoFrom(d_->mocap_pos + 3 * phantom_mocap_, d_->mocap_quat + 4 * phantom_mocap_);
}

void World::setPhantomPose(const Eigen::Isometry3d& wTp) {
  const Eigen::Quaterniond q(wTp.linear());
  for (int i = 0; i < 3; ++i) d_->mocap_pos[3 * phantom_mocap_ + i] = wTp.translation()[i];
  d_->mocap_quat[4 * phantom_mocap_ + 0] = q.w();
  d_->mocap_quat[4 * phantom_mocap_ + 1] = q.x();
  d_->mocap_quat[4 * phantom_mocap_ + 2] = q.y();
  d_->mocap_quat[4 * phantom_mocap_ + 3] = q.z();
  mj_forward(m_, d_);
  computeContact();
}

namespace {

/// The velocity v_c (m/s) of the point c_w (world, m) on body `body` and the body's angular
/// velocity w (rad/s, world frame), from its Jacobian.
void pointVelocity(const mjModel* m, const mjData* d, int body, const Eigen::Vector3d& c_w,
                   Eigen::Vector3d& v_c, Eigen::Vector3d& w) {
  std::vector<double> jp(3 * m->nv), jr(3 * m->nv);
  mj_jac(m, d, jp.data(), jr.data(), c_w.data(), body);
  v_c.setZero();
  w.setZero();
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < m->nv; ++k) {
      v_c[r] += jp[r * m->nv + k] * d->qvel[k];
      w[r] += jr[r * m->nv + k] * d->qvel[k];
    }
}

/// The probe face's contact samples: the springs of the samples below the block's top surface
/// summed into F (N, world frame) and Tc (N m about the face centre c_w); st gets the lateral
/// coupling per sample column. Returns the number of samples touching; max_depth their deepest (m).
int sampleFace(const WorldConfig& cfg, const PhantomSpec& ph, const Eigen::Isometry3d& wTp,
               const Eigen::Isometry3d& wTu, const Eigen::Vector3d& v_c, const Eigen::Vector3d& w,
               ContactState& st, Eigen::Vector3d& F, Eigen::Vector3d& Tc, double& max_depth) {
  const ContactSpec& cs = ph.contact;
  const Eigen::Matrix3d R_pw = wTp.linear().transpose();
  const Eigen::Vector3d c_w = wTu.translation();
  const int nl = std::max(1, cfg.contact_samples_lateral), ne = std::max(1, cfg.contact_samples_elevational);
  const double k_i = cs.stiffness_n_per_m / (nl * ne), c_i = cs.damping_ns_per_m / (nl * ne);
  const double v_eps = 1e-3;  // m/s: friction regularisation
  int touching = 0;
  for (int i = 0; i < nl; ++i) {
    const double x = nl == 1 ? 0.0 : (-0.5 + double(i) / (nl - 1)) * cfg.probe_face_lateral_m;
    for (int j = 0; j < ne; ++j) {
      const double y = ne == 1 ? 0.0 : (-0.5 + double(j) / (ne - 1)) * cfg.probe_face_elevational_m;
      const Eigen::Vector3d s_w = wTu * Eigen::Vector3d(x, y, 0.0);
      const Eigen::Vector3d s_p = wTp.inverse() * s_w;
      const bool over = std::abs(s_p.x()) <= 0.5 * ph.size_m.x() && std::abs(s_p.y()) <= 0.5 * ph.size_m.y();
      const double depth = -s_p.z();
      if (!over || depth <= 0.0 || depth > ph.size_m.z()) continue;
      ++touching;
      st.lateral_coupling[i] += 1.0 / ne;
      max_depth = std::max(max_depth, depth);
      const Eigen::Vector3d v_w = v_c + w.cross(s_w - c_w);
      const Eigen::Vector3d v_p = R_pw * v_w;
      const double fn = std::max(0.0, k_i * depth - c_i * v_p.z());
      Eigen::Vector3d vt(v_p.x(), v_p.y(), 0.0);
      const Eigen::Vector3d ft_p = -cs.friction * fn * vt / std::sqrt(vt.squaredNorm() + v_eps * v_eps);
      const Eigen::Vector3d f_w = wTp.linear() * (Eigen::Vector3d(0, 0, fn) + ft_p);
      F += f_w;
      Tc += (s_w - c_w).cross(f_w);
    }
  }
  return touching;
}

/// Applies the contact wrench (F, N; Tc, N m about c_w; world frame) at body `body`'s centre of mass.
void applyWrench(mjData* d, int body, const Eigen::Vector3d& c_w, const Eigen::Vector3d& F,
                 const Eigen::Vector3d& Tc) {
  mju_zero(d->xfrc_applied + 6 * body, 6);
  const Eigen::Vector3d com(d->xipos + 3 * body);
  const Eigen::Vector3d T_com = Tc + (c_w - com).cross(F);
  for (int r = 0; r < 3; ++r) {
    d->xfrc_applied[6 * body + r] = F[r];
    d->xfrc_applied[6 * body + 3 + r] = T_com[r];
  }
}

}  // namespace

// Compliant probe-gel contact: the probe face is sampled on a grid; every sample below the
// undeformed top surface of the block pushes back with a linear spring-damper along the
// surface normal (stiffness and damping split evenly over the samples, so the whole face in
// contact has the phantom's configured stiffness), with regularised Coulomb friction in the
// surface plane. Forces go into xfrc_applied of the probe body.
void World::computeContact() {
  const Eigen::Isometry3d wTp = phantomPose();
  const Eigen::Isometry3d wTu = probePose();
  const Eigen::Vector3d n_w = wTp.linear().col(2);

  // velocity of the face centre and angular velocity (world frame) from the Jacobian
  const Eigen::Vector3d c_w = wTu.translation();
  Eigen::Vector3d v_c, w;
  pointVelocity(m_, d_, probe_body_, c_w, v_c, w);

  const int nl = std::max(1, cfg_.contact_samples_lateral), ne = std::max(1, cfg_.contact_samples_elevational);
  ContactState st;
  st.lateral_coupling.assign(nl, 0.0);
  st.normal_w = n_w;
  Eigen::Vector3d F = Eigen::Vector3d::Zero(), Tc = Eigen::Vector3d::Zero();
  double max_depth = 0.0;
  const int touching = sampleFace(cfg_, phantom_, wTp, wTu, v_c, w, st, F, Tc, max_depth);
  st.in_contact = touching > 0;
  st.coupled_fraction = double(touching) / (nl * ne);
  st.force_w = F;
  st.torque_w = Tc;
  st.normal_force_n = std::max(0.0, F.dot(n_w));
  st.tangential_force_n = (F - F.dot(n_w) * n_w).norm();
  st.max_indentation_m = max_depth;
  st.indentation_m = std::max(0.0, -(wTp.inverse() * c_w).z());
  contact_ = st;

  // apply at the probe body's centre of mass
  applyWrench(d_, probe_body_, c_w, F, Tc);
}

void World::step(const double* tau) {
  double dqv[7];
  dq(dqv);
  tau_friction_ = cfg_.friction.torque(dqv);
  mju_zero(d_->qfrc_applied, m_->nv);
  for (int i = 0; i < 7; ++i) {
    d_->ctrl[i] = tau ? tau[i] : 0.0;
    d_->qfrc_applied[dof_adr_[i]] = -tau_friction_[i];
  }
  // positions and velocities first, then the contact at the current state, then integrate
  mj_step1(m_, d_);
  computeContact();
  mj_step2(m_, d_);
}

}  // namespace vhmmt::sim
