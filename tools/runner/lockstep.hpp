// The lockstep run: one process, one simulated clock. A scheduler steps every task at its rate
// (physics + 1 kHz torque control, goal poses, logging, sensors), so the same scenario and seed
// give bit-identical outputs, faster than real time.
#pragma once

#include <functional>
#include <string>

#include "tools/runner/scenario.hpp"

namespace vhmmt::runner {

struct RunSummary {
  double sim_duration_s = 0.0;
  double wall_time_s = 0.0;
  double realtime_factor = 0.0;
  double max_contact_force_n = 0.0;
  double mean_press_force_n = 0.0;      ///< mean normal force while a force target is active
  double max_indentation_m = 0.0;
  double tracking_rms_m = 0.0;          ///< probe position vs its goal, sampled at the log rate
  double tracking_max_m = 0.0;
  double tracking_rms_free_m = 0.0;     ///< the same, only while out of contact
  double final_error_m = 0.0;           ///< probe-goal distance at the end
  /// Tangential (surface-plane) components: the force loop puts the goal below the surface on
  /// purpose, so drift and tracking along the surface exclude the normal direction.
  double tracking_rms_tangential_m = 0.0;
  double final_drift_m = 0.0;           ///< tangential probe-goal distance at the end
  uint64_t ik_failures = 0;
  uint64_t torque_clipped_cycles = 0;
  uint64_t control_cycles = 0;
  uint64_t ultrasound_frames = 0, rgbd_frames = 0;
  uint64_t lcm_log_events = 0;  ///< messages in DIR/run.lcm
  std::string reflex;  ///< non-empty if the robot stopped the motion
};

/// Progress callback: fraction of simulated time done (0..1).
using Progress = std::function<void(double)>;

/// Runs `s` and writes into `out_dir`: summary.json, state.csv, scene.xml (the generated MJCF)
/// and, as the scenario asks, frames/ and a video. @throws on configuration or I/O errors.
/// Path DIR/PREFIX_000042.EXT of frame i.
std::string framePath(const std::string& dir, const char* prefix, uint64_t i, const char* ext);

RunSummary runLockstep(const Scenario& s, const std::string& out_dir, const Progress& progress = {});

}  // namespace vhmmt::runner
