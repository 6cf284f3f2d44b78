// One spec: every default has one home (the field initialisers in chain/spec.hpp). An empty
// scenario equals default-constructed structs, and scenarios/README.md states the same defaults.
#include <gtest/gtest.h>

#include <fstream>
#include <functional>
#include <map>
#include <regex>
#include <sstream>

#include "chain/phases.hpp"
#include "chain/spec.hpp"
#include "comm/config.hpp"

using namespace vhmmt;

namespace {

const char* kMinimal = "goal:\n  waypoints:\n    - {t: 0, xyz: [0, 0, 0.02]}\n";
const char* kMinimalTeleop = "teleop:\n  operator_waypoints:\n    - {t: 0, xyz: [0, 0, 0.02]}\n";

std::string num(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}
std::string list(std::initializer_list<double> v) {
  std::string s;
  for (double x : v) s += (s.empty() ? "" : ", ") + num(x);
  return s;
}

/// README key -> the default as the structs hold it (text as the README writes it).
std::map<std::string, std::string> structDefaults() {
  const chain::Scenario d;
  const chain::TeleopSpec& t = d.teleop;
  const auto& a = d.algorithm1;
  return {
      {"name", "`" + d.name + "`"}, {"duration_s", num(d.duration_s)}, {"seed", num(d.seed)}, {"setup_seed", num(d.setup_seed)},
      {"rates.physics_hz", num(d.rates.physics_hz)}, {"rates.control_hz", num(d.rates.control_hz)},
      {"rates.goal_hz", num(d.rates.goal_hz)}, {"rates.state_log_hz", num(d.rates.state_log_hz)},
      {"rates.ultrasound_hz", num(d.rates.ultrasound_hz)}, {"rates.rgbd_hz", num(d.rates.rgbd_hz)},
      {"rates.video_hz", num(d.rates.video_hz)}, {"robot.friction_scale", num(d.friction_scale)},
      {"robot.limit_rate", d.limit_rate ? "true" : "false"},
      {"controller.type", "`" + d.controller + "`"}, {"controller.K_e", num(a.k_e[0]) + " (all joints)"},
      {"controller.otg_limit_scale", num(d.otg_limit_scale)},
      {"controller.ik_latency_us", num(static_cast<double>(a.ik_latency_us))},
      {"controller.friction_compensation_scale", num(a.friction.scale)},
      {"safety.force_limit_n", num(d.safety.force_limit_n)}, {"safety.goal_max_age_s", num(d.safety.goal_max_age_s)},
      {"safety.goal_timeout_s", num(d.safety.goal_timeout_s)}, {"safety.max_goal_jump_m", num(d.safety.max_goal_jump_m)},
      {"safety.max_goal_jump_rad", num(d.safety.max_goal_jump_rad)},
      {"safety.stream_confirm_goals", num(d.safety.stream_confirm_goals)},
      {"safety.joint_margin_rad", num(d.safety.joint_margin_rad)},
      {"safety.max_ik_step_rad", num(d.safety.max_ik_step_rad)},
      {"safety.reapproach_speed_mps", num(d.safety.reapproach_speed_mps)},
      {"safety.reapproach_rate_radps", num(d.safety.reapproach_rate_radps)},
      {"safety.max_reflex_recoveries", num(d.safety.max_reflex_recoveries)},
      {"safety.reflex_quiet_s", num(d.safety.reflex_quiet_s)},
      {"safety.reflex_recovery_timeout_s", num(d.safety.reflex_recovery_timeout_s)},
      {"goal.force_gain_m_per_ns", num(d.force_gain_m_per_ns)}, {"goal.max_press_depth_m", num(d.max_press_depth_m)},
      {"output.frames", "true"}, {"output.video", "true"}, {"output.lcm_log", "true"}, {"output.state_csv", "true"},
      {"output.operator_trace_hz", num(d.output.operator_trace_hz)},
      {"output.preview_eval_hz", num(d.output.preview_eval_hz)},
      {"teleop.mode", "`" + t.mode + "`"}, {"teleop.duration_s", num(t.duration_s)},
      {"teleop.delay_s", num(t.link.delay_e2f_s)}, {"teleop.delay_e2f_s", num(t.link.delay_e2f_s)},
      {"teleop.delay_f2e_s", num(t.link.delay_f2e_s)}, {"teleop.jitter_s", num(t.link.jitter_s)},
      {"teleop.loss", num(t.link.loss)}, {"teleop.burst", num(t.link.burst)},
      {"teleop.freshness_margin_s", num(t.link.freshness_margin_s)},
      {"teleop.faults.outage_rate_hz", num(t.link.outage_rate_hz)}, {"teleop.faults.outage_min_s", num(t.link.outage_min_s)},
      {"teleop.faults.outage_max_s", num(t.link.outage_max_s)}, {"teleop.faults.spike_rate_hz", num(t.link.spike_rate_hz)},
      {"teleop.faults.spike_duration_s", num(t.link.spike_duration_s)},
      {"teleop.faults.spike_delay_s", num(t.link.spike_delay_s)},
      {"teleop.faults.reorder", t.link.reorder ? "true" : "false"},
      {"teleop.sweep.lines_y_m", list({t.sweep.lines_y_m[0], t.sweep.lines_y_m[1]})},
      {"teleop.sweep.x_range_m", list({t.sweep.x_range_m[0], t.sweep.x_range_m[1]})},
      {"teleop.sweep.pass_duration_s", num(t.sweep.pass_duration_s)}, {"teleop.sweep.force_n", num(t.sweep.force_n)},
      {"teleop.sweep.frame_hz", num(t.sweep.frame_hz)}, {"teleop.sweep.approach_height_m", num(t.sweep.approach_height_m)},
      {"teleop.sweep.volume_spacing_m", num(t.sweep.volume_spacing_m)},
      {"teleop.sweep.volume_margin_m", num(t.sweep.volume_margin_m)},
      {"teleop.sweep.volume_spacing_z_m", num(t.sweep.volume_spacing_z_m)},
      {"teleop.sweep.slice_sigma_m", num(t.sweep.slice_sigma_m)},
      {"teleop.sweep.compression.enabled", t.sweep.compression.enabled ? "true" : "false"},
      {"teleop.sweep.compression.decay_length_m", num(t.sweep.compression.decay_length_m)},
      {"teleop.sweep.compression.thickness_m", num(t.sweep.compression.thickness_m)},
      {"teleop.sweep.compression.max_indentation_m", num(t.sweep.compression.max_indentation_m)},
      {"teleop.sweep.compression.surface_radius_m", num(t.sweep.compression.surface_radius_m)},
      {"teleop.calibration_views", num(t.calibration.views)}, {"teleop.calibration.width", num(t.calibration.width)},
      {"teleop.calibration.height", num(t.calibration.height)},
      {"teleop.calibration.min_detections", num(t.calibration.min_detections)},
      {"teleop.calibration_error.sTr_mm", num(t.calibration.sTr_error_mm)},
      {"teleop.cloud_frames", num(t.patient.cloud_frames)},
      {"teleop.patient_model.crop_below_m", list({t.patient.crop_below_m[0], t.patient.crop_below_m[1], t.patient.crop_below_m[2]})},
      {"teleop.patient_model.crop_above_m", list({t.patient.crop_above_m[0], t.patient.crop_above_m[1], t.patient.crop_above_m[2]})},
      {"teleop.patient_model.capture_clearance_m", num(t.patient.capture_clearance_m)},
      {"teleop.patient_model.capture_height_m", num(t.patient.capture_height_m)},
      {"teleop.patient_model.voxel_size_m", num(t.patient.voxel_size_m)},
      {"teleop.patient_model.fixture_neighbors", num(t.patient.fixture_neighbors)},
      {"teleop.patient_model.fixture_search_radius_m", num(t.patient.fixture_search_radius_m)},
      {"teleop.rates.haptic_hz", num(t.expert.haptic_hz)}, {"teleop.rates.goal_hz", num(t.expert.goal_hz)},
      {"teleop.rates.console_hz", num(t.expert.console_hz)}, {"teleop.rates.operator_hz", num(t.expert.operator_hz)},
      {"teleop.rates.state_hz", num(t.streams.state_hz)}, {"teleop.rates.live_us_hz", num(t.streams.live_us_hz)},
      {"teleop.rates.rgb_hz", num(t.streams.rgb_hz)}, {"teleop.console.width", num(t.expert.console_width)},
      {"teleop.console.height", num(t.expert.console_height)},
      {"teleop.console_png_every", num(t.expert.console_png_every)},
      {"teleop.align_time_s", num(t.expert.align_time_s)}, {"teleop.press_depth_m", num(t.expert.press_depth_m)},
      {"operator.type", "`" + t.operator_type + "`"},
      {"ultrasound.depth_m", num(d.ultrasound.depth_m)},
      {"ultrasound.center_frequency_hz", num(d.ultrasound.center_frequency_hz)},
      {"ultrasound.gain_db", num(d.ultrasound.gain_db)},
      {"ultrasound.dynamic_range_db", num(d.ultrasound.dynamic_range_db)},
      {"ultrasound.tgc_compensation", num(d.ultrasound.tgc_compensation)},
      {"ultrasound.tgc_slider_db", d.ultrasound.tgc_slider_db.empty() ? "none" : "?"},
      {"ultrasound.tgc_max_db", num(d.ultrasound.tgc_max_db)},
      {"ultrasound.electronic_noise", d.ultrasound.electronic_noise ? "true" : "false"},
      {"ultrasound.noise_floor_db", num(d.ultrasound.noise_floor_db)},
      {"ultrasound.elevation_profile", d.ultrasound.elevation_profile ? "true" : "false"},
      {"ultrasound.focal_gain", d.ultrasound.focal_gain ? "true" : "false"},
      {"ultrasound.reverberation", d.ultrasound.reverberation ? "true" : "false"},
      {"ultrasound.edge_shadow", d.ultrasound.edge_shadow ? "true" : "false"},
      {"ultrasound.lattice_spacing_m", num(d.ultrasound.lattice_spacing_m)},
      {"ultrasound.speckle_seed", std::to_string(d.ultrasound.speckle_seed)},
  };
}

/// "8.0" and "8", "0.10" and "0.1" are the same default: numbers compare as numbers.
std::string normalised(const std::string& text) {
  std::stringstream in(text);
  std::string tok, out;
  while (std::getline(in, tok, ',')) {
    tok.erase(0, tok.find_first_not_of(' '));
    char* end = nullptr;
    const double v = std::strtod(tok.c_str(), &end);
    out += (out.empty() ? "" : ", ") + ((end && *end == '\0' && !tok.empty()) ? num(v) : tok);
  }
  return out;
}

}  // namespace

