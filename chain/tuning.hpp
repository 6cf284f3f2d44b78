// Tuning sweeps over the chain (`vhmmt tune`, scenarios/tuning/README.md): the sweep is expanded
// by study/tune.hpp into cases (lockstep or teleop scenarios), every point's first case is
// validated here as a chain scenario, and the study runner runs the cases as `vhmmt run`
// subprocesses (jobs, resume, atomic results) before the per-point table is written.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "study/runner.hpp"
#include "study/tune.hpp"

namespace vhmmt::chain {

/// Writes DIR/cases/ID.yaml of the first case of every condition (a study's) or point (a
/// sweep's) and loads it as a scenario; the file stays (it is the case file).
/// @throws vhmmt::ConfigError naming the study or sweep file, the condition or point, the case
/// file and the key.
void validateCases(const study::Study& st, const std::string& out_dir);
/// validateCases of a sweep's cases.
void validateTune(const study::Tune& t, const std::string& out_dir);

struct TuneRun {
  study::RunStats stats;  ///< cases run, resumed, failed; wall times; interrupted
  nlohmann::json table;   ///< table.json (null when interrupted: nothing aggregated)
};

/// Runs the unfinished cases with `o` (o.out_dir is the sweep's output folder; validated with
/// validateCases once the folder is checked and locked, unless `validate` is false) and writes
/// results.csv|json and table.csv|json.
TuneRun runTune(const study::Tune& t, const study::RunOptions& o, bool validate = true);

}  // namespace vhmmt::chain
