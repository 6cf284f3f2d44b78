// The chain's one spec: everything a run needs, read strictly from a scenario YAML file
// (schema and defaults: scenarios/README.md). Every default is written once, here, as a field
// initialiser; the loader (spec.cpp) reads the defaults from these fields, and a test checks that
// an empty scenario equals default-constructed structs and that the README's table agrees.
#pragma once

#include <Eigen/Geometry>
#include <yaml-cpp/yaml.h>

#include <array>
#include <string>
#include <vector>

#include "comm/time.hpp"
#include "comm/link.hpp"
#include "comm/validate.hpp"
#include "controllers/cartesian_impedance.hpp"
#include "controllers/joint_impedance.hpp"
#include "expert/compression.hpp"
#include "sim/ultrasound_config.hpp"

namespace vhmmt::chain {

/// A scripted goal waypoint for the probe frame u, given in the phantom frame p.
struct Waypoint {
  double t_s = 0.0;
  Eigen::Vector3d xyz_p = Eigen::Vector3d::Zero();  ///< probe-face centre in p (m)
  Eigen::Vector3d rpy = Eigen::Vector3d::Zero();    ///< orientation of u relative to "probe down" (rad)
  double force_n = 0.0;  ///< > 0: from this waypoint on, press along the normal to this force (N)
};

/// Rates of the follower-only (scripted) run. 0 switches a stream off.
struct Rates {
  double physics_hz = 1000.0;
  double control_hz = 1000.0;
  double goal_hz = 100.0;
  double state_log_hz = 100.0;
  double ultrasound_hz = 10.0;
  double rgbd_hz = 2.0;
  double video_hz = 10.0;
};

/// The delayed link, each direction alike. Every freshness window derives from it
/// (freshness()).
struct LinkSpec {
  double delay_e2f_s = 0.5;  ///< one-way delay, expert to follower (GOAL_POSE)
  double delay_f2e_s = 0.5;  ///< one-way delay, follower to expert (ROBOT_STATE, images, the sweep)
  double jitter_s = 0.0;  ///< uniform +- jitter
  double loss = 0.0;      ///< mean loss rate
  double burst = 1.0;     ///< mean loss-burst length (messages); > 1: Gilbert-Elliott bursts
  /// Margin on top of delay + 3 jitter that a message may be late before it counts as stale (s).
  double freshness_margin_s = 0.25;
  /// Faults: outages (silence) starting at outage_rate_hz (Poisson), lasting U(min, max) s; delay
  /// spikes starting at spike_rate_hz, lasting spike_duration_s, adding spike_delay_s.
  double outage_rate_hz = 0.0, outage_min_s = 0.5, outage_max_s = 5.0;
  double spike_rate_hz = 0.0, spike_duration_s = 0.2, spike_delay_s = 0.2;
  bool reorder = false;  ///< jittered messages may overtake each other (else they keep their order)
};

/// The freshness window of the messages that cross the link in direction `d` (E2F or F2E): that
/// direction's delay, and allowed lateness 3 jitter + margin. The one place this window is
/// computed.
comm::FreshnessLimits freshness(const LinkSpec& l, comm::Direction d);
/// The round trip (s): a command's effect is seen this long after it is sent.
inline double roundTrip(const LinkSpec& l) { return l.delay_e2f_s + l.delay_f2e_s; }
/// The delay lines the link spec describes (each direction its delay, the rest alike): lockstep
/// and `vhmmt netem`.
comm::LinkConfig linkConfig(const LinkSpec& l);
/// Every field of the link spec as text (the phase cache keys of what crosses the link).
std::string linkInputs(const LinkSpec& l);

/// The follower's autonomous sweep (before teleoperation; the paper recorded it once).
struct SweepSpec {
  std::vector<double> lines_y_m{-0.012, 0.012};  ///< transverse passes along x at these y (p)
  std::array<double, 2> x_range_m{-0.065, 0.065};
  double pass_duration_s = 5.0;  ///< per pass
  double force_n = 6.0;
  double frame_hz = 30.0;
  double approach_height_m = 0.02;  ///< lift above the surface between passes
  double volume_spacing_m = 0.0003; ///< voxel edge of the expert's sweep volume (lateral: s x, s y)
  double volume_spacing_z_m = 0.0;  ///< voxel edge along s z (the sweep's beam); 0 = volume_spacing_m
  double slice_sigma_m = 0.0005;    ///< compounding slice thickness (expert::SweepVolumeConfig)
  /// The expert's model of the tissue's compression (off: the paper's plain re-slicing).
  expert::TissueCompression compression;
  double volume_margin_m = 0.002;
};

/// The hand-eye calibration phase: ArUco views of the robot at random still poses.
struct CalibrationSpec {
  int views = 16;
  int width = 1280, height = 960;  ///< the colour stream is calibrated at full resolution
  int min_detections = 6;          ///< fewer marker detections in all views: the phase fails
  /// Injected error for studies (added to the estimate the station uses).
  double sTr_error_mm = 0.0, sTr_error_deg = 0.0, fTu_error_mm = 0.0, fTu_error_deg = 0.0;
};

/// The patient model: averaged depth frames -> compounded cloud -> octree fixture.
struct PatientModelSpec {
  int cloud_frames = 5;
  /// Crop box around the phantom as the camera sees it (m), in the scan area's frame: origin the
  /// mean probe-face position of the sweep, z its mean surface normal (against the beam), x s x
  /// turned into that plane (a level phantom: the axes of s).
  Eigen::Vector3d crop_below_m{0.12, 0.10, 0.07};
  Eigen::Vector3d crop_above_m{0.12, 0.10, 0.02};
  /// While the camera captures, the probe waits this far beyond the crop box (horizontally, on the
  /// side away from the camera or, if the arm would still hide the scan area, around it) ...
  double capture_clearance_m = 0.08;
  /// ... and this far above the scan area (m); the arm's pose at the end of the sweep is kept if it
  /// hides nothing of the scan area.
  double capture_height_m = 0.25;
  double voxel_size_m = 0.002;
  int fixture_neighbors = 32;       ///< camera clouds are sparse at this range
  double fixture_search_radius_m = 0.012;
};

/// The expert station's rates and the scripted operator.
struct ExpertSpec {
  double haptic_hz = 1000.0;
  double goal_hz = 200.0;
  double console_hz = 10.0;
  double operator_hz = 30.0;      ///< perception/decision rate of the operator
  int console_width = 1280, console_height = 720;
  int console_png_every = 10;
  double align_time_s = 1.0;      ///< the scripted operator aligns the stylus for this long
  double press_depth_m = 0.004;   ///< scripted operator: the hand aims this far below the surface
};

/// Follower streams during teleoperation.
struct FollowerStreams {
  double state_hz = 100.0;
  double live_us_hz = 10.0;
  double rgb_hz = 2.0;
};

/// The teleoperation chain (a scenario with a `teleop:` section).
struct TeleopSpec {
  bool enabled = false;
  std::string mode = "vhmmt";  ///< "vhmmt" (preview shown) or "mmt" (preview covered)
  double duration_s = 20.0;    ///< teleoperation phase (task timeout with a simulated operator)
  LinkSpec link;
  SweepSpec sweep;
  CalibrationSpec calibration;
  PatientModelSpec patient;
  ExpertSpec expert;
  FollowerStreams streams;
  std::vector<Waypoint> operator_waypoints;  ///< scripted operator: probe targets (p, teleop time)
  std::string operator_type = "scripted";    ///< `operator.type`
  YAML::Node operator_node;                  ///< the `operator:` section, for the operator room
  bool operator_lines = false;               ///< operator_node's positions are lines of `source`
};

struct OutputSpec {
  bool frames = true;
  bool video = true;
  bool lcm_log = true;
  bool state_csv = true;
  int camera_width = 320, camera_height = 240;
  /// Rows per second of operator_trace.tsv (teleop: the operator's step and state); 0: none.
  double operator_trace_hz = 2.0;
  /// Teleop: preview evaluations per second against the simulator's true image at the commanded
  /// pose (summary preview_ncc_*; evaluation only, no operator sees it); 0: none.
  double preview_eval_hz = 2.0;
};

struct Scenario {
  std::string source;  ///< the YAML file
  std::string name = "run";
  double duration_s = 8.0;
  uint64_t seed = 1;
  /// Seeds the phases that set the system up before the operator starts (hand-eye calibration,
  /// the autonomous sweep, the patient model): -1 = `seed`. A study that gives every case one
  /// setup seed shares one calibrated system and one pre-acquired sweep, as the paper did.
  int64_t setup_seed = -1;
  uint64_t setupSeed() const { return setup_seed < 0 ? seed : static_cast<uint64_t>(setup_seed); }
  std::string urdf_path = "models/panda/panda_probe.urdf";
  std::string phantom_path = "models/phantom/branched_vessel.yaml";
  Rates rates;
  /// Start configuration; when not given, IK of the first waypoint seeded at this home pose.
  std::array<double, 7> initial_q{0.0, 0.0, 0.0, -1.5708, 0.0, 1.5708, -0.7854};
  bool initial_q_given = false;
  double friction_scale = 1.0;
  bool limit_rate = true;
  double contact_stiffness_n_per_m = 0.0;  ///< 0: the phantom file's value
  std::string controller = "algorithm1";   ///< or "cartesian_impedance"
  double otg_limit_scale = 0.5;            ///< fraction of the Panda's v/a/j limits in the OTG
  ctrl::JointImpedanceConfig algorithm1;   ///< gains etc.; OTG limits from otg_limit_scale
  ctrl::CartesianImpedanceConfig cartesian;
  ctrl::SafetyConfig safety;               ///< applied to whichever controller runs
  std::vector<Waypoint> waypoints;
  double force_gain_m_per_ns = 2e-3;  ///< admittance of the force-pressing loop (m/s per N)
  /// The force loop moves the goal at most this far below the path (m); -1: no cap of its own.
  /// Either way never deeper than the motion guard allows (chain::ForceLoop).
  double max_press_depth_m = -1.0;
  TeleopSpec teleop;
  OutputSpec output;
  /// The B-mode model of every ultrasound image of the run (sweep, live, lockstep frames, the
  /// evaluation truth): the `ultrasound:` keys over sim::UltrasoundConfig's defaults.
  sim::UltrasoundConfig ultrasound;

  /// The controller configurations as the follower builds them: safety, seed, period, OTG
  /// scale and friction-model error applied.
  ctrl::JointImpedanceConfig algorithm1Config() const;
  ctrl::CartesianImpedanceConfig cartesianConfig() const;
};

/// Reads a scenario. Paths are relative to the file's folder, else to the working directory.
/// @throws vhmmt::ConfigError naming file, key and value.
Scenario loadScenario(const std::string& path);
/// The same from text (for tests); `name` stands in for the file name in errors.
Scenario parseScenario(const std::string& text, const std::string& name);
/// The same for an already parsed tree (e.g. one a fuzzer edited).
Scenario parseScenario(const YAML::Node& root, const std::string& name);

}  // namespace vhmmt::chain
