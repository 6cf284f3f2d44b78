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
  /// Called with the folder checked and locked, before the manifest is written (e.g. loading
  /// each condition's first case as a scenario); throws vhmmt::ConfigError to refuse the run.
  std::function<void(const Study& st, const std::string& out_dir)> validate;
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

/// Checks and locks DIR, writes the manifest and case files, then runs this shard's unfinished
/// cases. A result file that cannot be read is moved aside (ID.json.corrupt) and its case runs.
/// @throws vhmmt::ConfigError (exit 2) when DIR is a file, belongs to another study or sweep
/// (study.json: kind and name), or another process runs cases of this shard in it;
/// std::runtime_error when DIR cannot be written.
RunStats runStudy(const Study& st, const RunOptions& o);

/// The manifest (study.json) of a study.
nlohmann::json manifest(const Study& st);
/// DIR/study.json, with "kind" (study | tune) also for folders written before it was recorded.
/// @throws vhmmt::ConfigError when it is missing ("no study.json") or unreadable.
nlohmann::json readManifest(const std::string& dir);
/// A case's result record (an object with status ok|failed), or null when absent or unreadable.
nlohmann::json readResult(const std::string& path);

/// The value at a dotted JSON path ("task.time_total_s"); NaN when absent, null or not a number.
double jsonPathNumber(const nlohmann::json& j, const std::string& path);
/// "" when `path` is a number in one of `summaries` (or there are none); else a warning naming
/// the measure and what its path holds in the first summary (absent, an object, a string ...).
std::string unmeasuredWarning(const std::string& measure, const std::string& path,
                              const std::vector<nlohmann::json>& summaries);

/// Runs argv (argv[0] a path) as a child that dies with this process (PR_SET_PDEATHSIG) and
/// waits for it. @return its exit code, or -1 when it could not start or was killed.
int runChild(const std::vector<std::string>& argv);

/// Writes `content` to `path` through path.tmp.PID + rename.
void writeAtomic(const std::string& path, const std::string& content);

}  // namespace vhmmt::study