TEST(Spec, AnEmptyScenarioEqualsTheDefaultStructs) {
  const chain::Scenario d;
  const chain::Scenario s = chain::parseScenario(kMinimal, "minimal.yaml");
  EXPECT_EQ(s.name, d.name);
  EXPECT_EQ(s.duration_s, d.duration_s);
  EXPECT_EQ(s.seed, d.seed);
  EXPECT_EQ(s.rates.goal_hz, d.rates.goal_hz);
  EXPECT_EQ(s.rates.state_log_hz, d.rates.state_log_hz);
  EXPECT_EQ(s.otg_limit_scale, d.otg_limit_scale);
  EXPECT_EQ(s.algorithm1.k, d.algorithm1.k);
  EXPECT_EQ(s.algorithm1.d, d.algorithm1.d);
  EXPECT_EQ(s.algorithm1.k_e, d.algorithm1.k_e);
  EXPECT_EQ(s.algorithm1.ik_latency_us, d.algorithm1.ik_latency_us);
  EXPECT_EQ(s.algorithm1.friction.scale, d.algorithm1.friction.scale);
  EXPECT_EQ(s.cartesian.k_trans, d.cartesian.k_trans);
  EXPECT_EQ(s.safety.force_limit_n, d.safety.force_limit_n);
  EXPECT_EQ(s.safety.goal_max_age_s, d.safety.goal_max_age_s);
  EXPECT_EQ(s.force_gain_m_per_ns, d.force_gain_m_per_ns);
  EXPECT_EQ(s.output.camera_width, d.output.camera_width);
  EXPECT_FALSE(s.teleop.enabled);
  // the OTG limits the follower builds come from otg_limit_scale, not from a loader constant
  EXPECT_DOUBLE_EQ(s.algorithm1Config().otg_limits.v_max[0], d.otg_limit_scale * 2.175);
}

