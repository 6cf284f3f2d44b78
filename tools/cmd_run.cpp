// vhmmt run SCENARIO --out DIR: one lockstep run of a scenario (scripted follower run, or the
// whole teleoperation chain when the scenario has a `teleop:` section).
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <string>

#include <opencv2/core/utility.hpp>

#include "chain/lockstep.hpp"
#include "chain/spec.hpp"
#include "chain/teleop.hpp"
#include "tools/command.hpp"
#include "tools/operators.hpp"
#include "tools/stop_signal.hpp"
#include "comm/out_folder.hpp"

namespace {

struct RunOptions {
  std::string scenario = "scenarios/demo.yaml";
  std::string out = "out/demo";
  std::string cache = ".vhmmt-cache";
  bool no_cache = false;
  bool quiet = false;
  int threads = 1;
};

/// Helper threads of OpenCV's image processing and of the software renderer (llvmpipe). A lockstep
/// run is one thread by design; with 1 (the default) everything runs on it, so that `vhmmt study
/// --jobs N` is N busy cores and no helper spins (OpenCV's TBB workers cost ~9 % of a case's CPU
/// time in yields). Outputs do not depend on it. LP_NUM_THREADS set by the user is kept.
void limitThreads(int threads) {
  cv::setNumThreads(threads <= 1 ? 0 : threads);  // 0: OpenCV runs its functions sequentially
  const std::string lp = std::to_string(threads <= 1 ? 0 : threads);
  ::setenv("LP_NUM_THREADS", lp.c_str(), 0);  // 0: llvmpipe rasterises on the calling thread
}

/// A run whose goals the follower rejected did not do what it was asked: say so (the exit code
/// stays 0; summary.json: safety.goals_rejected and its reasons, safety.link_goal_rejections).
void warnRejections(const vhmmt::chain::RunSummary& r) {
  const vhmmt::ctrl::SafetyCounters& c = r.follower.safety;
  uint64_t link = 0;
  for (const auto& kv : r.follower.goal_rejections) link += kv.second;
  if (c.goalsRejected() == 0 && link == 0) return;
  std::cerr << "WARNING: the follower rejected " << c.goalsRejected() << " of " << c.goals_received
            << " goals (motion guard " << c.rejected_guard << ", stale " << c.rejected_stale - c.rejected_no_state << ", jump "
            << c.rejected_jump << ", invalid " << c.rejected_invalid << ", IK " << c.rejected_ik << ", IK branch "
            << c.rejected_ik_branch << ")";
  if (r.teleop) std::cerr << " and the link validator " << link;
  std::cerr << ": the robot held its last accepted goal instead of following "
            << (r.teleop ? "the expert" : "the script") << " (summary.json: safety)\n";
}

void report(const vhmmt::chain::RunSummary& r) {
  std::cerr << "done: " << r.sim_duration_s << " s simulated in " << r.wall_time_s << " s (" << r.realtime_factor
            << "x real time), max force " << r.follower.max_contact_force_n << " N";
  if (r.teleop)
    std::cerr << "; preview NCC "
              << (std::isnan(r.tele.preview_ncc_mean) ? std::string("n/a (not evaluated)") : std::to_string(r.tele.preview_ncc_mean))
              << ", haptic force max " << r.tele.haptic_force_max_n
              << " N, calibration error " << r.tele.calibration_error_mm << " mm / " << r.tele.calibration_error_deg
              << " deg";
  else
    std::cerr << ", tracking RMS " << r.follower.tracking_rms_m * 1e3 << " mm";
  std::cerr << (r.interrupted ? " (interrupted)" : "") << "\n";
}

std::function<int()> setupRun(CLI::App& app) {
  auto o = std::make_shared<RunOptions>();
  app.add_option("scenario", o->scenario, "scenario YAML (schema: scenarios/README.md)")->capture_default_str();
  app.add_option("--out,-o", o->out, "output folder (created)")->capture_default_str();
  app.add_option("--cache", o->cache, "folder of cached phase results (calibration, sweep, patient model)")
      ->capture_default_str();
  app.add_flag("--no-cache", o->no_cache, "run every phase again, store nothing");
  app.add_flag("--quiet,-q", o->quiet, "no progress output");
  app.add_option("--threads", o->threads,
                 "threads for image processing and software rendering (1 = all on the simulation's thread; "
                 "outputs do not depend on it)")
      ->capture_default_str()
      ->check(CLI::Range(1, 64));
  app.footer(
      "Writes DIR/summary.json (schema: scenarios/README.md, 'Summary'), DIR/scene.xml and, as the scenario's "
      "output section asks, DIR/state.csv, frames/, video.mp4 and run.lcm; a teleop scenario writes console/ "
      "(PNGs, console.mp4), sweep.nrrd, preview_eval.csv and run.lcm instead of state.csv, frames/ and "
      "video.mp4 (the follower's states are ROBOT_STATE in run.lcm). Same scenario and seed => identical "
      "outputs. SIGINT/SIGTERM stop the run cleanly (summary.json says \"interrupted\": true; exit 130). "
      "Exit codes: 0 done, 2 bad input, 3 the robot stopped (reflex), 130 interrupted.");
  return [o]() {
    vhmmt::tools::installStopHandlers();
    limitThreads(o->threads);
    vhmmt::comm::checkOutFolder(o->out);
    const auto s = vhmmt::chain::loadScenario(o->scenario);
    if (!o->quiet)
      std::cerr << "vhmmt run: " << s.source << " (" << (s.teleop.enabled ? s.teleop.duration_s : s.duration_s)
                << " s " << (s.teleop.enabled ? "of teleoperation after calibration and sweep" : "simulated")
                << ") -> " << o->out << "\n";
    vhmmt::chain::RunControl ctl;
    ctl.stop = &vhmmt::tools::stopRequested();
    if (!o->quiet) ctl.progress = [](double f) { std::cerr << "  " << static_cast<int>(100 * f + 0.5) << " %\n"; };
    vhmmt::chain::RunSummary r;
    if (s.teleop.enabled) {
      vhmmt::chain::TeleopOptions to;
      to.control = ctl;
      to.cache = vhmmt::chain::PhaseCache(o->no_cache ? "" : o->cache);
      to.make_operator = vhmmt::tools::operatorFactory();
      r = vhmmt::chain::runTeleop(s, o->out, to);
    } else {
      r = vhmmt::chain::runLockstep(s, o->out, ctl);
    }
    if (!o->quiet) report(r);
    warnRejections(r);  // also with --quiet: not progress
    if (r.interrupted) return 130;
    if (!r.follower.reflex.empty()) {
      std::cerr << "vhmmt run: the robot stopped: " << r.follower.reflex << "\n";
      return 3;
    }
    return 0;
  };
}

}  // namespace

VHMMT_COMMAND(run, "run one scenario in lockstep (deterministic, simulated clock)", setupRun);
