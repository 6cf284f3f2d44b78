#include "tools/runner/lockstep.hpp"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <sstream>

#include "controllers/ik.hpp"
#include "controllers/kinematics.hpp"
#include "sim/robot.hpp"
#include "sim/ultrasound.hpp"
#include "sim/world.hpp"
#include "tools/runner/output.hpp"

namespace vhmmt::runner {
namespace fs = std::filesystem;
using ctrl::Vec7;

namespace {

/// Orientation of u in p for a waypoint: "probe down" (u's z along -z_p, u's x along x_p: a
/// longitudinal view of a vessel running along x) then the waypoint's roll-pitch-yaw about u.
Eigen::Matrix3d probeOrientation(const Eigen::Vector3d& rpy) {
  const Eigen::Matrix3d down = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d extra = (Eigen::AngleAxisd(rpy[2], Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(rpy[1], Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(rpy[0], Eigen::Vector3d::UnitX()))
                                    .toRotationMatrix();
  return down * extra;
}

/// The scripted goal: pTu interpolated between waypoints (linear position, slerp orientation),
/// and the force target of the current segment.
struct GoalScript {
  const std::vector<Waypoint>& wps;
  Eigen::Isometry3d pTu(double t, double* force_n) const {
    size_t i = 0;
    while (i + 1 < wps.size() && wps[i + 1].t_s <= t) ++i;
    const Waypoint& a = wps[i];
    *force_n = a.force_n;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    if (i + 1 >= wps.size() || t <= a.t_s) {
      T.linear() = probeOrientation(a.rpy);
      T.translation() = a.xyz_p;
      return T;
    }
    const Waypoint& b = wps[i + 1];
    const double u = (t - a.t_s) / (b.t_s - a.t_s);
    const double s = u * u * (3.0 - 2.0 * u);  // smoothstep: zero velocity at the waypoints
    const Eigen::Quaterniond qa(probeOrientation(a.rpy)), qb(probeOrientation(b.rpy));
    T.linear() = qa.slerp(s, qb).toRotationMatrix();
    T.translation() = (1.0 - s) * a.xyz_p + s * b.xyz_p;
    return T;
  }
};

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

}  // namespace

RunSummary runLockstep(const Scenario& s, const std::string& out_dir, const Progress& progress) {
  const auto wall0 = std::chrono::steady_clock::now();
  fs::create_directories(out_dir);

  const ctrl::Kinematics kin = ctrl::Kinematics::fromUrdf(s.urdf_path);
  ctrl::IkConfig ikc;
  ikc.seed = s.seed;
  const ctrl::InverseKinematics ik(kin, ikc);
  const GoalScript script{s.waypoints};

  sim::WorldConfig wc;
  wc.urdf_path = s.urdf_path;
  wc.phantom_path = s.phantom_path;
  wc.timestep_s = 1.0 / s.rates.physics_hz;
  wc.initial_q = s.initial_q;
  wc.friction.scale = s.friction_scale;
  wc.mjcf_out_path = (fs::path(out_dir) / "scene.xml").string();
  if (s.contact_stiffness_n_per_m > 0) {
    wc.override_contact = true;
    wc.contact = sim::PhantomSpec::load(s.phantom_path).contact;
    wc.contact.stiffness_n_per_m = s.contact_stiffness_n_per_m;
  }
  if (!s.initial_q_given) {
    // start at the first waypoint: IK from the home pose
    const sim::PhantomSpec ph = sim::PhantomSpec::load(s.phantom_path);
    double f0;
    const Eigen::Isometry3d sTf0 = wc.wTs.inverse() * ph.wTp * script.pTu(0.0, &f0) * kin.fTu().inverse();
    Vec7 home;
    for (int i = 0; i < 7; ++i) home[i] = s.initial_q[i];
    const ctrl::IkResult r0 = ik.solve(sTf0, home, s.seed);
    if (!r0.success)
      throw std::runtime_error(s.source + ": the first waypoint is unreachable (" + r0.message + ")");
    for (int i = 0; i < 7; ++i) wc.initial_q[i] = r0.q[i];
  }
  sim::World world(wc);
  sim::RobotConfig rc;
  rc.control_period_s = 1.0 / s.rates.control_hz;
  rc.limit_rate = s.limit_rate;
  rc.seed = s.seed;
  sim::Robot robot(world, rc);

  const Eigen::Isometry3d sTw = world.wTs().inverse();
  const Eigen::Isometry3d fTu_inv = kin.fTu().inverse();
  const utime_t dt_ctrl = fromSeconds(1.0 / s.rates.control_hz);
  const utime_t dt_goal = fromSeconds(1.0 / s.rates.goal_hz);
  const utime_t dt_log = s.rates.state_log_hz > 0 ? fromSeconds(1.0 / s.rates.state_log_hz) : 0;
  const utime_t t_end = fromSeconds(s.duration_s);

  AtomicFile csv((fs::path(out_dir) / "state.csv").string());
  auto& os = csv.stream();
  os << "time_s";
  for (const char* v : {"q", "dq", "tau"})
    for (int i = 1; i <= 7; ++i) os << "," << v << i;
  os << ",probe_x,probe_y,probe_z,probe_qw,probe_qx,probe_qy,probe_qz,goal_x,goal_y,goal_z,"
        "force_n,force_t,indentation_m,coupled\n";

  RunSummary sum;
  Vec7 q_goal_prev = robot.readOnce().q, q_goal = q_goal_prev;
  utime_t t_goal_set = 0;
  double depth_offset = 0.0;  // m, along -z_p: the force-pressing admittance
  Eigen::Vector3d goal_w = world.probePose().translation();
  double sq_err = 0.0, press_force_sum = 0.0;
  uint64_t n_err = 0, n_press = 0;
  double force_target = 0.0;

  ctrl::Torques cmd;
  const ctrl::JointImpedanceGains gains = s.gains;
  auto controller = [&](const ctrl::RobotState& st, double) {
    // interpolate the joint goal across one goal period (dq_d its slope)
    const double T = toSeconds(dt_goal);
    const double a = std::clamp(toSeconds(st.time_us - t_goal_set) / T, 0.0, 1.0);
    const Vec7 dq_d = a < 1.0 ? Vec7((q_goal - q_goal_prev) / T) : Vec7::Zero();
    const Vec7 q_d = q_goal_prev + a * (q_goal - q_goal_prev);
    ctrl::Torques t;
    t.tau = ctrl::jointImpedanceTorque(gains, st, robot.model(), q_d, dq_d);
    t.q_d = q_d;
    t.dq_d = dq_d;
    return t;
  };

  // sensors, each at its own rate
  const utime_t dt_us = s.rates.ultrasound_hz > 0 ? fromSeconds(1.0 / s.rates.ultrasound_hz) : 0;
  std::unique_ptr<sim::UltrasoundSimulator> us;
  sim::UltrasoundFrame us_frame;
  const fs::path frames_dir = fs::path(out_dir) / "frames";
  if (s.write_frames) fs::create_directories(frames_dir);
  if (dt_us > 0) us = std::make_unique<sim::UltrasoundSimulator>(world.phantom());
  auto frameName = [&](const char* prefix, uint64_t i, const char* ext) {
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%s_%06llu.%s", prefix, static_cast<unsigned long long>(i), ext);
    return (frames_dir / buf).string();
  };

  int last_pct = -1;
  for (utime_t t = 0; t < t_end; t += dt_ctrl) {
    // goal task
    if (t % dt_goal == 0) {
      const double ts = toSeconds(t);
      const Eigen::Isometry3d wTp = world.phantomPose();
      Eigen::Isometry3d pTu = script.pTu(ts, &force_target);
      const double fn = world.contact().normal_force_n;
      const double dtg = toSeconds(dt_goal);
      if (force_target > 0.0) {
        depth_offset += dtg * s.force_gain_m_per_ns * (force_target - fn);
        depth_offset = std::clamp(depth_offset, -0.01, 0.03);
      } else {
        depth_offset -= std::clamp(depth_offset, -0.02 * dtg, 0.02 * dtg);
      }
      pTu.translation().z() -= depth_offset;
      const Eigen::Isometry3d wTu_goal = wTp * pTu;
      goal_w = wTu_goal.translation();
      const Eigen::Isometry3d sTf_goal = sTw * wTu_goal * fTu_inv;
      const ctrl::IkResult r = ik.solve(sTf_goal, q_goal, static_cast<uint64_t>(t));
      q_goal_prev = q_goal;  // the interpolation reached it at this tick
      if (r.success) {
        q_goal = r.q;
      } else {
        ++sum.ik_failures;
      }
      t_goal_set = t;
    }
    try {
      robot.controlOnce(controller);
    } catch (const ctrl::ControlException& e) {
      sum.reflex = e.what();
      break;
    }
    ++sum.control_cycles;
    const sim::ContactState& c = world.contact();
    sum.max_contact_force_n = std::max(sum.max_contact_force_n, c.normal_force_n);
    sum.max_indentation_m = std::max(sum.max_indentation_m, c.indentation_m);
    if (force_target > 0.0 && c.in_contact) {
      press_force_sum += c.normal_force_n;
      ++n_press;
    }
    const utime_t tn = t + dt_ctrl;
    if (dt_log > 0 && tn % dt_log == 0) {
      const auto& st = robot.lastState();
      const Eigen::Isometry3d wTu = world.probePose();
      const Eigen::Quaterniond qu(wTu.linear());
      const double e = (wTu.translation() - goal_w).norm();
      sq_err += e * e;
      ++n_err;
      sum.tracking_max_m = std::max(sum.tracking_max_m, e);
      os << fmt(toSeconds(tn));
      double qv[7], dqv[7];
      world.q(qv);
      world.dq(dqv);
      for (double v : qv) os << "," << fmt(v);
      for (double v : dqv) os << "," << fmt(v);
      for (int i = 0; i < 7; ++i) os << "," << fmt(st.tau_J_d[i]);
      for (int i = 0; i < 3; ++i) os << "," << fmt(wTu.translation()[i]);
      os << "," << fmt(qu.w()) << "," << fmt(qu.x()) << "," << fmt(qu.y()) << "," << fmt(qu.z());
      for (int i = 0; i < 3; ++i) os << "," << fmt(goal_w[i]);
      os << "," << fmt(c.normal_force_n) << "," << fmt(c.tangential_force_n) << "," << fmt(c.indentation_m) << ","
         << fmt(c.coupled_fraction) << "\n";
    }
    if (us && tn % dt_us == 0) {
      sim::UltrasoundInput in;
      in.wTp = world.phantomPose();
      in.wTu = world.probePose();
      in.contact = c;
      in.time_us = tn;
      in.noise_seed = sum.ultrasound_frames;
      us->simulate(in, &us_frame);
      if (s.write_frames) sim::saveUltrasoundFrame(frameName("us", sum.ultrasound_frames, "png"), us_frame);
      ++sum.ultrasound_frames;
    }
    const int pct = static_cast<int>(100.0 * toSeconds(tn) / s.duration_s);
    if (progress && pct / 10 != last_pct / 10) {
      progress(toSeconds(tn) / s.duration_s);
      last_pct = pct;
    }
  }
  csv.commit();

  sum.sim_duration_s = world.timeS();
  sum.torque_clipped_cycles = robot.clippedCycles();
  sum.tracking_rms_m = n_err ? std::sqrt(sq_err / n_err) : 0.0;
  sum.mean_press_force_n = n_press ? press_force_sum / n_press : 0.0;
  sum.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  sum.realtime_factor = sum.wall_time_s > 0 ? sum.sim_duration_s / sum.wall_time_s : 0.0;

  nlohmann::json j;
  j["scenario"] = s.source;
  j["name"] = s.name;
  j["seed"] = s.seed;
  j["sim_duration_s"] = sum.sim_duration_s;
  j["wall_time_s"] = sum.wall_time_s;
  j["realtime_factor"] = sum.realtime_factor;
  j["max_contact_force_n"] = sum.max_contact_force_n;
  j["mean_press_force_n"] = sum.mean_press_force_n;
  j["max_indentation_m"] = sum.max_indentation_m;
  j["tracking_rms_m"] = sum.tracking_rms_m;
  j["tracking_max_m"] = sum.tracking_max_m;
  j["ik_failures"] = sum.ik_failures;
  j["torque_clipped_cycles"] = sum.torque_clipped_cycles;
  j["control_cycles"] = sum.control_cycles;
  j["ultrasound_frames"] = sum.ultrasound_frames;
  j["rgbd_frames"] = sum.rgbd_frames;
  j["reflex"] = sum.reflex;
  writeFileAtomic((fs::path(out_dir) / "summary.json").string(), j.dump(2) + "\n");
  return sum;
}

}  // namespace vhmmt::runner