TEST(Spec, AnEmptyTeleopSectionEqualsTheDefaultTeleopSpec) {
  const chain::TeleopSpec d;
  const chain::TeleopSpec t = chain::parseScenario(kMinimalTeleop, "teleop.yaml").teleop;
  EXPECT_TRUE(t.enabled);
  EXPECT_EQ(t.mode, d.mode);
  EXPECT_EQ(t.link.delay_e2f_s, d.link.delay_e2f_s);
  EXPECT_EQ(t.link.delay_f2e_s, d.link.delay_f2e_s);
  EXPECT_EQ(t.link.freshness_margin_s, d.link.freshness_margin_s);
  EXPECT_EQ(t.sweep.lines_y_m, d.sweep.lines_y_m);
  EXPECT_EQ(t.sweep.x_range_m, d.sweep.x_range_m);
  EXPECT_EQ(t.calibration.views, d.calibration.views);
  EXPECT_EQ(t.calibration.width, d.calibration.width);
  EXPECT_EQ(t.patient.crop_below_m, d.patient.crop_below_m);
  EXPECT_EQ(t.patient.fixture_neighbors, d.patient.fixture_neighbors);
  EXPECT_EQ(t.expert.goal_hz, d.expert.goal_hz);
  EXPECT_EQ(t.expert.operator_hz, d.expert.operator_hz);
  EXPECT_EQ(t.streams.live_us_hz, d.streams.live_us_hz);
  EXPECT_EQ(t.operator_type, "scripted");
}

