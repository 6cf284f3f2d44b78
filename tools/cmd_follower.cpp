// vhmmt follower: the follower side as a real-time process. The paper's structure: a
// communication thread receives and validates goal poses and pushes accepted ones to a lock-free
// queue (moodycamel); the control thread runs the scenario's robot and controller at the control
// rate on the wall clock, takes the newest goal from the queue, and queues robot states that the
// communication thread publishes on ROBOT_STATE.
#include <concurrentqueue/concurrentqueue.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include "comm/channels.hpp"
#include "comm/out_folder.hpp"
#include "comm/transport.hpp"
#include "comm/validate.hpp"
#include "tools/command.hpp"
#include "tools/stop_signal.hpp"
#include "chain/follower.hpp"
#include "chain/realtime.hpp"
#include "chain/spec.hpp"
#include "vhmmt_msgs/robot_state_t.hpp"
#include "vhmmt_msgs/sm_event_t.hpp"

namespace {

std::atomic<bool>& g_stop = vhmmt::tools::stopRequested();

struct Options {
  std::string scenario, out = "out/follower";
  std::string url = "udpm://239.255.76.68:7668?ttl=0";
  std::string goal_limits;
  double duration_s = 0.0, state_hz = 500.0;
  double expected_delay_ms = 0.0, max_age_ms = 200.0;
  std::string ready_file;
  std::string cache = ".vhmmt-cache";
};

struct Goal {
  Eigen::Isometry3d sTf;
  int64_t seq;
};

void fillState(vhmmt_msgs::robot_state_t& m, const vhmmt::ctrl::RobotState& st, const vhmmt::sim::World& w,
               const Eigen::Isometry3d& sTw) {
  for (int i = 0; i < 7; ++i) {
    m.q[i] = st.q[i];
    m.dq[i] = st.dq[i];
    m.tau_J[i] = st.tau_J[i];
  }
  const Eigen::Isometry3d T = st.sTf();
  const Eigen::Quaterniond q(T.linear());
  for (int i = 0; i < 3; ++i) m.position[i] = T.translation()[i];
  m.orientation[0] = q.w();
  m.orientation[1] = q.x();
  m.orientation[2] = q.y();
  m.orientation[3] = q.z();
  for (int i = 0; i < 6; ++i) m.wrench_ext[i] = st.O_F_ext_hat_K[i];
  const Eigen::Vector3d f = sTw.linear() * w.contact().force_w;
  for (int i = 0; i < 3; ++i) m.contact_force[i] = f[i];
}

/// The follower station in real time (a scenario with a teleop: section).
int runStation(const vhmmt::chain::Scenario& s, const Options& o) {
  vhmmt::chain::RealtimeOptions ro;
  ro.url = o.url;
  ro.control.stop = &g_stop;
  ro.cache = vhmmt::chain::PhaseCache(o.cache);
  ro.duration_s = o.duration_s;
  ro.ready_file = o.ready_file;
  const auto r = vhmmt::chain::runFollowerRealtime(s, o.out, ro);
  std::cout << "follower: " << r.follower.control_cycles << " control cycles, max contact force "
            << r.follower.max_contact_force_n << " N, goal age " << r.link.delay_e2f_mean_s << " s"
            << (r.follower.reflex.empty() ? "" : "; stopped: " + r.follower.reflex) << std::endl;
  return r.follower.reflex.empty() ? 0 : 3;
}

/// What the communication thread and the control thread share.
struct Shared {
  moodycamel::ConcurrentQueue<Goal> goals{64};
  moodycamel::ConcurrentQueue<vhmmt_msgs::robot_state_t> states{1024};
  std::atomic<int64_t> last_goal_seq{-1}, rejected{0};
  std::atomic<bool> control_done{false};
  std::string reflex;  // set by the control thread before control_done
};

/// The goal checks (the --goal-limits file, the delay and age options), referenced at the
/// robot's current flange pose.
vhmmt::comm::GoalValidator makeValidator(const Options& o, vhmmt::chain::Follower& f) {
  using namespace vhmmt;
  comm::GoalLimits limits;
  // the surface's allowed goal depth is the controller's unless the file sets one: the
  // controller's guard follows its stiffness and the force limit (chain::guardSurface), and a
  // shallower link check would reject the goals of a compliant press the controller accepts
  bool own_depth = false;
  if (!o.goal_limits.empty()) {
    auto c = Config::load(o.goal_limits);
    limits = comm::GoalLimits::fromConfig(c);
    own_depth = c.has("max_penetration_m");
    c.finish();
  }
  if (!own_depth) limits.max_penetration_m = f.safetyConfig().max_penetration_m;
  limits.fresh.expected_delay_us = fromSeconds(o.expected_delay_ms * 1e-3);
  limits.fresh.max_age_us = fromSeconds(o.max_age_ms * 1e-3);
  comm::GoalValidator validator(limits);
  const Eigen::Isometry3d T0 = f.robot().lastState().sTf();
  const Eigen::Quaterniond q0(T0.linear());
  validator.setReference(T0.translation(), {q0.w(), q0.x(), q0.y(), q0.z()}, wallNowUs());
  return validator;
}

/// A received goal pose as sTf.
Eigen::Isometry3d goalPose(const vhmmt_msgs::goal_pose_t& g) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(g.position[0], g.position[1], g.position[2]);
  T.linear() = Eigen::Quaterniond(g.orientation[0], g.orientation[1], g.orientation[2], g.orientation[3])
                   .normalized()
                   .toRotationMatrix();
  return T;
}

