// Runs a study's cases as `vhmmt run CASE.yaml --out DIR` in child processes (forked without exec,
// or exec'ing another program): `jobs` at a time, one
// shard of N, resuming (a case whose result file exists is not run again), every result written
// atomically. Output folder layout (scenarios/studies/README.md):
//   DIR/study.json           manifest: the study, its cases (id, label, subject, condition, ...)
//   DIR/cases/ID.yaml        each case as a complete scenario
//   DIR/runs/ID/             the case's `vhmmt run` output (renamed from ID.tmp when it exits 0)
//   DIR/results/ID.json      status ok|failed, exit code, error, the case's summary.json
#pragma once

#include <nlohmann/json.hpp>
#include <functional>
#include <string>
#include <vector>

#include "study/spec.hpp"

namespace vhmmt::study {

struct RunOptions {
  std::string out_dir;
  int jobs = 1;
  int shard = 1, shards = 1;  ///< run cases with index % shards == shard - 1
  std::string vhmmt_exe;      ///< the program run as `EXE run CASE --out DIR --quiet` (default: this one)
  /// With vhmmt_exe empty: runs `vhmmt run CASE --out DIR --quiet` in a forked child of this
  /// process, without exec (its shared libraries stay loaded and are not relocated again);
  /// returns the exit code. Empty: the child execs vhmmt_exe (or this program).
  std::function<int(const std::string& case_yaml, const std::string& out_dir)> run_in_process;
  bool retry_failed = false;  ///< run again cases recorded as failed
  bool quiet = false;
  bool keep_runs = true;  ///< keep DIR/runs/ID (frames, state.csv); false: only results/
};

struct RunStats {
  int total = 0;    ///< cases of this shard
  int skipped = 0;  ///< already finished (resume)
  int ran = 0, failed = 0;
  double wall_s = 0.0;       ///< the whole call
  double cases_wall_s = 0.0;  ///< sum of the case processes' wall times
  double busy_wall_s = 0.0;   ///< wall time with at least one case running
  double setup_s = 0.0;       ///< manifest and case files
  double sched_cpu_s = 0.0;   ///< this process's CPU time while scheduling
  bool interrupted = false;   ///< SIGINT/SIGTERM: in-flight cases stopped, not recorded
};

/// Writes the manifest and case files, then runs this shard's unfinished cases.
/// @throws std::runtime_error when DIR cannot be written or is in use by the same shard.
RunStats runStudy(const Study& st, const RunOptions& o);

/// The manifest (study.json) of a study.
nlohmann::json manifest(const Study& st);

/// The value at a dotted JSON path ("task.time_total_s"); NaN when absent, null or not a number.
double jsonPathNumber(const nlohmann::json& j, const std::string& path);

/// Writes `content` to `path` through path.tmp.PID + rename.
void writeAtomic(const std::string& path, const std::string& content);

}  // namespace vhmmt::study
