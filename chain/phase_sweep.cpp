// Autonomous sweep phase: transverse passes along x at each configured y, pressing at the sweep
// force; frames posed by the follower's kinematics and probe calibration fTu, sent over the
// delayed link as SWEEP_FRAME and validated by the expert, who keeps what arrives.
#include <cstdio>
#include <cmath>
#include <sstream>

#include "chain/messages.hpp"
#include "chain/phase_bytes.hpp"
#include "chain/phases.hpp"
#include "chain/scheduler.hpp"
#include "comm/channels.hpp"
#include "comm/config.hpp"
#include "comm/link.hpp"
#include "comm/validate.hpp"
#include "sim/ultrasound.hpp"
#include "vhmmt_msgs/sweep_frame_t.hpp"

namespace vhmmt::chain {
using Iso = Eigen::Isometry3d;
using vhmmt_msgs::us_frame_t;

namespace {

/// The sweep as scripted probe waypoints (phantom frame), and the time it ends.
std::vector<Waypoint> sweepPath(const SweepSpec& sw, double* end_s) {
  std::vector<Waypoint> w;
  double t = 0.0;
  const double rz = M_PI / 2;  // transverse: the array across the vessels
  const double h = sw.approach_height_m;
  for (double y : sw.lines_y_m) {
    auto add = [&](double dt, double x, double z, double f) {
      t += dt;
      w.push_back({w.empty() ? 0.0 : t, Eigen::Vector3d(x, y, z), Eigen::Vector3d(0, 0, rz), f});
    };
    add(0.0, sw.x_range_m[0], h, 0.0);
    add(1.5, sw.x_range_m[0], -0.001, sw.force_n);
    add(1.0, sw.x_range_m[0], -0.001, sw.force_n);
    add(sw.pass_duration_s, sw.x_range_m[1], -0.001, sw.force_n);
    add(1.0, sw.x_range_m[1], h, 0.0);
  }
  *end_s = t + 0.5;
  return w;
}

// frames are recorded only while the whole probe face touches the gel: a sweep line whose face
// overhangs the block would record nothing (or silently fewer frames), so say so before sweeping
void checkSweepOnBlock(const Scenario& s, const sim::PhantomSpec& ph) {
  const SweepSpec& sw = s.teleop.sweep;
  const sim::WorldConfig wc;  // the probe face the contact model samples
  const double half_y = 0.5 * ph.size_m.y() - 0.5 * wc.probe_face_lateral_m;  // the array lies along p y
  const double half_x = 0.5 * ph.size_m.x() - 0.5 * wc.probe_face_elevational_m;
  auto fail = [&](const std::string& key, double v, double lim, const char* axis) {
    std::ostringstream o;
    o << s.source << ": key 'teleop.sweep." << key << "': " << v << " m puts the " << 1e3 * wc.probe_face_lateral_m
      << " x " << 1e3 * wc.probe_face_elevational_m << " mm probe face over the edge of the phantom's block ("
      << 1e3 * ph.size_m.x() << " x " << 1e3 * ph.size_m.y() << " mm): frames are recorded only with the whole face "
      << "on the gel, so keep |" << axis << "| <= " << lim << " m";
    throw ConfigError(o.str());
  };
  for (double y : sw.lines_y_m)
    if (std::abs(y) > half_y + 1e-9) fail("lines_y_m", y, half_y, "y");
  for (double x : sw.x_range_m)
    if (std::abs(x) > half_x + 1e-9) fail("x_range_m", x, half_x, "x");
}

expert::PosedImage fromMsg(const vhmmt_msgs::sweep_frame_t& m) {
  expert::PosedImage pi;
  pi.image = cv::Mat(m.frame.height, m.frame.width, CV_8UC1, const_cast<uint8_t*>(m.frame.pixels.data())).clone();
  pi.sTu = getPose(m.frame.sTi.position, m.frame.sTi.orientation);
  pi.spacing_lateral_m = m.frame.spacing[0];
  pi.spacing_axial_m = m.frame.spacing[1];
  pi.utime = m.frame.utime;
  return pi;
}

class SweepRun {
 public:
  SweepRun(const Scenario& s, const Models& m, const std::string& out_dir)
      : s_(s), path_(sweepPath(s.teleop.sweep, &end_s_)), rig_(withPath(s, path_), m, markerRig(out_dir, "scene.xml")),
        link_(chain::linkConfig(s.teleop.link), s.seed, clock_), us_(rig_.world().phantom(), s.ultrasound),
        iv_([&] {
          comm::InputValidator::Limits l;
          l.fresh = freshness(s.teleop.link, comm::Direction::F2E);
          return l;
        }()),
        force_loop_{s.force_gain_m_per_ns, s.max_press_depth_m}, goal_timer_(s.rates.goal_hz),
        frame_timer_(s.teleop.sweep.frame_hz) {
    link_.expert().subscribe<vhmmt_msgs::sweep_frame_t>(comm::ch::kSweepFrame, [this](const std::string&, const vhmmt_msgs::sweep_frame_t& f, utime_t) {
      if (iv_.check(f, clock_.now()) != comm::Reject::None) return;
      result_.frames.push_back(fromMsg(f));
      complete_ = complete_ || f.last;
    });
  }