/// The communication thread: receive and validate goals, publish the queued states, and the
/// reflex (FOLLOWER_EVENT) once the control thread has stopped.
void commLoop(const Options& o, vhmmt::comm::GoalValidator& validator, Shared& sh) {
  using namespace vhmmt;
  comm::Transport t(o.url);
  t.subscribe<vhmmt_msgs::goal_pose_t>(
      comm::ch::kGoalPose,
      [&](const std::string&, const vhmmt_msgs::goal_pose_t& g, utime_t recv) {
        if (validator.check(g, recv) != comm::Reject::None) {
          sh.rejected.store(static_cast<int64_t>(validator.counter().rejectedTotal()));
          return;
        }
        if (g.clutch) return;  // indexing: the follower holds
        sh.goals.enqueue(Goal{goalPose(g), g.seq});
      },
      [&](const std::string&, size_t n) {
        validator.countCorrupt(n, wallNowUs());
        sh.rejected.store(static_cast<int64_t>(validator.counter().rejectedTotal()));
      },
      10000);
  if (!o.ready_file.empty()) std::ofstream(o.ready_file) << "ready\n";
  vhmmt_msgs::robot_state_t m;
  while (!sh.control_done) {  // the control thread watches the signals
    t.handleTimeoutUs(500);
    while (sh.states.try_dequeue(m)) t.publish(comm::ch::kRobotState, m);
  }
  while (sh.states.try_dequeue(m)) t.publish(comm::ch::kRobotState, m);
  if (sh.reflex.empty()) return;
  vhmmt_msgs::sm_event_t ev{};
  ev.utime = wallNowUs();
  ev.source = "follower";
  ev.from_state = "running";
  ev.to_state = "fault";
  ev.reason = sh.reflex;
  t.publish(comm::ch::kFollowerEvent, ev);
}

struct ControlStats {
  int64_t cycles = 0, overruns = 0, goals_applied = 0;
};

