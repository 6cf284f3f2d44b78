// vhmmt tune SWEEP --out DIR: tuning sweeps over lockstep and teleop scenarios (variants x grid x
// seeds), each case a `vhmmt run` subprocess through the study runner (jobs, resume, atomic
// results), then the per-point table (mean +- CI) and the plots (heat maps, Pareto front).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>

#include "chain/tuning.hpp"
#include "tools/command.hpp"

namespace {
namespace fs = std::filesystem;
using namespace vhmmt::study;

struct TuneOptions {
  std::string sweep = "scenarios/tuning/drift.yaml";
  std::string out = "out/tune";
  std::string runner;
  int jobs = 2;
  bool quiet = false, no_plot = false, list = false, retry_failed = false, no_validate = false;
};

std::string meanText(const nlohmann::json& m) {
  if (!m["mean"].is_number()) return "-";
  char buf[64];
  if (m["ci_hi"].is_number())
    std::snprintf(buf, sizeof(buf), "%.4g +- %.2g", m["mean"].get<double>(), m["ci_hi"].get<double>() - m["mean"].get<double>());
  else std::snprintf(buf, sizeof(buf), "%.4g", m["mean"].get<double>());
  return buf;
}

void printTable(const nlohmann::json& table) {
  std::cerr << "point  n";
  for (const auto& m : table["metrics"]) std::cerr << "  " << m["name"].get<std::string>();
  std::cerr << "  (mean +- " << 100 * table["confidence"].get<double>() << " % CI half-width; * Pareto)\n";
  for (const auto& p : table["points"]) {
    std::cerr << (p.value("pareto", false) ? "* " : "  ") << p["point"].get<std::string>() << "  " << p["ok"].get<int>() + p["reflex"].get<int>();
    for (const auto& m : table["metrics"]) std::cerr << "  " << meanText(p["metrics"][m["name"].get<std::string>()]);
    std::cerr << "\n";
  }
}

void writeTiming(const std::string& out, const RunStats& r, int jobs, double total_s) {
  const nlohmann::json j{{"wall_s", total_s}, {"jobs", jobs}, {"cases", r.total}, {"cases_run", r.ran},
                         {"cases_resumed", r.skipped}, {"cases_failed", r.failed},
                         {"cases_wall_sum_s", r.cases_wall_s}, {"busy_wall_s", r.busy_wall_s}};
  writeAtomic(out + "/timing.json", j.dump(1) + "\n");
}

int runTuneCommand(const TuneOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  const Tune t = expandTune(loadTune(o.sweep));
  if (o.list) {
    for (size_t i = 0; i < t.study.cases.size(); ++i)
      std::cout << i << " " << t.study.cases[i].id << " " << t.study.cases[i].label << "\n";
    return 0;
  }
  RunOptions ro;
  ro.out_dir = o.out, ro.jobs = o.jobs, ro.vhmmt_exe = o.runner, ro.retry_failed = o.retry_failed, ro.quiet = o.quiet;
  ro.run_in_process = vhmmt::tools::runCaseInProcess;  // used when no --runner is given
  if (!o.quiet)
    std::cerr << "vhmmt tune: " << t.points.size() << " points x " << std::max<size_t>(1, t.spec.seeds.size()) << " seeds = "
              << t.study.cases.size() << " cases from " << o.sweep << " -> " << o.out << ", " << o.jobs << " jobs\n";
  const auto run = vhmmt::chain::runTune(t, ro, !o.no_validate);
  const RunStats& r = run.stats;
  if (r.interrupted) {
    std::cerr << "vhmmt tune: interrupted; " << r.ran << " cases recorded, run the same command again to resume\n";
    return 130;
  }
  const nlohmann::json& table = run.table;
  if (!o.no_plot) {  // a child that dies with this process
    const std::string script = std::string(VHMMT_SOURCE_DIR) + "/tools/plot_tune.py";
    if (runChild({"/usr/bin/python3", script, o.out}) != 0)
      std::cerr << "vhmmt tune: plotting failed (python3-matplotlib?): python3 " << script << " " << o.out << "\n";
  }
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  writeTiming(o.out, r, o.jobs, total);
  int reflex = 0, failed = 0;
  for (const auto& p : table["points"]) reflex += p["reflex"].get<int>(), failed += p["failed"].get<int>();
  if (!o.quiet) {
    printTable(table);
    std::cerr << "vhmmt tune: " << r.ran << " run, " << r.skipped << " resumed, " << failed << " failed, " << reflex
              << " stopped by a reflex; wall " << total << " s; table: " << o.out << "/table.csv\n";
  }
  return failed > 0 ? 1 : reflex > 0 ? 3 : 0;
}

std::function<int()> setupTune(CLI::App& app) {
  auto o = std::make_shared<TuneOptions>();
  app.add_option("sweep", o->sweep, "sweep YAML: base scenario, variants, grid, seeds, metrics (scenarios/tuning/README.md)")
      ->capture_default_str();  // a missing file is a ConfigError (exit 2), not a CLI11 error
  app.add_option("--out,-o", o->out, "output folder (running again resumes: finished cases are not run again)")
      ->capture_default_str();
  app.add_option("--jobs,-j", o->jobs, "cases run at once, each a `vhmmt run` process (results do not depend on it)")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app.add_option("--runner", o->runner, "program run as `RUNNER run CASE.yaml --out DIR --quiet` (default: this vhmmt)");
  app.add_flag("--retry-failed", o->retry_failed, "run cases recorded as failed again");
  app.add_flag("--list", o->list, "print the cases (index, id, label) and exit");
  app.add_flag("--no-validate", o->no_validate, "do not load each point's first case as a scenario before running");
  app.add_flag("--quiet,-q", o->quiet, "no progress output");
  app.add_flag("--no-plot", o->no_plot, "skip the PNG plots (python3-matplotlib)");
  app.footer(
      "Writes DIR/cases/ID.yaml (each case a complete scenario), DIR/runs/ID/ (its `vhmmt run` output), "
      "DIR/results/ID.json (atomic, per case), DIR/results.csv|json (one row per case), DIR/table.csv|json "
      "(one row per point: mean, CI low/high, SD and n per metric, Pareto flag), DIR/heatmap_METRIC.png, "
      "DIR/pareto.png, DIR/tracking.png and DIR/timing.json. Exit codes: 0 every case ok, 1 some case failed, "
      "2 bad input, 3 some case stopped by a reflex, 130 interrupted (run again to resume).");
  return [o]() { return runTuneCommand(*o); };
}

}  // namespace

VHMMT_COMMAND(tune, "run a tuning sweep (variants x grid x seeds; lockstep or teleop; resumable) with plots", setupTune);
