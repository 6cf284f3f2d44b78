// One summary schema for every run (summary.json), written by one function. Follower figures
// and safety counters are always present; the teleoperation figures, the link as measured from
// message time stamps, and the operator's task results are added by teleoperation runs.
#pragma once

#include <nlohmann/json.hpp>

#include <algorithm>
#include <limits>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "controllers/safety.hpp"
#include "expert/compression.hpp"

namespace vhmmt::chain {

/// Follower-side figures (every run).
/// A robot reflex the follower recovered from (chain::Follower): when, why, and the force.
struct RecoveredReflex {
  double t_s = 0.0;            ///< robot time of the reflex (s)
  std::string cause;           ///< the robot's message, e.g. "reflex: cartesian_reflex: ..."
  double force_n = 0.0;        ///< measured |F| on the probe when it stopped (N)
  double force_limit_n = 0.0;  ///< safety.force_limit_n (N)
};

struct FollowerFigures {
  double max_contact_force_n = 0.0;  ///< max |F| on the probe (what the limit and reflex act on)
  double max_normal_force_n = 0.0;   ///< max of F's component along the phantom surface normal
  double mean_press_force_n = 0.0;  ///< mean normal force while a force target is active
  double max_indentation_m = 0.0;
  double tracking_rms_m = 0.0;      ///< probe position vs its goal, every control cycle
  double tracking_max_m = 0.0;
  double tracking_rms_free_m = 0.0;  ///< the same, only while out of contact
  double final_error_m = 0.0;        ///< probe-goal distance at the end
  /// Tangential (surface-plane) components: the force loop puts the goal below the surface on
  /// purpose, so drift and tracking along the surface exclude the normal direction.
  double tracking_rms_tangential_m = 0.0;
  double final_drift_m = 0.0;
  uint64_t torque_clipped_cycles = 0;
  uint64_t control_cycles = 0;
  uint64_t ultrasound_frames = 0, rgbd_frames = 0;
  ctrl::SafetyCounters safety;
  std::map<std::string, uint64_t> goal_rejections;  ///< link goal validator, by reason
  std::string reflex;  ///< non-empty if the robot stopped the motion
  std::vector<RecoveredReflex> recovered_reflexes;  ///< each reflex recovered from, in order
};

/// Age of received messages (receiver clock - message time stamp), seconds. NaN (summary.json:
/// null) while nothing was received: no measurement is not a zero delay.
struct AgeStats {
  double sum = 0.0, max_s = 0.0;
  uint64_t n = 0;
  void add(double age_s) {
    sum += age_s;
    max_s = n ? std::max(max_s, age_s) : age_s;
    ++n;
  }
  double mean() const { return n ? sum / n : std::numeric_limits<double>::quiet_NaN(); }
  double max() const { return n ? max_s : std::numeric_limits<double>::quiet_NaN(); }
};

/// The link as the receivers measured it (from message time stamps; NaN: nothing received).
struct LinkFigures {
  double delay_e2f_mean_s = std::numeric_limits<double>::quiet_NaN(), delay_f2e_mean_s = delay_e2f_mean_s;
  double delay_e2f_max_s = delay_e2f_mean_s, delay_f2e_max_s = delay_e2f_mean_s;
  uint64_t e2f_sent = 0, e2f_delivered = 0, f2e_sent = 0, f2e_delivered = 0;
  uint64_t stale_inputs = 0;  ///< follower messages the expert rejected (stale/corrupt)
};

/// Teleoperation figures (expert side and evaluation).
struct TeleopFigures {
  std::string mode;
  // the means are NaN where nothing was measured (null in the JSON)
  double preview_ncc_mean = std::numeric_limits<double>::quiet_NaN();  ///< preview vs the true image at the commanded pose, blurred (sigma 4 px)
  double preview_ncc_raw_mean = std::numeric_limits<double>::quiet_NaN();  ///< the same without blurring
  double preview_coverage_mean = std::numeric_limits<double>::quiet_NaN();
  uint64_t preview_ncc_samples = 0;
  double calibration_error_mm = 0.0, calibration_error_deg = 0.0;  ///< sTr in use vs truth
  double handeye_error_mm = 0.0, handeye_error_deg = 0.0;          ///< the ArUco estimate alone
  int calibration_markers_used = 0;
  double haptic_force_max_n = 0.0;
  /// follower probe vs the pose commanded one delay earlier (NaN: not measured, null in the JSON)
  double command_tracking_rms_m = std::numeric_limits<double>::quiet_NaN();
  uint64_t goals_sent = 0, console_frames = 0, sweep_frames = 0, cloud_points = 0;
  std::string fsm_state_at_end;
  double teleop_duration_s = 0.0;       ///< simulated time of the teleoperation phase
  double wall_to_teleop_s = 0.0;        ///< wall time until teleoperation started (phases, cache)
  std::map<std::string, bool> phases_cached;  ///< calibration / sweep / patient_model from the cache
  std::map<std::string, double> phase_wall_s;  ///< wall time of each preparation step (s)
  /// The sweep volume's voxel edges, margin and slice (m) and its compression model: a replay
  /// compounds the logged sweep the same way.
  double sweep_volume_spacing_m = 0.0, sweep_volume_spacing_z_m = 0.0, sweep_volume_margin_m = 0.0;
  double sweep_volume_slice_sigma_m = 0.0;
  expert::TissueCompression sweep_compression;
};

struct RunSummary {
  std::string scenario, name;
  uint64_t seed = 0;
  std::string controller;
  double sim_duration_s = 0.0, wall_time_s = 0.0, realtime_factor = 0.0;
  FollowerFigures follower;
  bool teleop = false;
  TeleopFigures tele;
  LinkFigures link;
  nlohmann::json task;  ///< the operator's results (null for a scripted operator)
  std::string lcm_log;  ///< file name in the run folder, "" if none
  uint64_t lcm_log_events = 0;
  bool interrupted = false;  ///< stopped by SIGINT/SIGTERM; the files written are complete
};

nlohmann::json toJson(const RunSummary& s);
/// Writes DIR/summary.json atomically.
void writeSummary(const std::string& out_dir, const RunSummary& s);

}  // namespace vhmmt::chain
