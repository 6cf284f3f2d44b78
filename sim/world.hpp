// sim::World: owns the MuJoCo model and data of the scene (Panda + probe from the URDF, table,
// compliant phantom, RGB-D camera), steps them, and reports the probe-phantom contact.
//
// The scene MJCF is generated from the URDF (the one kinematic truth) plus the phantom
// definition by sim/mjcf_builder; the generated file is written next to the run's outputs so
// that `mujoco-testxml` (or `simulate`) can open it.
#pragma once

#include <mujoco/mujoco.h>

#include <Eigen/Geometry>
#include <array>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "comm/time.hpp"
#include "controllers/kinematics.hpp"
#include "sim/phantom.hpp"

namespace vhmmt::sim {

/// Joint friction on the simulated robot (docs/facts.md, Gaz et al. sigmoid model):
/// tau_f = p1/(1+exp(-p2(dq+p3))) - p1/(1+exp(-p2 p3)), opposing motion, scaled by `scale`.
struct JointFrictionModel {
  std::array<double, 7> p1{0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489};
  std::array<double, 7> p2{5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336};
  std::array<double, 7> p3{0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526};
  double scale = 1.0;
  /// Friction torque (Nm) the joints feel at velocity dq (sign: it is what the motor must add).
  std::array<double, 7> torque(const double* dq) const;
};

struct CameraSpec {
  std::string name = "rgbd";
  Eigen::Vector3d pos_w{1.10, -0.35, 0.93};   ///< camera position in the world (m), ~45 deg up
  Eigen::Vector3d target_w{0.40, 0.0, 0.15};  ///< point it looks at (between robot and phantom)
  double fovy_deg = 42.0;                     ///< vertical field of view (RealSense D435 ~42)
};

struct WorldConfig {
  std::string urdf_path;
  std::string phantom_path;
  /// Already-loaded models (loaded once per run and shared): used instead of reading
  /// phantom_path / the URDF's kinematics again when set.
  std::shared_ptr<const PhantomSpec> phantom;
  std::shared_ptr<const ctrl::Kinematics> kinematics;
  double timestep_s = 0.001;
  /// wTs: robot base (follower base frame s) in the world.
  Eigen::Isometry3d wTs = Eigen::Isometry3d::Identity();
  std::array<double, 7> initial_q{0.0, 0.0, 0.0, -1.5708, 0.0, 1.5708, -0.7854};
  double armature = 0.1;        ///< reflected rotor inertia per joint (kg m^2)
  double joint_damping = 0.0;   ///< viscous damping in the joints (Nm s/rad)
  JointFrictionModel friction;  ///< applied by World::step, not part of Model::coriolis
  CameraSpec camera;
  /// Probe face sampled with n_lateral x n_elevational points for the compliant contact.
  int contact_samples_lateral = 9;
  int contact_samples_elevational = 3;
  double probe_face_lateral_m = 0.040;
  double probe_face_elevational_m = 0.010;
  /// Where the generated scene MJCF is written (a temporary file when empty).
  std::string mjcf_out_path;
  /// Extra MJCF: <asset> children, and children per named body ("world" for the worldbody).
  std::string extra_assets_xml;
  std::map<std::string, std::string> extra_body_xml;
  /// Phantom contact model override (default: the phantom file's contact section).
  bool override_contact = false;
  ContactSpec contact;
};

/// Probe-phantom contact, recomputed every step. World frame unless named otherwise.
struct ContactState {
  bool in_contact = false;
  Eigen::Vector3d force_w = Eigen::Vector3d::Zero();   ///< force the phantom applies to the probe
  Eigen::Vector3d torque_w = Eigen::Vector3d::Zero();  ///< about the probe face centre
  double normal_force_n = 0.0;      ///< along the phantom surface normal (>= 0)
  double tangential_force_n = 0.0;  ///< magnitude in the surface plane
  double indentation_m = 0.0;       ///< depth of the probe face centre below the undeformed surface
  double max_indentation_m = 0.0;   ///< deepest sample point
  double coupled_fraction = 0.0;    ///< fraction of the probe face in contact with the gel (0..1)
  /// Per lateral column of the face: fraction of elevational samples in contact (US coupling).
  std::vector<double> lateral_coupling;
  Eigen::Vector3d normal_w = Eigen::Vector3d::UnitZ();  ///< phantom surface normal (out of gel)
};

class World {
 public:
  /// @throws std::runtime_error naming the model file and MuJoCo's message on failure.
  explicit World(const WorldConfig& cfg);
  ~World();
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  /// Applies joint torques `tau` (Nm, clipped by MuJoCo's ctrlrange), joint friction and the
  /// phantom contact, then advances one timestep.
  void step(const double* tau);
  void forward();  ///< mj_forward: positions and derived quantities for the current state

  const mjModel* model() const { return m_; }
  mjData* data() { return d_; }
  const mjData* data() const { return d_; }
  const WorldConfig& config() const { return cfg_; }
  const PhantomSpec& phantom() const { return phantom_; }
  /// The scene MJCF as written (WorldConfig::mjcf_out_path; without one a temporary file, removed
  /// once loaded).
  const std::string& mjcfPath() const { return mjcf_path_; }

  double timeS() const { return d_->time; }
  utime_t timeUs() const;
  /// wTu: ultrasound probe frame in the world. wTf: flange in the world.
  Eigen::Isometry3d probePose() const;
  Eigen::Isometry3d flangePose() const;
  /// wTp: phantom frame in the world (MuJoCo's mocap body, movable: patient motion).
  Eigen::Isometry3d phantomPose() const;
  void setPhantomPose(const Eigen::Isometry3d& wTp);
  const Eigen::Isometry3d& wTs() const { return cfg_.wTs; }
  /// Body pose in the world by MuJoCo body name. @throws if there is no such body.
  Eigen::Isometry3d bodyPose(const std::string& name) const;

  const ContactState& contact() const { return contact_; }
  /// Joint friction torque applied in the last step (Nm).
  const std::array<double, 7>& frictionTorque() const { return tau_friction_; }

  void q(double* out) const;
  void dq(double* out) const;
  void setJointState(const double* q, const double* dq);  ///< then mj_forward
  int qposAdr(int joint) const { return qpos_adr_[joint]; }
  int dofAdr(int joint) const { return dof_adr_[joint]; }
  int probeBodyId() const { return probe_body_; }
  int flangeBodyId() const { return flange_body_; }

 private:
  void computeContact();

  WorldConfig cfg_;
  PhantomSpec phantom_;
  std::string mjcf_path_;
  void loadScene(std::string xml);
  mjModel* m_ = nullptr;
  mjData* d_ = nullptr;
  std::array<int, 7> qpos_adr_{}, dof_adr_{};
  int probe_body_ = -1, flange_body_ = -1, phantom_body_ = -1, phantom_mocap_ = -1;
  Eigen::Isometry3d fTu_, probeBody_T_u_;
  ContactState contact_;
  std::array<double, 7> tau_friction_{};
};

}  // namespace vhmmt::sim