TEST(Spec, TheReadmeTableStatesTheStructDefaults) {
  std::ifstream f("scenarios/README.md");
  ASSERT_TRUE(f) << "run from the source root";
  const auto want = structDefaults();
  const std::regex row(R"(^\| `([a-zA-Z0-9_.]+)` \| ([^|]+) \|)");
  std::map<std::string, std::string> seen;
  std::string line;
  while (std::getline(f, line)) {
    std::smatch m;
    if (!std::regex_search(line, m, row)) continue;
    std::string def = m[2].str();
    def.erase(def.find_last_not_of(' ') + 1);
    seen[m[1].str()] = def;
  }
  for (const auto& [key, value] : want) {
    ASSERT_TRUE(seen.count(key)) << "scenarios/README.md has no row for `" << key << "`";
    EXPECT_EQ(normalised(seen.at(key)), normalised(value)) << "scenarios/README.md default of `" << key << "`";
  }
}

TEST(Spec, FreshnessIsDerivedFromTheLinkInOnePlace) {
  chain::LinkSpec l;
  l.delay_e2f_s = 1.0;
  l.delay_f2e_s = 0.25;
  l.jitter_s = 0.02;
  l.freshness_margin_s = 0.1;
  const comm::FreshnessLimits f = chain::freshness(l, comm::Direction::E2F);
  EXPECT_EQ(f.expected_delay_us, 1000000);
  EXPECT_EQ(f.max_age_us, 160000);
  const comm::FreshnessLimits b = chain::freshness(l, comm::Direction::F2E);
  EXPECT_EQ(b.expected_delay_us, 250000);
  EXPECT_EQ(b.max_age_us, 160000);
  EXPECT_THROW(chain::freshness(l, comm::Direction::Any), std::invalid_argument);
}

// teleop.delay_s sets both directions; delay_e2f_s / delay_f2e_s override one each, and the
// link's delay lines take them
TEST(Spec, EachDirectionCanHaveItsOwnDelay) {
  const auto link = [](const std::string& teleop) {
    const std::string t = "teleop: {operator_waypoints: [{t: 0, xyz: [0, 0, 0.02]}], " + teleop + "}\n";
    return chain::parseScenario(std::string(kMinimal) + t, "d.yaml").teleop.link;
  };
  const chain::LinkSpec both = link("delay_s: 0.8");
  EXPECT_EQ(both.delay_e2f_s, 0.8);
  EXPECT_EQ(both.delay_f2e_s, 0.8);
  const chain::LinkSpec one = link("delay_s: 0.8, delay_f2e_s: 0.2");
  EXPECT_EQ(one.delay_e2f_s, 0.8);
  EXPECT_EQ(one.delay_f2e_s, 0.2);
  EXPECT_EQ(chain::roundTrip(one), 1.0);
  const comm::LinkConfig c = chain::linkConfig(one);
  EXPECT_EQ(c.e2f.delay_us, 800000);
  EXPECT_EQ(c.f2e.delay_us, 200000);
  const chain::LinkSpec dflt = link("delay_e2f_s: 0.1");
  EXPECT_EQ(dflt.delay_e2f_s, 0.1);
  EXPECT_EQ(dflt.delay_f2e_s, chain::LinkSpec().delay_f2e_s);
  EXPECT_THROW(link("delay_f2e_s: -1"), ConfigError);
}

