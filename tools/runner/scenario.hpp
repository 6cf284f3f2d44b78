// A run's scenario: everything a lockstep run needs, read strictly from YAML (scenarios/*.yaml;
// schema and defaults in scenarios/README.md). Every value has one home: here.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "controllers/cartesian_impedance.hpp"
#include "controllers/joint_impedance.hpp"

namespace vhmmt::runner {

/// A scripted goal waypoint for the probe frame u, given in the phantom frame p.
struct Waypoint {
  double t_s = 0.0;
  Eigen::Vector3d xyz_p = Eigen::Vector3d::Zero();  ///< probe-face centre in p (m)
  Eigen::Vector3d rpy = Eigen::Vector3d::Zero();    ///< orientation of u relative to "probe down" (rad)
  double force_n = 0.0;  ///< > 0: from this waypoint on, press along the normal to this force (N)
};

struct Rates {
  double physics_hz = 1000.0;
  double control_hz = 1000.0;
  double goal_hz = 100.0;
  double state_log_hz = 100.0;
  double ultrasound_hz = 10.0;
  double rgbd_hz = 2.0;
  double video_hz = 10.0;
};

/// The teleoperation chain (vhmmt run of a scenario with a `teleop:` section): autonomous sweep,
/// calibration, point-cloud model, then the operator drives the follower over the delayed link.
struct TeleopSpec {
  bool enabled = false;
  std::string mode = "vhmmt";     ///< "vhmmt" (preview shown) or "mmt" (preview covered)
  double delay_s = 0.5;           ///< one-way delay, each direction
  double jitter_s = 0.0;
  double loss = 0.0;
  double duration_s = 20.0;       ///< teleoperation phase (after sweep and set-up)
  // autonomous sweep (follower side)
  std::vector<double> sweep_lines_y_m{-0.012, 0.012};  ///< transverse passes along x at these y (phantom frame)
  double sweep_x_m[2] = {-0.065, 0.065};
  double sweep_duration_s = 5.0;  ///< per pass
  double sweep_force_n = 6.0;
  double sweep_hz = 30.0;
  // expert station
  double goal_hz = 200.0, state_hz = 100.0, live_us_hz = 10.0, rgb_hz = 2.0, console_hz = 10.0;
  int cloud_frames = 5;
  int calibration_views = 16;     ///< robot poses rendered for the ArUco hand-eye calibration
  double sTr_error_mm = 0.0, sTr_error_deg = 0.0, fTu_error_mm = 0.0, fTu_error_deg = 0.0;
  double press_depth_m = 0.004;   ///< the operator's hand aims this far below the surface
  std::vector<Waypoint> operator_waypoints;  ///< probe targets in the phantom frame, teleop time
  int console_png_every = 10;
};

struct Scenario {
  std::string source;  ///< the YAML file
  std::string name = "run";
  double duration_s = 8.0;
  uint64_t seed = 1;
  std::string urdf_path, phantom_path;
  Rates rates;
  // robot
  /// Start configuration; when not given, IK of the first waypoint seeded at the home pose
  /// (0, 0, 0, -pi/2, 0, pi/2, -pi/4), so the run starts at its first waypoint.
  std::array<double, 7> initial_q{0.0, 0.0, 0.0, -1.5708, 0.0, 1.5708, -0.7854};
  bool initial_q_given = false;
  double friction_scale = 1.0;
  bool limit_rate = true;
  double contact_stiffness_n_per_m = 0.0;  ///< 0: the phantom file's value
  // controller: "algorithm1" (the paper's joint impedance, default) or "cartesian_impedance"
  std::string controller = "algorithm1";
  ctrl::JointImpedanceConfig algorithm1;
  ctrl::CartesianImpedanceConfig cartesian;
  // goal
  std::vector<Waypoint> waypoints;
  double force_gain_m_per_ns = 2e-3;  ///< admittance of the force-pressing loop (m/s per N)
  double max_press_depth_m = 0.03;    ///< the force loop moves the goal at most this far below the path
  TeleopSpec teleop;
  // outputs
  bool write_frames = true;
  bool write_video = true;
  bool write_lcm_log = true;
  int camera_width = 320, camera_height = 240;
};

/// @throws vhmmt::ConfigError naming file, key and value.
Scenario loadScenario(const std::string& path);

}  // namespace vhmmt::runner
