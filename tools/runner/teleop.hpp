// The whole VH-MMT chain in lockstep (issue "The expert side", the paper's Fig. 2):
//   follower: autonomous sweep (US frames + poses) -> RGB-D point cloud
//   expert:   sweep volume, point-cloud virtual fixture, Touch X + hand (the operator),
//             teleop FSM (alignment, T_off), goal poses
//   link:     LCM memq:// pair with the configured delay/jitter/loss on the simulated clock
//   follower: goal validation -> Algorithm 1 -> robot; state, live US, RGB back over the link
//   expert:   console (preview | delayed live US | delayed RGB | 3D view) as PNG + MP4
#pragma once

#include <string>

#include "tools/runner/lockstep.hpp"

namespace vhmmt::runner {

struct TeleopSummary {
  RunSummary run;  ///< follower-side figures (forces, realtime factor, ...)
  double preview_ncc_mean = 0.0;      ///< preview vs the simulator's true image at the commanded pose, both blurred to anatomy scale (sigma 4 px)
  double preview_ncc_raw_mean = 0.0;  ///< the same without blurring (speckle does not survive compounding)
  double preview_coverage_mean = 0.0;
  double calibration_error_mm = 0.0, calibration_error_deg = 0.0;  ///< sTr in use vs truth (estimate + injected)
  double handeye_error_mm = 0.0, handeye_error_deg = 0.0;  ///< the ArUco hand-eye estimate alone vs truth
  int calibration_markers_used = 0;
  double haptic_force_max_n = 0.0;
  double command_tracking_rms_m = 0.0;  ///< follower probe vs the commanded pose one delay earlier
  uint64_t goals_sent = 0, goals_rejected = 0, console_frames = 0, sweep_frames = 0;
  double measured_delay_e2f_s = 0.0, measured_delay_f2e_s = 0.0;
};

/// Runs a scenario with a `teleop:` section into out_dir (summary.json, console/, frames/,
/// sweep.nrrd, cloud.ply). @throws on configuration or model errors.
TeleopSummary runTeleop(const Scenario& s, const std::string& out_dir, const Progress& progress = {});

}  // namespace vhmmt::runner
