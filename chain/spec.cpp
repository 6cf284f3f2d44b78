#include "chain/spec.hpp"

#include <cmath>
#include <sstream>

#include "comm/config.hpp"

namespace vhmmt::chain {

comm::FreshnessLimits freshness(const LinkSpec& l, comm::Direction d) {
  if (d != comm::Direction::E2F && d != comm::Direction::F2E)
    throw std::invalid_argument("chain::freshness: a direction across the link (E2F or F2E)");
  comm::FreshnessLimits f;
  f.expected_delay_us = fromSeconds(d == comm::Direction::E2F ? l.delay_e2f_s : l.delay_f2e_s);
  f.max_age_us = fromSeconds(3.0 * l.jitter_s + l.freshness_margin_s);
  return f;
}

std::string linkInputs(const LinkSpec& l) {
  static_assert(sizeof(LinkSpec) == 12 * sizeof(double) + sizeof(double), "a new LinkSpec field must enter linkInputs()");
  std::ostringstream o;
  o.precision(17);
  o << l.delay_e2f_s << " " << l.delay_f2e_s << " " << l.jitter_s << " " << l.loss << " " << l.burst << " "
    << l.freshness_margin_s << " outage " << l.outage_rate_hz << " " << l.outage_min_s << " " << l.outage_max_s
    << " spike " << l.spike_rate_hz << " " << l.spike_duration_s << " " << l.spike_delay_s << " reorder " << l.reorder;
  return o.str();
}

comm::LinkConfig linkConfig(const LinkSpec& l) {
  comm::LinkParams lp;
  lp.delay_us = fromSeconds(l.delay_e2f_s);
  lp.jitter_us = fromSeconds(l.jitter_s);
  lp.loss = l.loss;
  lp.burst = l.burst;
  lp.outage_rate_hz = l.outage_rate_hz;
  lp.outage_min_s = l.outage_min_s;
  lp.outage_max_s = l.outage_max_s;
  lp.spike_rate_hz = l.spike_rate_hz;
  lp.spike_duration_s = l.spike_duration_s;
  lp.spike_delay_us = fromSeconds(l.spike_delay_s);
  lp.reorder = l.reorder;
  comm::LinkConfig c = comm::LinkConfig::symmetric(lp);
  c.f2e.delay_us = fromSeconds(l.delay_f2e_s);
  return c;
}

ctrl::JointImpedanceConfig Scenario::algorithm1Config() const {
  ctrl::JointImpedanceConfig a = algorithm1;
  a.otg_limits = ctrl::JointMotionLimits{}.scaled(otg_limit_scale, otg_limit_scale, otg_limit_scale);
  a.ik.seed = seed;
  a.safety = safety;
  a.period_s = 1.0 / rates.control_hz;
  return a;
}

ctrl::CartesianImpedanceConfig Scenario::cartesianConfig() const {
  ctrl::CartesianImpedanceConfig k = cartesian;
  k.d_null = 2.0 * std::sqrt(k.k_null);
  k.friction.scale = algorithm1.friction.scale;
  k.safety = safety;
  k.period_s = 1.0 / rates.control_hz;
  return k;
}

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

void readVec7(const Config& n, const char* key, ctrl::Vec7& v, double lo, double hi) {
  if (!n.has(key)) return;
  auto x = n.getVector(key, 7, {});
  for (int i = 0; i < 7; ++i) {
    if (x[i] < lo || x[i] > hi)
      n.fail(key, "element " + std::to_string(i) + " = " + std::to_string(x[i]) + " is outside [" +
                      std::to_string(lo) + ", " + std::to_string(hi) + "]");
    v[i] = x[i];
  }
}

void readRates(const Config& r, Rates& x) {
  x.physics_hz = r.getDouble("physics_hz", x.physics_hz, 500.0, 20000.0);
  // below ~150 Hz the default gains of Algorithm 1 are unstable (125 Hz: the probe wanders
  // 0.3 m RMS from its goal, 474 torque clips; 200 Hz tracks as at 1 kHz)
  x.control_hz = r.getDouble("control_hz", x.control_hz, 200.0, 1000.0);
  x.goal_hz = r.getDouble("goal_hz", x.goal_hz, 1.0, 1000.0);
  x.state_log_hz = r.getDouble("state_log_hz", x.state_log_hz, 0.0, 1000.0);
  x.ultrasound_hz = r.getDouble("ultrasound_hz", x.ultrasound_hz, 0.0, 200.0);
  x.rgbd_hz = r.getDouble("rgbd_hz", x.rgbd_hz, 0.0, 60.0);
  x.video_hz = r.getDouble("video_hz", x.video_hz, 0.0, 60.0);
  const double sub = x.physics_hz / x.control_hz;
  if (std::abs(sub - std::round(sub)) > 1e-9)
    r.fail("physics_hz", "value '" + std::to_string(x.physics_hz) + "' must be a whole multiple of control_hz (" +
                             std::to_string(x.control_hz) + ")");
  for (const auto& [key, hz] : {std::pair{"goal_hz", x.goal_hz}, {"state_log_hz", x.state_log_hz},
                                {"ultrasound_hz", x.ultrasound_hz}, {"rgbd_hz", x.rgbd_hz}, {"video_hz", x.video_hz}})
    if (hz > x.control_hz) r.fail(key, "the scheduler steps at control_hz (" + std::to_string(x.control_hz) + "): a faster rate cannot be honoured");
}

/// The start configuration must lie within the URDF's joint limits.
void checkInitialQ(const Config& rb, const Config& models, const Scenario& s) {
  ctrl::Kinematics kin;
  try {
    kin = ctrl::Kinematics::fromUrdf(s.urdf_path);
  } catch (const std::exception& e) {
    models.fail("urdf", e.what());
  }
  const std::vector<double> q(s.initial_q.begin(), s.initial_q.end());
  rb.requireWithin("initial_q", q, {kin.qMin().data(), kin.qMin().data() + 7},
                   {kin.qMax().data(), kin.qMax().data() + 7}, kin.jointNames());
}

void readRobot(const Config& c, Scenario& s) {
  const Config rb = c.child("robot");
  if (rb.has("initial_q")) {
    auto q = rb.getVector("initial_q", 7, {});
    for (int i = 0; i < 7; ++i) s.initial_q[i] = q[i];
    s.initial_q_given = true;
    checkInitialQ(rb, c.child("models"), s);
  }
  s.friction_scale = rb.getDouble("friction_scale", s.friction_scale, 0.0, 10.0);
  s.limit_rate = rb.getBool("limit_rate", s.limit_rate);
  const Config ph = c.child("phantom");
  s.contact_stiffness_n_per_m = ph.getDouble("contact_stiffness_n_per_m", s.contact_stiffness_n_per_m, 0.0, 1e6);
  if (s.contact_stiffness_n_per_m > 0 && s.contact_stiffness_n_per_m < 10.0)  // the phantom file's own range
    ph.fail("contact_stiffness_n_per_m", "must be 0 (the phantom file's) or in [10, 1e6] N/m, as in a phantom file");
}

void readController(const Config& ct, Scenario& s) {
  s.controller = ct.getEnum("type", s.controller, {"algorithm1", "cartesian_impedance"});
  auto& a = s.algorithm1;
  readVec7(ct, "K_p", a.k, 0.0, 1e4);
  readVec7(ct, "K_d", a.d, 0.0, 1e3);
  readVec7(ct, "K_e", a.k_e, 0.0, 1e3);
  s.otg_limit_scale = ct.getDouble("otg_limit_scale", s.otg_limit_scale, 0.01, 1.0);
  a.feedforward_goal_velocity = ct.getBool("feedforward_goal_velocity", a.feedforward_goal_velocity);
  a.ik_latency_us = ct.getInt("ik_latency_us", a.ik_latency_us, 0, 1000000);
  a.friction.scale = ct.getDouble("friction_compensation_scale", a.friction.scale, 0.0, 2.0);
  const Config cc = ct.child("cartesian");
  auto& k = s.cartesian;
  k.k_trans = cc.getDouble("k_trans", k.k_trans, 0.0, 1e5);
  k.k_trans_normal = cc.getDouble("k_trans_normal", k.k_trans_normal, 0.0, 1e5);
  k.k_rot = cc.getDouble("k_rot", k.k_rot, 0.0, 1e4);
  k.k_rot_normal = cc.getDouble("k_rot_normal", k.k_rot_normal, 0.0, 1e4);
  k.damping_ratio = cc.getDouble("damping_ratio", k.damping_ratio, 0.0, 10.0);
  k.k_null = cc.getDouble("k_null", k.k_null, 0.0, 1e3);
}

void readSafety(const Config& sf, ctrl::SafetyConfig& sc) {
  sc.force_limit_n = sf.getDouble("force_limit_n", sc.force_limit_n, 1.0, 200.0);
  sc.goal_max_age_s = sf.getDouble("goal_max_age_s", sc.goal_max_age_s, 0.0, 10.0);
  sc.goal_timeout_s = sf.getDouble("goal_timeout_s", sc.goal_timeout_s, 0.0, 60.0);
  sc.max_goal_jump_m = sf.getDouble("max_goal_jump_m", sc.max_goal_jump_m, 0.0, 2.0);
  sc.max_goal_jump_rad = sf.getDouble("max_goal_jump_rad", sc.max_goal_jump_rad, 0.0, 3.2);
  sc.stream_confirm_goals = static_cast<int>(sf.getInt("stream_confirm_goals", sc.stream_confirm_goals, 0, 100000));
  sc.joint_margin_rad = sf.getDouble("joint_margin_rad", sc.joint_margin_rad, 0.0, 0.5);
  sc.max_ik_step_rad = sf.getDouble("max_ik_step_rad", sc.max_ik_step_rad, 0.0, 6.3);
  sc.reapproach_speed_mps = sf.getDouble("reapproach_speed_mps", sc.reapproach_speed_mps, 0.001, 1.0);
  sc.reapproach_rate_radps = sf.getDouble("reapproach_rate_radps", sc.reapproach_rate_radps, 0.001, 3.0);
  sc.max_reflex_recoveries =
      static_cast<int>(sf.getInt("max_reflex_recoveries", sc.max_reflex_recoveries, 0, 1000));
  sc.reflex_quiet_s = sf.getDouble("reflex_quiet_s", sc.reflex_quiet_s, 0.0, 60.0);
  sc.reflex_recovery_timeout_s =
      sf.getDouble("reflex_recovery_timeout_s", sc.reflex_recovery_timeout_s, 0.01, 600.0);
}

void readSweep(const Config& sw, SweepSpec& x) {
  if (sw.has("lines_y_m")) {
    x.lines_y_m.clear();
    for (const Config& y : sw.child("lines_y_m").elements()) x.lines_y_m.push_back(y.asDouble());
    if (x.lines_y_m.empty()) sw.fail("lines_y_m", "needs at least one sweep line");
  }
  auto sx = sw.getVector("x_range_m", 2, {x.x_range_m[0], x.x_range_m[1]});
  if (sx[1] <= sx[0]) sw.fail("x_range_m", "must be increasing");
  x.x_range_m = {sx[0], sx[1]};
  x.pass_duration_s = sw.getDouble("pass_duration_s", x.pass_duration_s, 0.5, 600.0);
  x.force_n = sw.getDouble("force_n", x.force_n, 0.5, 30.0);
  x.frame_hz = sw.getDouble("frame_hz", x.frame_hz, 1.0, 100.0);
  x.approach_height_m = sw.getDouble("approach_height_m", x.approach_height_m, 0.002, 0.1);
  x.volume_spacing_m = sw.getDouble("volume_spacing_m", x.volume_spacing_m, 5e-5, 0.005);
  x.volume_spacing_z_m = sw.getDouble("volume_spacing_z_m", x.volume_spacing_z_m, 0.0, 0.005);
  if (x.volume_spacing_z_m > 0 && x.volume_spacing_z_m < 5e-5) sw.fail("volume_spacing_z_m", "0 (cubic) or >= 5e-5");
  x.slice_sigma_m = sw.getDouble("slice_sigma_m", x.slice_sigma_m, 0.0, 0.005);
  const Config c = sw.child("compression");
  expert::TissueCompression& tc = x.compression;
  tc.enabled = c.getBool("enabled", tc.enabled);
  tc.decay_length_m = c.getDouble("decay_length_m", tc.decay_length_m, 1e-3, 1.0);
  tc.thickness_m = c.getDouble("thickness_m", tc.thickness_m, 5e-3, 1.0);
  tc.max_indentation_m = c.getDouble("max_indentation_m", tc.max_indentation_m, 1e-4, 0.05);
  tc.surface_radius_m = c.getDouble("surface_radius_m", tc.surface_radius_m, 0.002, 0.1);
  // checked whether or not it is switched on (the ranges above leave only max_indentation_m able
  // to fail: below thickness_m, and below L tanh(H/L) where the layer would fold over)
  expert::TissueCompression on = tc;
  on.enabled = true;
  try {
    on.validate();
  } catch (const std::invalid_argument& e) {
    c.fail("max_indentation_m", e.what());
  }
  x.volume_margin_m = sw.getDouble("volume_margin_m", x.volume_margin_m, 0.0, 0.05);
}

void readCalibration(const Config& tp, CalibrationSpec& x) {
  x.views = static_cast<int>(tp.getInt("calibration_views", x.views, 3, 200));
  const Config cr = tp.child("calibration");
  x.width = static_cast<int>(cr.getInt("width", x.width, 160, 4096));
  x.height = static_cast<int>(cr.getInt("height", x.height, 120, 4096));
  x.min_detections = static_cast<int>(cr.getInt("min_detections", x.min_detections, 3, 10000));
  const Config ce = tp.child("calibration_error");
  x.sTr_error_mm = ce.getDouble("sTr_mm", x.sTr_error_mm, 0.0, 100.0);
  x.sTr_error_deg = ce.getDouble("sTr_deg", x.sTr_error_deg, 0.0, 45.0);
  x.fTu_error_mm = ce.getDouble("fTu_mm", x.fTu_error_mm, 0.0, 100.0);
  x.fTu_error_deg = ce.getDouble("fTu_deg", x.fTu_error_deg, 0.0, 45.0);
}

Eigen::Vector3d readVec3(const Config& c, const char* key, const Eigen::Vector3d& def, double lo, double hi) {
  auto v = c.getVector(key, 3, {def[0], def[1], def[2]});
  for (int i = 0; i < 3; ++i)
    if (v[i] < lo || v[i] > hi) c.fail(key, "element " + std::to_string(i) + " = " + std::to_string(v[i]) + " is out of range");
  return Eigen::Vector3d(v[0], v[1], v[2]);
}

void readPatient(const Config& tp, PatientModelSpec& x) {
  x.cloud_frames = static_cast<int>(tp.getInt("cloud_frames", x.cloud_frames, 1, 100));
  const Config pm = tp.child("patient_model");
  x.crop_below_m = readVec3(pm, "crop_below_m", x.crop_below_m, 0.0, 2.0);
  x.crop_above_m = readVec3(pm, "crop_above_m", x.crop_above_m, 0.0, 2.0);
  x.capture_clearance_m = pm.getDouble("capture_clearance_m", x.capture_clearance_m, 0.0, 1.0);
  x.capture_height_m = pm.getDouble("capture_height_m", x.capture_height_m, 0.0, 1.0);
  x.voxel_size_m = pm.getDouble("voxel_size_m", x.voxel_size_m, 2e-4, 0.05);
  x.fixture_neighbors = static_cast<int>(pm.getInt("fixture_neighbors", x.fixture_neighbors, 3, 1000));
  x.fixture_search_radius_m = pm.getDouble("fixture_search_radius_m", x.fixture_search_radius_m, 1e-3, 0.1);
}

void readLink(const Config& tp, LinkSpec& x) {
  if (tp.has("delay_s")) x.delay_e2f_s = x.delay_f2e_s = tp.getDouble("delay_s", x.delay_e2f_s, 0.0, 10.0);
  x.delay_e2f_s = tp.getDouble("delay_e2f_s", x.delay_e2f_s, 0.0, 10.0);  // per direction, over delay_s
  x.delay_f2e_s = tp.getDouble("delay_f2e_s", x.delay_f2e_s, 0.0, 10.0);
  x.jitter_s = tp.getDouble("jitter_s", x.jitter_s, 0.0, 1.0);
  x.loss = tp.getDouble("loss", x.loss, 0.0, 0.9);
  x.burst = tp.getDouble("burst", x.burst, 1.0, 1000.0);
  x.freshness_margin_s = tp.getDouble("freshness_margin_s", x.freshness_margin_s, 0.0, 10.0);
  const Config f = tp.child("faults");
  x.outage_rate_hz = f.getDouble("outage_rate_hz", x.outage_rate_hz, 0.0, 10.0);
  x.outage_min_s = f.getDouble("outage_min_s", x.outage_min_s, 0.0, 60.0);
  x.outage_max_s = f.getDouble("outage_max_s", x.outage_max_s, x.outage_min_s, 600.0);
  x.spike_rate_hz = f.getDouble("spike_rate_hz", x.spike_rate_hz, 0.0, 10.0);
  x.spike_duration_s = f.getDouble("spike_duration_s", x.spike_duration_s, 0.0, 60.0);
  x.spike_delay_s = f.getDouble("spike_delay_s", x.spike_delay_s, 0.0, 10.0);
  x.reorder = f.getBool("reorder", x.reorder);
}

void readExpert(const Config& tp, TeleopSpec& t) {
  const Config r = tp.child("rates");
  ExpertSpec& e = t.expert;
  e.haptic_hz = r.getDouble("haptic_hz", e.haptic_hz, 100.0, 1000.0);
  e.goal_hz = r.getDouble("goal_hz", e.goal_hz, 1.0, 1000.0);
  e.console_hz = r.getDouble("console_hz", e.console_hz, 0.1, 60.0);
  e.operator_hz = r.getDouble("operator_hz", e.operator_hz, 1.0, 1000.0);
  t.streams.state_hz = r.getDouble("state_hz", t.streams.state_hz, 1.0, 1000.0);
  t.streams.live_us_hz = r.getDouble("live_us_hz", t.streams.live_us_hz, 0.0, 100.0);
  t.streams.rgb_hz = r.getDouble("rgb_hz", t.streams.rgb_hz, 0.0, 30.0);
  const Config con = tp.child("console");
  e.console_width = static_cast<int>(con.getInt("width", e.console_width, 320, 3840));
  e.console_height = static_cast<int>(con.getInt("height", e.console_height, 180, 2160));
  e.console_png_every = static_cast<int>(tp.getInt("console_png_every", e.console_png_every, 0, 100000));
  e.align_time_s = tp.getDouble("align_time_s", e.align_time_s, 0.0, 60.0);
  e.press_depth_m = tp.getDouble("press_depth_m", e.press_depth_m, 0.0, 0.03);
}

void readTeleop(const Config& c, Scenario& s) {
  if (!c.has("teleop")) return;
  const Config tp = c.child("teleop");
  TeleopSpec& t = s.teleop;
  t.enabled = true;
  t.mode = tp.getEnum("mode", t.mode, {"vhmmt", "mmt"});
  t.duration_s = tp.getDouble("duration_s", t.duration_s, 0.1, 36000.0);
  readLink(tp, t.link);
  readSweep(tp.child("sweep"), t.sweep);
  readCalibration(tp, t.calibration);
  readPatient(tp, t.patient);
  readExpert(tp, t);
  if (c.has("operator")) {
    // the file's own nodes keep their lines for the operator room's errors; a tree edited in
    // memory is copied (its owner may edit it again)
    t.operator_lines = c.filePositions();
    t.operator_node = t.operator_lines ? c.opaque("operator") : YAML::Clone(c.opaque("operator"));
    if (!t.operator_node.IsMap()) c.fail("operator", "must be a map");
    const YAML::Node type = static_cast<const YAML::Node&>(t.operator_node)["type"];
    if (type && !type.IsScalar()) c.fail("operator.type", "must be a string");
    if (type) t.operator_type = type.as<std::string>();
  }
  if (t.operator_type == "scripted") {
    t.operator_waypoints = readWaypoints(tp.child("operator_waypoints", true), false);
    if (t.operator_waypoints.empty()) tp.fail("operator_waypoints", "needs at least one waypoint");
  }
  if (t.expert.goal_hz > t.expert.haptic_hz) tp.fail("rates.goal_hz", "faster than the haptic loop (haptic_hz)");
}

void readOutput(const Config& o, OutputSpec& x) {
  x.frames = o.getBool("frames", x.frames);
  x.video = o.getBool("video", x.video);
  x.lcm_log = o.getBool("lcm_log", x.lcm_log);
  x.state_csv = o.getBool("state_csv", x.state_csv);
  x.camera_width = static_cast<int>(o.getInt("camera_width", x.camera_width, 16, 1280));
  x.camera_height = static_cast<int>(o.getInt("camera_height", x.camera_height, 16, 960));
  x.operator_trace_hz = o.getDouble("operator_trace_hz", x.operator_trace_hz, 0.0, 1000.0);
  x.preview_eval_hz = o.getDouble("preview_eval_hz", x.preview_eval_hz, 0.0, 1000.0);
}

// the B-mode model's user settings (the rest of sim::UltrasoundConfig stays at its defaults)
void readUltrasound(const Config& u, sim::UltrasoundConfig& x) {
  x.lateral_px = static_cast<int>(u.getInt("lateral_px", x.lateral_px, 16, 2048));
  x.axial_px = static_cast<int>(u.getInt("axial_px", x.axial_px, 16, 4096));
  x.depth_m = u.getDouble("depth_m", x.depth_m, 0.005, 0.3);
  x.center_frequency_hz = u.getDouble("center_frequency_hz", x.center_frequency_hz, 1e6, 30e6);
  x.gain_db = u.getDouble("gain_db", x.gain_db, -80.0, 40.0);
  x.dynamic_range_db = u.getDouble("dynamic_range_db", x.dynamic_range_db, 10.0, 120.0);
  x.tgc_compensation = u.getDouble("tgc_compensation", x.tgc_compensation, 0.0, 2.0);
  if (u.has("tgc_slider_db")) {
    x.tgc_slider_db.clear();
    for (const Config& e : u.child("tgc_slider_db").elements()) x.tgc_slider_db.push_back(e.asDouble());
    for (double v : x.tgc_slider_db)
      if (!(std::abs(v) <= 60.0)) u.fail("tgc_slider_db", "each slider must be within +-60 dB (got " + std::to_string(v) + ")");
  }
  x.tgc_max_db = u.getDouble("tgc_max_db", x.tgc_max_db, 0.0, 150.0);
  x.electronic_noise = u.getBool("electronic_noise", x.electronic_noise);
  x.noise_floor_db = u.getDouble("noise_floor_db", x.noise_floor_db, -200.0, 0.0);
  x.elevation_profile = u.getBool("elevation_profile", x.elevation_profile);
  x.focal_gain = u.getBool("focal_gain", x.focal_gain);
  x.reverberation = u.getBool("reverberation", x.reverberation);
  x.edge_shadow = u.getBool("edge_shadow", x.edge_shadow);
  x.lattice_spacing_m = u.getDouble("lattice_spacing_m", x.lattice_spacing_m, 1e-4, 1e-3);
  x.speckle_seed = static_cast<uint32_t>(u.getInt("speckle_seed", x.speckle_seed, 0, UINT32_MAX));
}

Scenario read(const Config& c, const std::string& source) {
  Scenario s;
  s.source = source;
  s.name = c.getString("name", s.name);
  s.duration_s = c.getDouble("duration_s", s.duration_s, 0.001, 36000.0);
  s.seed = static_cast<uint64_t>(c.getInt("seed", static_cast<int64_t>(s.seed), 0, INT64_MAX));
  s.setup_seed = c.getInt("setup_seed", s.setup_seed, -1, INT64_MAX);
  const Config models = c.child("models");
  s.urdf_path = models.getPath("urdf", s.urdf_path);
  s.phantom_path = models.getPath("phantom", s.phantom_path);
  readRates(c.child("rates"), s.rates);
  readRobot(c, s);
  readController(c.child("controller"), s);
  readSafety(c.child("safety"), s.safety);
  const Config g = c.child("goal");
  g.getEnum("type", "probe_waypoints", {"probe_waypoints"});
  s.force_gain_m_per_ns = g.getDouble("force_gain_m_per_ns", s.force_gain_m_per_ns, 0.0, 0.01);
  s.max_press_depth_m = g.getDouble("max_press_depth_m", s.max_press_depth_m, -1.0, 0.2);
  if (s.max_press_depth_m < 0 && s.max_press_depth_m != -1.0)
    g.fail("max_press_depth_m", "must be -1 (no cap but the motion guard's) or in [0, 0.2]");
  const bool need_waypoints = !c.has("teleop");
  s.waypoints = readWaypoints(g.child("waypoints", need_waypoints), true);
  if (s.waypoints.empty() && need_waypoints) g.fail("waypoints", "needs at least one waypoint");
  readTeleop(c, s);
  readOutput(c.child("output"), s.output);
  readUltrasound(c.child("ultrasound"), s.ultrasound);
  c.finish();
  return s;
}

}  // namespace

Scenario loadScenario(const std::string& path) { return read(Config::load(path), path); }

Scenario parseScenario(const std::string& text, const std::string& name) {
  return read(Config::parse(text, name), name);
}

Scenario parseScenario(const YAML::Node& root, const std::string& name) {
  return read(Config::fromYaml(root, name), name);
}

}  // namespace vhmmt::chain