  SweepResult run() {
    const utime_t dt = fromSeconds(1.0 / s_.rates.control_hz);
    const utime_t stop = fromSeconds(end_s_);
    const comm::FreshnessLimits fl = freshness(s_.teleop.link, comm::Direction::F2E);
    const utime_t give_up = stop + fl.expected_delay_us + fl.max_age_us;
    for (utime_t now = 0; now < give_up && !complete_; now += dt) {
      clock_.set(now);
      step(now, now < stop, now + dt >= stop && now < stop);
      link_.pump();
    }
    if (result_.frames.size() < 10) throw std::runtime_error(shortfall());
    rig_.world().q(result_.q_end.data());
    return std::move(result_);
  }

 private:
  // why the sweep has too few frames: lost on the link, or never taken
  std::string shortfall() const {
    std::ostringstream o;
    o << "the autonomous sweep recorded only " << result_.frames.size() << " frames of the " << sent_
      << " the follower sent";
    const LinkSpec& l = s_.teleop.link;
    if (sent_ >= 10)
      o << ": the others were lost on the link (teleop.loss " << l.loss << ", burst " << l.burst << ", outages at "
        << l.outage_rate_hz << " Hz, jitter " << l.jitter_s << " s against a freshness margin of "
        << l.freshness_margin_s << " s); the sweep crosses the link as the live images do";
    else
      o << " (a frame needs the whole probe face on the gel and a press force: see teleop.sweep.force_n, lines_y_m "
           "and x_range_m; the follower's log lines above say which goals it did not follow)";
    if (s_.safety.force_limit_n < s_.teleop.sweep.force_n)
      o << "; safety.force_limit_n (" << s_.safety.force_limit_n << " N) is below teleop.sweep.force_n ("
        << s_.teleop.sweep.force_n << " N)";
    return o.str();
  }

  static Scenario withPath(const Scenario& s, const std::vector<Waypoint>& path) {
    Scenario x = s;
    x.waypoints = path;
    return x;
  }
  void step(utime_t now, bool sweeping, bool last) {
    sim::World& w = rig_.world();
    if (goal_timer_.due(now)) {
      Iso pTu = scriptedProbePose(path_, toSeconds(now), &force_target_);
      const double room = rig_.guardRoom(rig_.sTw() * w.phantomPose() * pTu);
      pTu.translation().z() -= force_loop_.update(force_target_, w.contact().normal_force_n, 1.0 / s_.rates.goal_hz, room);
      rig_.submitGoal(now, rig_.sTw() * w.phantomPose() * pTu * rig_.kinematics().fTu().inverse());
    }
    if (!rig_.step()) throw std::runtime_error("sweep stopped by a reflex: " + rig_.reflex());
    const utime_t tn = rig_.now();
    if (sweeping && force_target_ > 0.0 && w.contact().coupled_fraction > 0.99 && frame_timer_.due(tn)) publish(tn, false);
    if (last && sent_ > 0) publish(tn, true);
  }

  void publish(utime_t tn, bool last) {
    if (!last) {
      us_.simulate(sim::ultrasoundInputFromWorld(rig_.world(), sim::frameNoiseSeed(s_.seed, static_cast<uint64_t>(sent_))), &usf_);
      fillUsFrame(msg_.frame, usf_, rig_.robot().lastState().sTf() * rig_.kinematics().fTu(), tn,
                  sent_ + 1);
    }
    msg_.utime = tn;  // the end marker repeats the last frame, flagged last
    msg_.sweep_id = 1;
    msg_.index = last ? sent_ : sent_++;
    msg_.count = last ? sent_ + 1 : -1;
    msg_.last = last;
    link_.follower().publish(comm::ch::kSweepFrame, msg_);
  }

