// vhmmt expert: a minimal real-time expert-side process for link tests. It uses only what crosses
// the link: it waits for the first ROBOT_STATE, then streams GOAL_POSE goals tracing a circle
// around that start pose, validates the incoming states (InputValidator) and measures the
// round trip goal -> follower -> state (via robot_state_t.goal_seq).
// The full expert station (haptic device, mapping, virtual fixture, preview) lives in expert/.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <vector>

#include "comm/channels.hpp"
#include "comm/out_folder.hpp"
#include "comm/transport.hpp"
#include "comm/validate.hpp"
#include "chain/output.hpp"
#include "chain/realtime.hpp"
#include "chain/spec.hpp"
#include "comm/config.hpp"
#include "tools/command.hpp"
#include "tools/operators.hpp"
#include "tools/stop_signal.hpp"
#include "vhmmt_msgs/goal_pose_t.hpp"
#include "vhmmt_msgs/robot_state_t.hpp"

namespace {

std::atomic<bool>& g_stop = vhmmt::tools::stopRequested();

struct Options {
  std::string scenario, out = "out/expert", cache = ".vhmmt-cache", device = "sim", ready_file;
  double station_duration_s = 0.0;
  std::string url = "udpm://239.255.76.67:7667?ttl=0";
  double rate_hz = 100.0, duration_s = 5.0, radius_m = 0.01, period_s = 4.0;
  double expected_delay_ms = 0.0, max_age_ms = 200.0, wait_state_s = 30.0;
  std::string json;
};

/// What the link probe heard back and sent: the start pose, the last accepted state, round trips.
struct ProbeState {
  bool have_start = false;
  double p0[3] = {}, q0[4] = {1, 0, 0, 0};  // start pose: the first accepted state's (m)
  vhmmt_msgs::robot_state_t last{};
  std::map<int64_t, vhmmt::utime_t> sent_at;  // goal seq -> send time
  std::vector<int64_t> rtt;                   // goal -> state round trips (us)
  int64_t last_acked = -1, states = 0;
  int64_t seq = 0;  // goals sent
};

/// Validates incoming ROBOT_STATEs into ps: the start pose, the count and the round trips.
void subscribeStates(vhmmt::comm::Transport& t, vhmmt::comm::InputValidator& validator, ProbeState& ps) {
  using namespace vhmmt;
  t.subscribe<vhmmt_msgs::robot_state_t>(
      comm::ch::kRobotState,
      [&](const std::string&, const vhmmt_msgs::robot_state_t& s, utime_t recv) {
        if (validator.check(s, recv) != comm::Reject::None) return;
        ++ps.states;
        ps.last = s;
        if (!ps.have_start) {
          std::copy(s.position, s.position + 3, ps.p0);
          std::copy(s.orientation, s.orientation + 4, ps.q0);
          ps.have_start = true;
        }
        if (s.goal_seq > ps.last_acked) {
          auto it = ps.sent_at.find(s.goal_seq);
          if (it != ps.sent_at.end()) ps.rtt.push_back(recv - it->second);
          ps.last_acked = s.goal_seq;
        }
      },
      [&](const std::string&, size_t) {}, 10000);
}

/// Streams GOAL_POSE at rate_hz for duration_s on a circle of radius_m (m) around the start pose,
/// in its x-y plane, handling incoming states in between.
void streamCircle(const Options& o, vhmmt::comm::Transport& t, ProbeState& ps) {
  using namespace vhmmt;
  const utime_t period = fromSeconds(1.0 / o.rate_hz);
  const utime_t t0 = wallNowUs();
  utime_t next = t0;
  while (!g_stop) {
    const utime_t now = wallNowUs();
    if (now - t0 >= fromSeconds(o.duration_s)) break;
    if (now >= next) {
      const double w = 2.0 * M_PI * toSeconds(now - t0) / o.period_s;
      vhmmt_msgs::goal_pose_t g{};
      g.utime = now;
      g.seq = ps.seq;
      g.position[0] = ps.p0[0] + o.radius_m * (std::cos(w) - 1.0);
      g.position[1] = ps.p0[1] + o.radius_m * std::sin(w);
      g.position[2] = ps.p0[2];
      std::copy(ps.q0, ps.q0 + 4, g.orientation);
      g.mode = 4;
      t.publish(comm::ch::kGoalPose, g);
      ps.sent_at[ps.seq++] = now;
      next += period;
    }
    t.handleTimeoutUs(std::max<utime_t>(0, std::min(next - wallNowUs(), utime_t{1000})));
  }
}

/// Prints the probe's result line (round trip median and p99, ms) and writes --json if asked.
void reportProbe(const Options& o, const vhmmt::comm::InputValidator& validator, ProbeState& ps) {
  std::vector<int64_t>& rtt = ps.rtt;
  std::sort(rtt.begin(), rtt.end());
  const double med = rtt.empty() ? NAN : rtt[rtt.size() / 2] / 1000.0;
  const double p99 = rtt.empty() ? NAN : rtt[std::min(rtt.size() - 1, rtt.size() * 99 / 100)] / 1000.0;
  std::cout << "expert: sent " << ps.seq << " goals, " << ps.states << " states accepted, last goal acknowledged "
            << ps.last_acked << ", round trip ms median " << med << " p99 " << p99 << "; " << validator.summary()
            << std::endl;
  if (!o.json.empty()) {
    std::ostringstream j;
    auto num = [](double v) { return std::isnan(v) ? std::string("null") : std::to_string(v); };
    j << "{\"goals_sent\": " << ps.seq << ", \"states\": " << ps.states << ", \"last_acked\": " << ps.last_acked
      << ", \"rtt_ms\": {\"median\": " << num(med) << ", \"p99\": " << num(p99) << ", \"n\": " << rtt.size()
      << "}, \"state_rejected\": " << validator.robotState().rejectedTotal() << ", \"goals_rejected_at_follower\": "
      << ps.last.goals_rejected << "}\n";
    vhmmt::chain::writeFileAtomic(o.json, j.str());  // a reader never sees half a file
  }
}

/// The link probe: waits for a state, streams goals on a circle, reports the round trips.
int run(const Options& o) {
  using namespace vhmmt;
  comm::Transport t(o.url);
  comm::InputValidator::Limits lim;
  lim.fresh.expected_delay_us = fromSeconds(o.expected_delay_ms * 1e-3);
  lim.fresh.max_age_us = fromSeconds(o.max_age_ms * 1e-3);
  comm::InputValidator validator(lim);
  ProbeState ps;
  subscribeStates(t, validator, ps);

  const utime_t t_wait = wallNowUs();
  while (!g_stop && !ps.have_start && wallNowUs() - t_wait < fromSeconds(o.wait_state_s)) t.handleTimeout(10);
  if (!ps.have_start) {
    std::cerr << "expert: no ROBOT_STATE on " << o.url << " within " << o.wait_state_s << " s\n";
    return 1;
  }
  streamCircle(o, t, ps);
  // let the last states arrive
  const utime_t t_end = wallNowUs();
  while (wallNowUs() - t_end < fromSeconds(2.0 * o.expected_delay_ms * 1e-3 + 0.3)) t.handleTimeout(10);
  reportProbe(o, validator, ps);
  return ps.states > 0 ? 0 : 1;
}

/// The expert station in real time (a scenario with a teleop: section).
int runStation(const Options& o) {
  vhmmt::comm::checkOutFolder(o.out);
  const auto s = vhmmt::chain::loadScenario(o.scenario);
  if (!s.teleop.enabled) throw vhmmt::ConfigError(o.scenario + ": the expert station needs a 'teleop' section");
  vhmmt::chain::RealtimeOptions ro;
  ro.url = o.url;
  ro.control.stop = &vhmmt::tools::stopRequested();
  ro.cache = vhmmt::chain::PhaseCache(o.cache);
  ro.duration_s = o.station_duration_s;
  ro.ready_file = o.ready_file;
  ro.make_operator = vhmmt::tools::operatorFactory();
  ro.device = o.device;
  const auto r = vhmmt::chain::runExpertRealtime(s, o.out, ro);
  std::cout << "expert: " << r.tele.goals_sent << " goals sent, " << r.tele.console_frames << " console frames, "
            << "haptic force max " << r.tele.haptic_force_max_n << " N, state age " << r.link.delay_f2e_mean_s
            << " s, state " << r.tele.fsm_state_at_end << std::endl;
  return r.link.f2e_delivered > 0 ? 0 : 1;
}

std::function<int()> setup(CLI::App& app) {
  auto o = std::make_shared<Options>();
  app.description(
      "Real-time expert process. With --scenario (a teleop scenario): the ExpertStation (device -> FSM -> "
      "mapping -> fixture at the haptic rate, sweep volume and preview, console, the scenario's operator) "
      "on the wall clock; writes OUT/console/ and OUT/summary.json. Without --scenario: a minimal link "
      "probe that streams GOAL_POSE on a circle and measures the goal-to-state round trip.");
  app.add_option("--scenario", o->scenario, "teleop scenario YAML: run the expert station")->check(CLI::ExistingFile);
  app.add_option("--out", o->out, "output folder (station mode)")->capture_default_str();
  app.add_option("--cache", o->cache, "phase cache folder shared with the follower (station mode)")->capture_default_str();
  app.add_option("--device", o->device, "station mode: sim (Touch X + hand) or lcm (HAPTIC_STATE from a device bridge)")
      ->check(CLI::IsMember({"sim", "lcm"}))->capture_default_str();
  app.add_option("--station-duration-s", o->station_duration_s, "station mode: stop after this (0: teleop.duration_s)");
  app.add_option("--ready-file", o->ready_file, "station mode: write this file once running");
  app.add_option("--url", o->url, "expert-side LCM URL (udpm: keep ttl=0)")->capture_default_str();
  app.add_option("--rate-hz", o->rate_hz, "goal rate")->check(CLI::Range(0.1, 1e4))->capture_default_str();
  app.add_option("--duration-s", o->duration_s, "how long to send goals")->capture_default_str();
  app.add_option("--radius-m", o->radius_m, "circle radius")->check(CLI::Range(0.0, 0.2))->capture_default_str();
  app.add_option("--period-s", o->period_s, "circle period")->check(CLI::Range(0.1, 1e4))->capture_default_str();
  app.add_option("--expected-delay-ms", o->expected_delay_ms, "the link's one-way delay (state age check)")
      ->capture_default_str();
  app.add_option("--max-age-ms", o->max_age_ms, "allowed state age beyond the expected delay")->capture_default_str();
  app.add_option("--wait-state-s", o->wait_state_s, "give up if no state arrives within this")->capture_default_str();
  app.add_option("--json", o->json, "write results as JSON here");
  return [o]() -> int {
    vhmmt::tools::installStopHandlers();
    return o->scenario.empty() ? run(*o) : runStation(*o);
  };
}

}  // namespace

VHMMT_COMMAND(expert, "real-time expert station (or, without --scenario, a link probe)", setup);
