#include "tools/runner/scenario.hpp"

#include <cmath>

#include "comm/config.hpp"

namespace vhmmt::runner {

namespace {

/// A list of {t, xyz, rpy[, force_n]} probe waypoints in the phantom frame, times increasing.
std::vector<Waypoint> readWaypoints(const Config& list, bool with_force) {
  std::vector<Waypoint> out;
  for (const Config& w : list.elements()) {
    Waypoint wp;
    wp.t_s = w.requireDouble("t", 0.0, 36000.0);
    if (!out.empty() && wp.t_s <= out.back().t_s) w.fail("t", "waypoint times must increase");
    auto xyz = w.getVector("xyz", 3, {});
    wp.xyz_p = Eigen::Vector3d(xyz[0], xyz[1], xyz[2]);
    auto rpy = w.getVector("rpy", 3, {0, 0, 0});
    wp.rpy = Eigen::Vector3d(rpy[0], rpy[1], rpy[2]);
    if (with_force) wp.force_n = w.getDouble("force_n", 0.0, 0.0, 40.0);
    out.push_back(wp);
  }
  return out;
}

}  // namespace

Scenario loadScenario(const std::string& path) {
  const Config c = Config::load(path);
  Scenario s;
  s.source = path;
  s.name = c.getString("name", "run");
  s.duration_s = c.getDouble("duration_s", 8.0, 0.001, 36000.0);
  s.seed = static_cast<uint64_t>(c.getInt("seed", 1, 0, INT64_MAX));

  const Config models = c.child("models");
  s.urdf_path = models.getPath("urdf", "models/panda/panda_probe.urdf");
  s.phantom_path = models.getPath("phantom", "models/phantom/branched_vessel.yaml");

  const Config r = c.child("rates");
  s.rates.physics_hz = r.getDouble("physics_hz", 1000.0, 500.0, 20000.0);
  s.rates.control_hz = r.getDouble("control_hz", 1000.0, 100.0, 1000.0);
  s.rates.goal_hz = r.getDouble("goal_hz", 100.0, 1.0, 1000.0);
  s.rates.state_log_hz = r.getDouble("state_log_hz", 100.0, 0.0, 1000.0);
  s.rates.ultrasound_hz = r.getDouble("ultrasound_hz", 10.0, 0.0, 200.0);
  s.rates.rgbd_hz = r.getDouble("rgbd_hz", 2.0, 0.0, 60.0);
  s.rates.video_hz = r.getDouble("video_hz", 10.0, 0.0, 60.0);
  const double sub = s.rates.physics_hz / s.rates.control_hz;
  if (std::abs(sub - std::round(sub)) > 1e-9)
    r.fail("physics_hz", "must be a whole multiple of control_hz (" + std::to_string(s.rates.control_hz) + ")");

  const Config rb = c.child("robot");
  if (rb.has("initial_q")) {
    auto q = rb.getVector("initial_q", 7, {});
    for (int i = 0; i < 7; ++i) s.initial_q[i] = q[i];
    s.initial_q_given = true;
  }
  s.friction_scale = rb.getDouble("friction_scale", 1.0, 0.0, 10.0);
  s.limit_rate = rb.getBool("limit_rate", true);

  const Config ph = c.child("phantom");
  s.contact_stiffness_n_per_m = ph.getDouble("contact_stiffness_n_per_m", 0.0, 0.0, 1e6);

  const Config ct = c.child("controller");
  s.controller = ct.getEnum("type", "algorithm1", {"algorithm1", "cartesian_impedance"});
  auto vec7 = [](const Config& n, const char* key, ctrl::Vec7& v, double lo, double hi) {
    if (!n.has(key)) return;
    auto x = n.getVector(key, 7, {});
    for (int i = 0; i < 7; ++i) {
      if (x[i] < lo || x[i] > hi) n.fail(key, "element " + std::to_string(i) + " = " + std::to_string(x[i]) + " is outside [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
      v[i] = x[i];
    }
  };
  {
    auto& a = s.algorithm1;
    vec7(ct, "K_p", a.k, 0.0, 1e4);
    vec7(ct, "K_d", a.d, 0.0, 1e3);
    vec7(ct, "K_e", a.k_e, 0.0, 1e3);
    const double otg = ct.getDouble("otg_limit_scale", 0.5, 0.01, 1.0);
    a.otg_limits = ctrl::JointMotionLimits{}.scaled(otg, otg, otg);
    a.feedforward_goal_velocity = ct.getBool("feedforward_goal_velocity", true);
    a.ik_latency_us = ct.getInt("ik_latency_us", 2000, 0, 1000000);
    a.friction.scale = ct.getDouble("friction_compensation_scale", 0.8, 0.0, 2.0);
    a.ik.seed = s.seed;
  }
  {
    const Config cc = ct.child("cartesian");
    auto& k = s.cartesian;
    k.k_trans = cc.getDouble("k_trans", k.k_trans, 0.0, 1e5);
    k.k_trans_normal = cc.getDouble("k_trans_normal", k.k_trans_normal, 0.0, 1e5);
    k.k_rot = cc.getDouble("k_rot", k.k_rot, 0.0, 1e4);
    k.k_rot_normal = cc.getDouble("k_rot_normal", k.k_rot_normal, 0.0, 1e4);
    k.damping_ratio = cc.getDouble("damping_ratio", k.damping_ratio, 0.0, 10.0);
    k.k_null = cc.getDouble("k_null", k.k_null, 0.0, 1e3);
    k.d_null = 2.0 * std::sqrt(k.k_null);
    k.friction.scale = s.algorithm1.friction.scale;
  }
  {
    const Config sf = c.child("safety");
    for (ctrl::SafetyConfig* sc : {&s.algorithm1.safety, &s.cartesian.safety}) {
      sc->force_limit_n = sf.getDouble("force_limit_n", 30.0, 1.0, 200.0);
      sc->goal_max_age_s = sf.getDouble("goal_max_age_s", 0.25, 0.0, 10.0);
      sc->goal_timeout_s = sf.getDouble("goal_timeout_s", 0.5, 0.0, 60.0);
      sc->max_goal_jump_m = sf.getDouble("max_goal_jump_m", 0.15, 0.0, 2.0);
      sc->joint_margin_rad = sf.getDouble("joint_margin_rad", 0.05, 0.0, 0.5);
    }
  }

  const Config g = c.child("goal");
  g.getEnum("type", "probe_waypoints", {"probe_waypoints"});
  s.force_gain_m_per_ns = g.getDouble("force_gain_m_per_ns", 2e-3, 0.0, 0.01);
  s.max_press_depth_m = g.getDouble("max_press_depth_m", 0.03, 0.0, 0.2);
  s.waypoints = readWaypoints(g.child("waypoints", !c.has("teleop")), true);
  if (s.waypoints.empty() && !c.has("teleop")) g.fail("waypoints", "needs at least one waypoint");

  const Config tp = c.child("teleop");
  if (c.has("teleop")) {
    auto& t = s.teleop;
    t.enabled = true;
    t.mode = tp.getEnum("mode", "vhmmt", {"vhmmt", "mmt"});
    t.delay_s = tp.getDouble("delay_s", 0.5, 0.0, 10.0);
    t.jitter_s = tp.getDouble("jitter_s", 0.0, 0.0, 1.0);
    t.loss = tp.getDouble("loss", 0.0, 0.0, 0.9);
    t.duration_s = tp.getDouble("duration_s", 20.0, 0.1, 36000.0);
    const Config sw = tp.child("sweep");
    if (sw.has("lines_y_m")) {
      t.sweep_lines_y_m.clear();
      for (const Config& y : sw.child("lines_y_m").elements()) t.sweep_lines_y_m.push_back(y.asDouble());
    }
    auto sx = sw.getVector("x_range_m", 2, {-0.065, 0.065});
    t.sweep_x_m[0] = sx[0];
    t.sweep_x_m[1] = sx[1];
    t.sweep_duration_s = sw.getDouble("pass_duration_s", 5.0, 0.5, 600.0);
    t.sweep_force_n = sw.getDouble("force_n", 6.0, 0.5, 30.0);
    t.sweep_hz = sw.getDouble("frame_hz", 30.0, 1.0, 100.0);
    const Config r = tp.child("rates");
    t.goal_hz = r.getDouble("goal_hz", 200.0, 1.0, 1000.0);
    t.state_hz = r.getDouble("state_hz", 100.0, 1.0, 1000.0);
    t.live_us_hz = r.getDouble("live_us_hz", 10.0, 0.0, 100.0);
    t.rgb_hz = r.getDouble("rgb_hz", 2.0, 0.0, 30.0);
    t.console_hz = r.getDouble("console_hz", 10.0, 0.1, 60.0);
    t.cloud_frames = static_cast<int>(tp.getInt("cloud_frames", 5, 1, 100));
    t.calibration_views = static_cast<int>(tp.getInt("calibration_views", 16, 3, 200));
    const Config ce = tp.child("calibration_error");
    t.sTr_error_mm = ce.getDouble("sTr_mm", 0.0, 0.0, 100.0);
    t.sTr_error_deg = ce.getDouble("sTr_deg", 0.0, 0.0, 45.0);
    t.fTu_error_mm = ce.getDouble("fTu_mm", 0.0, 0.0, 100.0);
    t.fTu_error_deg = ce.getDouble("fTu_deg", 0.0, 0.0, 45.0);
    t.press_depth_m = tp.getDouble("press_depth_m", 0.004, 0.0, 0.03);
    t.console_png_every = static_cast<int>(tp.getInt("console_png_every", 10, 0, 100000));
    t.operator_waypoints = readWaypoints(tp.child("operator_waypoints", true), false);
    if (t.operator_waypoints.empty()) tp.fail("operator_waypoints", "needs at least one waypoint");
  }

  const Config o = c.child("output");
  s.write_frames = o.getBool("frames", true);
  s.write_video = o.getBool("video", true);
  s.write_lcm_log = o.getBool("lcm_log", true);
  s.camera_width = static_cast<int>(o.getInt("camera_width", 320, 16, 1280));
  s.camera_height = static_cast<int>(o.getInt("camera_height", 240, 16, 960));
  c.finish();
  return s;
}

}  // namespace vhmmt::runner