TEST(Spec, RatesTheSchedulerCannotHonourAreRejected) {
  const std::string bad = std::string(kMinimal) + "rates: {control_hz: 500, goal_hz: 800}\n";
  try {
    chain::parseScenario(bad, "fast.yaml");
    FAIL() << "accepted a goal rate above the control rate";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("goal_hz"), std::string::npos) << e.what();
  }
}

TEST(Spec, TheStiffnessOverrideHasThePhantomFilesRange) {
  // 0.5 N/m used to be accepted here while a phantom file requires >= 10 N/m
  try {
    chain::parseScenario(std::string(kMinimal) + "phantom: {contact_stiffness_n_per_m: 0.5}\n", "soft.yaml");
    FAIL() << "accepted 0.5 N/m";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("contact_stiffness_n_per_m"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(chain::parseScenario(std::string(kMinimal) + "phantom: {contact_stiffness_n_per_m: 0}\n", "file.yaml"));
  EXPECT_NO_THROW(chain::parseScenario(std::string(kMinimal) + "phantom: {contact_stiffness_n_per_m: 10}\n", "ok.yaml"));
}

TEST(Spec, AControlRateTooLowForTheControllerIsRejected) {
  // 125 Hz used to be accepted: Algorithm 1's default gains were unstable there (0.3 m RMS)
  for (const char* hz : {"125", "199"}) {
    try {
      chain::parseScenario(std::string(kMinimal) + "rates: {control_hz: " + hz + ", goal_hz: 100}\n", "slow.yaml");
      FAIL() << "accepted control_hz " << hz;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("control_hz"), std::string::npos) << e.what();
    }
  }
  EXPECT_NO_THROW(chain::parseScenario(std::string(kMinimal) + "rates: {control_hz: 200, goal_hz: 100}\n", "ok.yaml"));
}

TEST(Spec, AnEmptySweepLineListIsAnErrorNotAnOutOfBoundsRead) {
  const std::string bad = std::string(kMinimalTeleop) + "  sweep: {lines_y_m: []}\n";
  try {
    chain::parseScenario(bad, "lines.yaml");
    FAIL() << "accepted an empty sweep";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("lines_y_m"), std::string::npos) << e.what();
  }
}