/// The control thread (the caller's): the control rate on the wall clock, the newest goal from
/// the queue, a state queued every state_hz.
ControlStats controlLoop(const Options& o, const vhmmt::chain::Scenario& s, vhmmt::chain::Follower& f, Shared& sh) {
  using clk = std::chrono::steady_clock;
  const Eigen::Isometry3d sTw = f.world().wTs().inverse();
  const auto period = std::chrono::nanoseconds(static_cast<int64_t>(1e9 / s.rates.control_hz));
  const int64_t state_every = std::max<int64_t>(1, std::llround(s.rates.control_hz / o.state_hz));
  const auto t0 = clk::now();
  auto next = t0;
  ControlStats st;
  int64_t seq = 0;
  Goal g;
  while (!g_stop) {
    if (o.duration_s > 0 && clk::now() - t0 >= std::chrono::duration<double>(o.duration_s)) break;
    bool have = false;
    while (sh.goals.try_dequeue(g)) have = true;  // newest goal wins
    if (have) {
      f.submitGoal(f.now(), g.sTf);
      sh.last_goal_seq.store(g.seq);
      ++st.goals_applied;
    }
    if (!f.step()) {
      sh.reflex = f.reflex();
      break;
    }
    ++st.cycles;
    if (st.cycles % state_every == 0) {
      vhmmt_msgs::robot_state_t m{};
      m.utime = vhmmt::wallNowUs();
      m.seq = seq++;
      fillState(m, f.robot().lastState(), f.world(), sTw);
      m.controller_state = 4;
      m.goal_seq = sh.last_goal_seq.load();
      m.goals_rejected = sh.rejected.load();
      sh.states.enqueue(m);
    }
    next += period;
    const auto now = clk::now();
    if (now > next) {
      ++st.overruns;
      if (now - next > 10 * period) next = now;  // far behind: do not try to catch up
    } else {
      std::this_thread::sleep_until(next);
    }
  }
  return st;
}

int run(const Options& o) {
  using namespace vhmmt;
  comm::checkOutFolder(o.out);
  const auto s = chain::loadScenario(o.scenario);
  if (s.teleop.enabled) return runStation(s, o);
  std::filesystem::create_directories(o.out);
  chain::Follower f(s, chain::Models::load(s), chain::RigOptions{(std::filesystem::path(o.out) / "scene.xml").string(), std::nullopt, {}});
  comm::GoalValidator validator = makeValidator(o, f);
  Shared sh;
  std::thread comm_thread([&] { commLoop(o, validator, sh); });
  const ControlStats st = controlLoop(o, s, f, sh);
  sh.control_done = true;
  comm_thread.join();
  std::cout << "follower: " << st.cycles << " control cycles, " << st.overruns << " overruns, " << st.goals_applied
            << " goals applied; " << validator.counter().summary();
  if (!sh.reflex.empty()) std::cout << "; stopped: " << sh.reflex;
  std::cout << std::endl;
  return sh.reflex.empty() ? 0 : 3;
}

std::function<int()> setup(CLI::App& app) {
  auto o = std::make_shared<Options>();
  app.description(
      "Real-time follower process. A teleop scenario runs the FollowerStation (the same code as in "
      "lockstep: validated goals, ROBOT_STATE, US_FRAME, RGB_FRAME at the scenario's rates; the delay and "
      "freshness come from the scenario's link). Otherwise: the scenario's simulated robot and controller at the control rate "
      "on the wall clock, goals from GOAL_POSE (validated: age, seq, finite, unit quaternion, workspace, "
      "jump), states on ROBOT_STATE. Prints a summary on exit (SIGINT/SIGTERM or --duration-s).");
  app.add_option("--scenario", o->scenario, "scenario YAML")->required()->check(CLI::ExistingFile);
  app.add_option("--url", o->url, "follower-side LCM URL (udpm: keep ttl=0)")->capture_default_str();
  app.add_option("--out", o->out, "output folder (scene files)")->capture_default_str();
  app.add_option("--duration-s", o->duration_s, "stop after this long (0: until a signal)");
  app.add_option("--state-hz", o->state_hz, "ROBOT_STATE rate")->check(CLI::Range(0.1, 1e4))->capture_default_str();
  app.add_option("--expected-delay-ms", o->expected_delay_ms, "the link's one-way delay (goal age check)")
      ->capture_default_str();
  app.add_option("--max-age-ms", o->max_age_ms, "allowed goal age beyond the expected delay")->capture_default_str();
  app.add_option("--goal-limits", o->goal_limits, "YAML with goal validation limits (docs/link.md)")
      ->check(CLI::ExistingFile);
  app.add_option("--ready-file", o->ready_file, "write this file once subscribed");
  app.add_option("--cache", o->cache, "phase cache folder shared with the expert (teleop scenarios)")->capture_default_str();
  return [o]() -> int {
    vhmmt::tools::installStopHandlers();
    return run(*o);
  };
}

}  // namespace

VHMMT_COMMAND(follower, "real-time follower process (simulated robot) on an LCM URL", setup);
