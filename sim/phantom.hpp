// The compliant branched-vessel phantom: one definition (models/phantom/*.yaml) read by the
// MuJoCo scene, the contact model and the ultrasound simulator.
#pragma once

#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace vhmmt {
class Config;
}

namespace vhmmt::sim {

struct VesselSpec {
  std::string name;
  std::vector<Eigen::Vector3d> centerline;  ///< polyline in the phantom frame p (m)
  double radius_m = 0.004;
  double wall_thickness_m = 0.0006;
  double compliance = 1.0;  ///< 1 flattens under load like a vein, 0 stays round
};

struct TissueSpec {
  double speed_of_sound_mps = 1540.0;
  double attenuation_db_per_cm_mhz = 0.5;
  double background_echo = 1.0;
  double wall_echo = 3.0;
  double lumen_echo = 0.02;
  /// Pressure that halves a compliance-1 vessel's minor axis (Pa); e ~0.1-0.25 in the paper's
  /// sweeps at the sweep force.
  double vessel_compliance_pa = 100000.0;
};

struct ContactSpec {
  double stiffness_n_per_m = 6000.0;  ///< normal stiffness with the whole probe face in contact
  double damping_ns_per_m = 80.0;
  double friction = 0.3;
};

/// World height of the top of the board the phantom rests on (the scene draws it there): no part
/// of a phantom may lie below it.
inline constexpr double kBoardTopZ_m = 0.0;

struct PhantomSpec {
  std::string name;
  std::string source;  ///< file it was read from
  Eigen::Vector3d size_m{0.15, 0.10, 0.06};
  /// wTp: phantom frame (top-surface centre, z up) in the world frame.
  Eigen::Isometry3d wTp = Eigen::Isometry3d::Identity();
  std::vector<VesselSpec> vessels;
  TissueSpec tissue;
  ContactSpec contact;
  double sweep_min_x_m[2] = {-0.06, 0.06};
  double view_switch_x_m = -0.03;

  /// @throws vhmmt::ConfigError naming file, key and value.
  static PhantomSpec load(const std::string& path);
  /// The same from YAML text; `name` stands in for the file in errors (tests, fuzzing).
  static PhantomSpec parse(const std::string& text, const std::string& name);
  /// The same from a parsed root node (calls finish()).
  static PhantomSpec fromConfig(const Config& c);

  /// Distance (m) from point p_p (phantom frame) to the nearest vessel centreline, the index of
  /// that vessel (or -1 if none) and the closest centreline point. Undeformed geometry.
  double distanceToVessel(const Eigen::Vector3d& p_p, int* vessel = nullptr,
                          Eigen::Vector3d* closest = nullptr) const;
  /// True if p_p is inside the block.
  bool inside(const Eigen::Vector3d& p_p) const;
};

/// Pose from {xyz: [..], rpy: [..]} (roll-pitch-yaw about fixed x, y, z).
Eigen::Isometry3d poseFromXyzRpy(const double xyz[3], const double rpy[3]);

}  // namespace vhmmt::sim
