// Everything a teleoperation run has before the expert takes over: the phases (cached), the
// follower rig at the sweep's end pose, and the expert station's models (calibration with any
// injected error, sweep volume, patient model). The lockstep run and both real-time processes
// start from this, so they share one sweep and one calibration through the cache.
#pragma once

#include <map>
#include <memory>
#include <string>

#include "chain/expert_station.hpp"
#include "chain/follower.hpp"
#include "chain/phases.hpp"
#include "chain/teleop.hpp"

namespace vhmmt::chain {

struct PreparedChain {
  Models models;
  CalibrationResult calib;
  SweepResult sweep;                  ///< frames empty when the volume came from the cache
  bool volume_cached = false;         ///< the compounded sweep volume came from the cache
  PatientModelResult patient;
  std::unique_ptr<Follower> rig;      ///< the teleoperation rig (robot at the sweep's end pose)
  ExpertModels expert;                ///< what the expert station holds
  Eigen::Isometry3d sTr_true = Eigen::Isometry3d::Identity();  ///< truth, for the summary only
  std::map<std::string, double> wall_s;  ///< wall time of each step
};

/// The scenario the setup phases (calibration, sweep, sweep volume, patient model) run with:
/// `s` with its seed replaced by the setup seed, so that cases which differ only in `seed`
/// share their setup through the phase cache when they share `setup_seed`.
Scenario setupScenario(const Scenario& s);

/// `expert_side` = false stops after the rig (the follower process needs no sweep volume or
/// patient model). @throws on model, configuration or phase errors (messages name the phase).
PreparedChain prepareChain(const Scenario& s, const std::string& out_dir, const PhaseCache& cache,
                           bool expert_side = true);

/// What the operator may be built from (OperatorContext): the scripted operator's phantom frame
/// and the phantom's published layout file.
OperatorContext operatorContext(const Scenario& s, const PreparedChain& p);

/// The console recorder the scenario's output section asks for (console/ PNGs and MP4).
expert::RecorderConfig consoleRecorderConfig(const Scenario& s, const std::string& out_dir);

}  // namespace vhmmt::chain