TEST(Spec, TheCompressionModelIsReadAndAnImpossibleOneIsRejected) {
  const chain::SweepSpec sw = chain::parseScenario(std::string(kMinimalTeleop) +
                                                       "  sweep: {volume_spacing_z_m: 0.0001, compression: {enabled: true, "
                                                       "decay_length_m: 0.02, surface_radius_m: 0.015}}\n",
                                                   "c.yaml")
                                  .teleop.sweep;
  EXPECT_TRUE(sw.compression.enabled);
  EXPECT_DOUBLE_EQ(sw.compression.decay_length_m, 0.02);
  EXPECT_DOUBLE_EQ(sw.compression.surface_radius_m, 0.015);
  EXPECT_DOUBLE_EQ(sw.volume_spacing_z_m, 0.0001);
  for (const char* bad : {"compression: {thickness_m: 0.01, max_indentation_m: 0.02}", "volume_spacing_z_m: 0.00001"}) {
    try {
      chain::parseScenario(std::string(kMinimalTeleop) + "  sweep: {" + bad + "}\n", "bad.yaml");
      ADD_FAILURE() << "accepted " << bad;
    } catch (const ConfigError& e) {
      const std::string key = std::string(bad).find("max_") != std::string::npos ? "max_indentation_m" : "volume_spacing_z_m";
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  }
}

TEST(Spec, AStartConfigurationOutsideTheJointLimitsIsRejectedAtLoad) {
  const std::string bad = std::string(kMinimal) + "robot: {initial_q: [0, 0, 0, 0.5, 0, 1.5708, -0.7854]}\n";
  try {
    chain::parseScenario(bad, "q.yaml");
    FAIL() << "accepted joint 4 at +0.5 rad (limit -0.0698)";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("initial_q"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("joint4"), std::string::npos) << e.what();
  }
}

TEST(Spec, LinkFaultsReachTheDelayLines) {
  const std::string y = std::string(kMinimalTeleop) +
                        "  faults: {outage_rate_hz: 0.1, outage_max_s: 3, spike_rate_hz: 0.5, spike_delay_s: 0.3}\n";
  const chain::LinkSpec l = chain::parseScenario(y, "faults.yaml").teleop.link;
  const comm::LinkConfig lc = chain::linkConfig(l);
  EXPECT_EQ(lc.e2f.outage_rate_hz, 0.1);
  EXPECT_EQ(lc.f2e.outage_max_s, 3.0);
  EXPECT_EQ(lc.e2f.spike_rate_hz, 0.5);
  EXPECT_EQ(lc.f2e.spike_delay_us, 300000);
}

TEST(Spec, TheUltrasoundModelIsReadAndEveryPhaseThatImagesDependsOnIt) {
  const chain::Scenario d = chain::parseScenario(kMinimal, "d.yaml");
  const chain::Scenario s = chain::parseScenario(
      std::string(kMinimal) +
          "ultrasound: {lateral_px: 128, axial_px: 192, depth_m: 0.04, reverberation: false, tgc_slider_db: [0, 6, 12],"
          " lattice_spacing_m: 0.0003, speckle_seed: 7}\n",
      "us.yaml");
  EXPECT_EQ(s.ultrasound.lateral_px, 128);
  EXPECT_EQ(s.ultrasound.axial_px, 192);
  EXPECT_DOUBLE_EQ(s.ultrasound.depth_m, 0.04);
  EXPECT_FALSE(s.ultrasound.reverberation);
  EXPECT_TRUE(s.ultrasound.edge_shadow);  // untouched keys keep the model's defaults
  EXPECT_EQ(s.ultrasound.tgc_slider_db, (std::vector<double>{0, 6, 12}));
  EXPECT_DOUBLE_EQ(s.ultrasound.lattice_spacing_m, 3e-4);
  EXPECT_EQ(s.ultrasound.speckle_seed, 7u);
  EXPECT_EQ(d.ultrasound.lateral_px, sim::UltrasoundConfig{}.lateral_px);
  // each setting changes the phases' cache keys (a cached sweep of another probe is never reused)
  for (const char* one : {"lateral_px: 128", "depth_m: 0.04", "gain_db: -10", "tgc_slider_db: [3]",
                          "electronic_noise: false", "elevation_profile: false", "lattice_spacing_m: 0.0003",
                          "speckle_seed: 7", "center_frequency_hz: 7e6", "axial_px: 192", "dynamic_range_db: 60",
                          "tgc_compensation: 0.5", "noise_floor_db: -60", "focal_gain: false", "reverberation: false",
                          "edge_shadow: false", "tgc_max_db: 40"}) {
    const chain::Scenario v = chain::parseScenario(std::string(kMinimal) + "ultrasound: {" + one + "}\n", "v.yaml");
    EXPECT_NE(chain::phaseKey("sweep", v, ""), chain::phaseKey("sweep", d, "")) << one;
  }
  for (const char* bad : {"lateral_px: 4", "depth_m: -0.01", "tgc_slider_db: [0, 90]", "lattice_spacing_m: 0.00001",
                          "reverb: false"}) {
    try {
      chain::parseScenario(std::string(kMinimal) + "ultrasound: {" + bad + "}\n", "bad_us.yaml");
      ADD_FAILURE() << "accepted " << bad;
    } catch (const ConfigError& e) {
      const std::string key = std::string(bad).substr(0, std::string(bad).find(':'));
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("bad_us.yaml"), std::string::npos) << e.what();
    }
  }
}
