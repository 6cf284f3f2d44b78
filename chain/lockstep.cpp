#include "chain/lockstep.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>

#include <opencv2/imgproc.hpp>

#include "chain/follower.hpp"
#include "chain/scheduler.hpp"
#include "chain/sinks.hpp"

namespace vhmmt::chain {
namespace fs = std::filesystem;

std::string framePath(const std::string& dir, const char* prefix, uint64_t i, const char* ext) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%s_%06llu.%s", prefix, static_cast<unsigned long long>(i), ext);
  return (fs::path(dir) / buf).string();
}

namespace {

/// Tracking statistics, accumulated every control cycle (independent of any logging rate).
struct Tracking {
  double sq = 0, sq_t = 0, sq_free = 0, press_sum = 0;
  uint64_t n = 0, n_free = 0, n_press = 0;
  void add(const Eigen::Vector3d& d, const Eigen::Vector3d& normal, const sim::ContactState& c, double force_target,
           FollowerFigures& f) {
    const double e = d.norm();
    const double et = (d - d.dot(normal) * normal).norm();
    sq += e * e;
    sq_t += et * et;
    ++n;
    if (!c.in_contact) {
      sq_free += e * e;
      ++n_free;
    }
    if (force_target > 0.0 && c.in_contact) {
      press_sum += c.normal_force_n;
      ++n_press;
    }
    f.tracking_max_m = std::max(f.tracking_max_m, e);
    f.final_drift_m = et;
    f.final_error_m = e;
  }
  void finish(FollowerFigures& f) const {
    f.tracking_rms_m = n ? std::sqrt(sq / n) : 0.0;
    f.tracking_rms_tangential_m = n ? std::sqrt(sq_t / n) : 0.0;
    f.tracking_rms_free_m = n_free ? std::sqrt(sq_free / n_free) : 0.0;
    f.mean_press_force_n = n_press ? press_sum / n_press : 0.0;
  }
};

class ScriptedRun {
 public:
  ScriptedRun(const Scenario& s, const std::string& out_dir)
      : s_(s), models_(Models::load(s)),
        f_(s, models_, RigOptions{(fs::path(out_dir) / "scene.xml").string(), std::nullopt, {}}),
        sinks_(s, out_dir, f_.world()),
        force_loop_{s.force_gain_m_per_ns, s.max_press_depth_m},
        goal_w_(f_.world().probePose().translation()) {
    sched_.add("goal", s.rates.goal_hz, [this](utime_t t) { goal(t); });
    sched_.everyTick("control", [this](utime_t t) { control(t); });
  }

  RunSummary run(const RunControl& ctl) {
    const auto wall0 = std::chrono::steady_clock::now();
    const utime_t dt = fromSeconds(1.0 / s_.rates.control_hz);
    const utime_t t_end = fromSeconds(s_.duration_s);
    int last_pct = -1;
    RunSummary sum;
    for (utime_t t = 0; t < t_end && ok_; t += dt) {
      if (ctl.stopRequested()) {
        sum.interrupted = true;
        break;
      }
      sched_.tick(t);
      if (ok_) sinks_.afterControl(t + dt, f_, goal_w_);
      const int pct = static_cast<int>(100.0 * toSeconds(t + dt) / s_.duration_s);
      if (ctl.progress && pct / 10 != last_pct / 10) ctl.progress(toSeconds(t + dt) / s_.duration_s);
      last_pct = pct;
    }
    return finish(sum, wall0);
  }

 private:
  void goal(utime_t t) {
    // scripted goal, with the force loop moving it along the normal
    sim::World& w = f_.world();
    Eigen::Isometry3d pTu = scriptedProbePose(s_.waypoints, toSeconds(t), &force_target_);
    const double room = f_.guardRoom(f_.sTw() * w.phantomPose() * pTu);
    pTu.translation().z() -= force_loop_.update(force_target_, w.contact().normal_force_n, 1.0 / s_.rates.goal_hz, room);
    const Eigen::Isometry3d wTu_goal = w.phantomPose() * pTu;
    goal_w_ = wTu_goal.translation();
    f_.submitGoal(t, f_.sTw() * wTu_goal * f_.kinematics().fTu().inverse());
  }

  void control(utime_t) {
    if (!f_.step()) {
      fig_.reflex = f_.reflex();
      ok_ = false;
      return;
    }
    ++fig_.control_cycles;
    const sim::World& w = f_.world();
    const sim::ContactState& c = w.contact();
    accumulateContact(c, fig_);
    track_.add(w.probePose().translation() - goal_w_, w.phantomPose().linear().col(2), c, force_target_, fig_);
  }

  RunSummary finish(RunSummary& sum, std::chrono::steady_clock::time_point wall0) {
    sinks_.close();
    track_.finish(fig_);
    fig_.safety = f_.counters();
    fig_.recovered_reflexes = f_.recoveredReflexes();
    fig_.torque_clipped_cycles = f_.robot().clippedCycles();
    fig_.ultrasound_frames = sinks_.ultrasoundFrames();
    fig_.rgbd_frames = sinks_.rgbdFrames();
    sum.scenario = s_.source;
    sum.name = s_.name;
    sum.seed = s_.seed;
    sum.controller = s_.controller;
    sum.follower = fig_;
    sum.sim_duration_s = f_.world().timeS();
    sum.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    sum.realtime_factor = sum.wall_time_s > 0 ? sum.sim_duration_s / sum.wall_time_s : 0.0;
    sum.lcm_log = s_.output.lcm_log ? "run.lcm" : "";
    sum.lcm_log_events = sinks_.lcmEvents();
    return sum;
  }

  const Scenario& s_;
  Models models_;
  Follower f_;
  ScriptedSinks sinks_;
  Scheduler sched_;
  ForceLoop force_loop_;
  Eigen::Vector3d goal_w_;
  double force_target_ = 0.0;
  FollowerFigures fig_;
  Tracking track_;
  bool ok_ = true;
};

}  // namespace

RunSummary runLockstep(const Scenario& s, const std::string& out_dir, const RunControl& ctl) {
  fs::create_directories(out_dir);
  ScriptedRun run(s, out_dir);
  RunSummary sum = run.run(ctl);
  writeSummary(out_dir, sum);
  return sum;
}

}  // namespace vhmmt::chain
