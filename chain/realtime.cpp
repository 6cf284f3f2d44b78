#include "chain/realtime.hpp"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "chain/expert_station.hpp"
#include "chain/follower_station.hpp"
#include "chain/operator_trace.hpp"
#include "chain/prepare.hpp"
#include "comm/transport.hpp"

namespace vhmmt::chain {
namespace fs = std::filesystem;
using steady = std::chrono::steady_clock;

namespace {

/// Calls step(now) at `hz` on the wall clock until it returns false, the duration is over or a
/// stop is requested. Returns the number of overruns (periods that started late).
template <class Step>
uint64_t wallLoop(double hz, double duration_s, const RunControl& ctl, Step step) {
  const auto period = std::chrono::nanoseconds(static_cast<int64_t>(1e9 / hz));
  const auto t0 = steady::now();
  auto next = t0;
  uint64_t overruns = 0;
  while (!ctl.stopRequested()) {
    if (duration_s > 0 && steady::now() - t0 >= std::chrono::duration<double>(duration_s)) break;
    if (!step(wallNowUs())) break;
    next += period;
    const auto now = steady::now();
    if (now > next) {
      ++overruns;
      if (now - next > 10 * period) next = now;  // far behind: do not try to catch up
    } else {
      std::this_thread::sleep_until(next);
    }
  }
  return overruns;
}

void ready(const std::string& path) {
  if (!path.empty()) std::ofstream(path) << "ready\n";
}

void fillHeader(RunSummary& sum, const Scenario& s, steady::time_point wall0, double sim_s) {
  sum.scenario = s.source;
  sum.name = s.name;
  sum.seed = s.seed;
  sum.controller = s.controller;
  sum.teleop = true;
  sum.tele.mode = s.teleop.mode;
  sum.sim_duration_s = sim_s;
  sum.wall_time_s = std::chrono::duration<double>(steady::now() - wall0).count();
  sum.realtime_factor = sum.sim_duration_s / std::max(1e-9, sum.wall_time_s);
}

}  // namespace

RunSummary runFollowerRealtime(const Scenario& s, const std::string& out_dir, const RealtimeOptions& o) {
  const auto wall0 = steady::now();
  fs::create_directories(out_dir);
  PreparedChain p = prepareChain(s, out_dir, o.cache, false);
  WallClock clock;
  comm::Transport bus(o.url);
  const FollowerStationConfig fc = followerStationConfig(s, p.expert.cal.sTr);
  FollowerStation station(*p.rig, bus, clock, fc);
  station.holdCurrentPose();
  ready(o.ready_file);
  RunSummary sum;
  const uint64_t overruns = wallLoop(s.rates.control_hz, o.duration_s, o.control, [&](utime_t now) {
    bus.drain();  // goals that arrived: validated and handed to the controller
    return station.step(now);
  });
  sum.interrupted = o.control.stopRequested();
  sum.follower = station.figures();
  sum.link.delay_e2f_mean_s = station.goalAge().mean();
  sum.link.delay_e2f_max_s = station.goalAge().max();
  sum.link.e2f_delivered = station.goalAge().n;
  sum.tele.phases_cached = {{"calibration", p.calib.cached}, {"sweep", p.sweep.cached}};
  sum.tele.phase_wall_s = p.wall_s;
  sum.tele.phase_wall_s["overruns"] = static_cast<double>(overruns);
  fillHeader(sum, s, wall0, toSeconds(p.rig->now()));
  writeSummary(out_dir, sum);
  return sum;
}

RunSummary runExpertRealtime(const Scenario& s, const std::string& out_dir, const RealtimeOptions& o) {
  const auto wall0 = steady::now();
  fs::create_directories(out_dir);
  PreparedChain p = prepareChain(s, out_dir, o.cache, true);
  WallClock clock;
  comm::Transport bus(o.url);
  std::unique_ptr<expert::InputDevice> device;
  if (o.device == "lcm") {
    device = std::make_unique<LcmInputDevice>(bus, clock);
  } else {
    auto sim = std::make_unique<expert::HapticDevice>();
    sim->reset(Eigen::Isometry3d::Identity(), wallNowUs());
    device = std::move(sim);
  }
  const OperatorContext ctx = operatorContext(s, p);
  OperatorPtr op = o.make_operator ? o.make_operator(s, ctx) : makeScriptedOperator(s, ctx);
  const expert::RecorderConfig rc = consoleRecorderConfig(s, out_dir);
  expert::ConsoleRecorder rec(rc);
  ExpertStation station(s.teleop, p.expert, bus, clock, *device, *op, &rec);
  OperatorTrace trace((fs::path(out_dir) / "operator_trace.tsv").string(), s.output.operator_trace_hz, *op);
  station.on_action = [&](utime_t t, const Action& a) { trace.record(t, a); };
  double cov = 0.0;
  uint64_t ncov = 0;
  station.setPreviewHook([&](utime_t, const Eigen::Isometry3d&, const cv::Mat&, const cv::Mat&, double c, bool on) {
    if (on) cov += c, ++ncov;
  });
  ready(o.ready_file);
  const double duration = o.duration_s > 0 ? o.duration_s : s.teleop.duration_s;
  const auto t0 = wallNowUs();
  const uint64_t overruns = wallLoop(s.teleop.expert.haptic_hz, duration, o.control, [&](utime_t now) {
    bus.drain();  // the follower's streams that arrived
    station.tick(now);
    return !station.finished();
  });
  rec.close();
  trace.close();
  RunSummary sum;
  sum.interrupted = o.control.stopRequested();
  const ExpertFigures& ef = station.figures();
  sum.tele.haptic_force_max_n = ef.haptic_force_max_n;
  sum.tele.goals_sent = ef.goals_sent;
  sum.tele.console_frames = ef.console_frames;
  sum.tele.fsm_state_at_end = ef.fsm_state;
  if (ncov) sum.tele.preview_coverage_mean = cov / ncov;  // else NaN: null
  sum.tele.sweep_frames = p.sweep.frame_count;
  sum.tele.cloud_points = p.patient.cloud_s.size();
  sum.tele.phase_wall_s = p.wall_s;
  sum.tele.phase_wall_s["overruns"] = static_cast<double>(overruns);
  sum.link.delay_f2e_mean_s = station.stateAge().mean();
  sum.link.delay_f2e_max_s = station.stateAge().max();
  sum.link.f2e_delivered = station.stateAge().n;
  sum.link.stale_inputs = ef.inputs_rejected;
  sum.task = op->summary();
  fillHeader(sum, s, wall0, toSeconds(wallNowUs() - t0));
  writeSummary(out_dir, sum);
  return sum;
}

}  // namespace vhmmt::chain
