// The scripted lockstep run (a scenario without `teleop:`): one process, one simulated clock.
// The scheduler steps every task at its rate (physics + torque control every tick; goal poses,
// logging, sensors and video at theirs), so the same scenario and seed give bit-identical
// outputs, faster than real time.
#pragma once

#include <atomic>
#include <functional>
#include <string>

#include "chain/spec.hpp"
#include "chain/summary.hpp"

namespace vhmmt::chain {

/// Progress callback: fraction of simulated time done (0..1).
using Progress = std::function<void(double)>;

/// How a caller watches and stops a run.
struct RunControl {
  Progress progress;
  /// Set (e.g. by a SIGINT handler) to stop the run early: the files written so far are
  /// completed and summary.json says "interrupted": true.
  const std::atomic<bool>* stop = nullptr;
  bool stopRequested() const { return stop && stop->load(); }
};

/// Path DIR/PREFIX_000042.EXT of frame i.
std::string framePath(const std::string& dir, const char* prefix, uint64_t i, const char* ext);

/// Runs `s` and writes into `out_dir`: summary.json, state.csv, scene.xml (the generated MJCF)
/// and, as the scenario asks, frames/, video.mp4 and run.lcm. @throws on configuration or I/O errors.
RunSummary runLockstep(const Scenario& s, const std::string& out_dir, const RunControl& ctl = {});

}  // namespace vhmmt::chain