  const Scenario& s_;
  double end_s_ = 0.0;
  std::vector<Waypoint> path_;
  Follower rig_;  ///< built from the scenario with the sweep path (not kept)
  SimClock clock_;
  comm::LockstepLink link_;
  sim::UltrasoundSimulator us_;
  sim::UltrasoundFrame usf_;
  comm::InputValidator iv_;
  ForceLoop force_loop_;
  RateTimer goal_timer_, frame_timer_;
  double force_target_ = 0.0;
  vhmmt_msgs::sweep_frame_t msg_;
  int32_t sent_ = 0;
  bool complete_ = false;
  SweepResult result_;
};

std::string sweepInputs(const Scenario& s) {
  std::ostringstream o;
  o.precision(17);
  const SweepSpec& w = s.teleop.sweep;
  for (double y : w.lines_y_m) o << y << ",";
  o << w.x_range_m[0] << " " << w.x_range_m[1] << " " << w.pass_duration_s << " " << w.force_n << " " << w.frame_hz
    << " " << w.approach_height_m;
  o << "|" << linkInputs(s.teleop.link);  // the frames cross the link
  const auto& a = s.algorithm1;
  o << "|" << s.controller << " " << a.k.transpose() << " " << a.d.transpose() << " " << a.k_e.transpose() << " "
    << s.otg_limit_scale << " " << a.feedforward_goal_velocity << " " << a.ik_latency_us << " " << a.friction.scale;
  const auto& c = s.cartesian;
  o << "|" << c.k_trans << " " << c.k_trans_normal << " " << c.k_rot << " " << c.k_rot_normal << " "
    << c.damping_ratio << " " << c.k_null;
  const auto& f = s.safety;
  o << "|" << f.force_limit_n << " " << f.goal_max_age_s << " " << f.goal_timeout_s << " " << f.max_goal_jump_m
    << " " << f.max_goal_jump_rad << " " << f.stream_confirm_goals << " " << f.joint_margin_rad << " "
    << f.max_ik_step_rad << " " << f.reapproach_speed_mps << " " << f.reapproach_rate_radps << " "
    << f.max_reflex_recoveries << " " << f.reflex_quiet_s << " " << f.reflex_recovery_timeout_s;
  o << "|" << s.rates.physics_hz << " " << s.rates.control_hz << " " << s.rates.goal_hz << " " << s.friction_scale
    << " " << s.limit_rate << " " << s.force_gain_m_per_ns << " " << s.max_press_depth_m << " "
    << s.initial_q_given;
  for (double q : s.initial_q) o << " " << q;
  return o.str();
}

void store(const PhaseCache& cache, const std::string& key, const SweepResult& r) {
  Bytes b;
  for (double q : r.q_end) b.put(q);
  b.put(static_cast<uint64_t>(r.frames.size()));
  for (const auto& f : r.frames) {
    b.putIso(f.sTu);
    b.put(f.spacing_lateral_m);
    b.put(f.spacing_axial_m);
    b.put(f.utime);
    b.put(static_cast<int32_t>(f.image.rows));
    b.put(static_cast<int32_t>(f.image.cols));
    b.b.append(reinterpret_cast<const char*>(f.image.data), f.image.total());
  }
  cache.put(key, b.b);
}

SweepResult load(std::string_view bytes) {
  ByteReader b{bytes};
  SweepResult r;
  for (double& q : r.q_end) q = b.get<double>();
  const auto n = b.get<uint64_t>();
  for (uint64_t i = 0; i < n; ++i) {
    expert::PosedImage f;
    f.sTu = b.getIso();
    f.spacing_lateral_m = b.get<double>();
    f.spacing_axial_m = b.get<double>();
    f.utime = b.get<decltype(f.utime)>();
    const int rows = b.get<int32_t>(), cols = b.get<int32_t>();
    if (rows <= 0 || cols <= 0) throw std::runtime_error("phase cache: sweep frame " + std::to_string(i) + " is empty");
    f.image = cv::Mat1b(rows, cols);
    b.getRaw(f.image.data, static_cast<size_t>(rows) * cols);
    r.frames.push_back(f);
  }
  if (!b.done()) throw std::runtime_error("phase cache: sweep entry has trailing bytes");
  r.frame_count = r.frames.size();
  r.cached = true;
  return r;
}

}  // namespace

std::string sweepKey(const Scenario& s) { return phaseKey("sweep", s, sweepInputs(s)); }

std::vector<vhmmt_msgs::sweep_frame_t> sweepFrameMessages(const std::vector<expert::PosedImage>& frames) {
  std::vector<vhmmt_msgs::sweep_frame_t> v;
  const int32_t n = static_cast<int32_t>(frames.size());
  for (int32_t i = 0; i < n; ++i) {
    const expert::PosedImage& f = frames[i];
    vhmmt_msgs::sweep_frame_t m{};
    us_frame_t& u = m.frame;
    u.utime = f.utime;
    u.seq = i + 1;
    u.width = f.image.cols;
    u.height = f.image.rows;
    u.spacing[0] = f.spacing_lateral_m;
    u.spacing[1] = f.spacing_axial_m;
    putPose(f.sTu, u.sTi.position, u.sTi.orientation);
    u.num_pixels = u.width * u.height;
    u.pixels.assign(f.image.data, f.image.data + f.image.total());
    m.utime = f.utime;
    m.sweep_id = 1;
    m.index = i;
    m.count = -1;
    v.push_back(std::move(m));
  }
  if (n > 0) {  // as the sweep ends: the last frame again, flagged last, with the final count
    vhmmt_msgs::sweep_frame_t end = v.back();
    end.index = n;
    end.count = n + 1;
    end.last = true;
    v.push_back(std::move(end));
  }
  return v;
}

SweepResult sweepPhase(const Scenario& s, const Models& m, const std::string& out_dir, const PhaseCache& cache) {
  checkSweepOnBlock(s, *m.phantom);
  const std::string key = sweepKey(s);
  if (auto hit = cache.get(key)) {
    try {
      return load(hit->bytes());
    } catch (const std::runtime_error& e) {
      std::fprintf(stderr, "phase cache: %s: %s; running the phase again\n", cache.path(key).c_str(), e.what());
    }
  }
  SweepRun run(s, m, out_dir);
  SweepResult r = run.run();
  r.frame_count = r.frames.size();
  store(cache, key, r);
  return r;
}

}  // namespace vhmmt::chain
