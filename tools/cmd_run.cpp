// vhmmt run SCENARIO --out DIR: one lockstep run of a scenario.
#include <iostream>

#include "tools/command.hpp"
#include "tools/runner/lockstep.hpp"
#include "tools/runner/scenario.hpp"
#include "tools/runner/teleop.hpp"

namespace {

struct RunOptions {
  std::string scenario = "scenarios/demo.yaml";
  std::string out = "out/demo";
  bool quiet = false;
};

std::function<int()> setupRun(CLI::App& app) {
  auto o = std::make_shared<RunOptions>();
  app.add_option("scenario", o->scenario, "scenario YAML (schema: scenarios/README.md)")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  app.add_option("--out,-o", o->out, "output folder (created)")->capture_default_str();
  app.add_flag("--quiet,-q", o->quiet, "no progress output");
  app.footer(
      "Writes DIR/summary.json (realtime_factor, max_contact_force_n, tracking_rms_m, "
      "sim_duration_s, ...), DIR/state.csv (time, q, dq, tau, probe pose, contact force), "
      "DIR/scene.xml (the generated MuJoCo scene) and, as the scenario asks, DIR/frames/ and a "
      "video. Same scenario and seed => identical state.csv.");
  return [o]() {
    const auto s = vhmmt::runner::loadScenario(o->scenario);
    if (!o->quiet)
      std::cerr << "vhmmt run: " << s.source << " (" << (s.teleop.enabled ? s.teleop.duration_s : s.duration_s)
                << " s " << (s.teleop.enabled ? "of teleoperation after calibration and sweep" : "simulated") << ") -> " << o->out << "\n";
    auto progress = [&](double f) {
      if (!o->quiet) std::cerr << "  " << static_cast<int>(100 * f + 0.5) << " %\n";
    };
    if (s.teleop.enabled) {
      const auto t = vhmmt::runner::runTeleop(s, o->out, progress);
      if (!o->quiet)
        std::cerr << "done: " << t.run.sim_duration_s << " s simulated in " << t.run.wall_time_s << " s; preview NCC "
                  << t.preview_ncc_mean << ", haptic force max " << t.haptic_force_max_n << " N, calibration error "
                  << t.calibration_error_mm << " mm / " << t.calibration_error_deg << " deg\n";
      if (!t.run.reflex.empty()) {
        std::cerr << "vhmmt run: the robot stopped: " << t.run.reflex << "\n";
        return 3;
      }
      return 0;
    }
    const auto r = vhmmt::runner::runLockstep(s, o->out, progress);
    if (!o->quiet) {
      std::cerr << "done: " << r.sim_duration_s << " s simulated in " << r.wall_time_s << " s ("
                << r.realtime_factor << "x real time), max force " << r.max_contact_force_n
                << " N, tracking RMS " << r.tracking_rms_m * 1e3 << " mm\n";
    }
    if (!r.reflex.empty()) {
      std::cerr << "vhmmt run: the robot stopped: " << r.reflex << "\n";
      return 3;
    }
    return 0;
  };
}

}  // namespace

VHMMT_COMMAND(run, "run one scenario in lockstep (deterministic, simulated clock)", setupRun);
