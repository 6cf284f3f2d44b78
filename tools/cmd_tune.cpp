// vhmmt tune SWEEP --out DIR: controller tuning sweeps and the paper's drift experiment.
#include <cstdlib>
#include <filesystem>
#include <iostream>

#include "tools/command.hpp"
#include "chain/tuning.hpp"

namespace {

struct TuneOptions {
  std::string sweep = "scenarios/tuning/drift.yaml";
  std::string out = "out/tune";
  int jobs = 2;
  bool quiet = false, no_plot = false;
};

std::function<int()> setupTune(CLI::App& app) {
  auto o = std::make_shared<TuneOptions>();
  app.add_option("sweep", o->sweep, "sweep YAML: base scenario, variants, grid (see scenarios/tuning/README.md)")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  app.add_option("--out,-o", o->out, "output folder")->capture_default_str();
  app.add_option("--jobs,-j", o->jobs, "cases run at once (results do not depend on it)")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app.add_flag("--quiet,-q", o->quiet, "no progress output");
  app.add_flag("--no-plot", o->no_plot, "skip the PNG plot (python3-matplotlib)");
  app.footer(
      "Writes DIR/results.csv and DIR/results.json (per case: controller, gains, tracking RMS, "
      "final drift, peak force), DIR/cases/*.yaml (each case as a complete scenario), "
      "DIR/runs/CASE/ (summary.json, state.csv) and DIR/tracking.png.");
  return [o]() {
    const auto cases = vhmmt::chain::expandSweep(o->sweep, o->out);
    if (!o->quiet) std::cerr << "vhmmt tune: " << cases.size() << " cases from " << o->sweep << " -> " << o->out << "\n";
    const auto res = vhmmt::chain::runSweep(cases, o->out, o->jobs, o->quiet);
    int rc = 0;
    for (const auto& r : res)
      if (!r.r.follower.reflex.empty()) {
        std::cerr << "vhmmt tune: case " << r.c.name << " stopped: " << r.r.follower.reflex << "\n";
        rc = 3;
      }
    if (!o->no_plot) {
      const std::string script = std::string(VHMMT_SOURCE_DIR) + "/tools/plot_tune.py";
      const std::string cmd = "/usr/bin/python3 '" + script + "' '" + o->out + "'";
      if (std::system(cmd.c_str()) != 0) std::cerr << "vhmmt tune: plotting failed (python3-matplotlib?): " << cmd << "\n";
    }
    if (!o->quiet) std::cerr << "results: " << o->out << "/results.csv\n";
    return rc;
  };
}

}  // namespace

VHMMT_COMMAND(tune, "run a sweep of scenario variants (controller tuning, the drift experiment)", setupTune);
