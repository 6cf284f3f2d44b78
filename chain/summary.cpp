#include "chain/summary.hpp"

#include <cmath>
#include <filesystem>

#include "chain/output.hpp"

namespace vhmmt::chain {

namespace {

nlohmann::json safetyJson(const ctrl::SafetyCounters& sc) {
  return {{"goals_received", sc.goals_received}, {"goals_accepted", sc.goals_accepted},
          {"rejected_invalid", sc.rejected_invalid}, {"rejected_stale", sc.rejected_stale},
          {"rejected_jump", sc.rejected_jump}, {"rejected_ik", sc.rejected_ik},
          {"watchdog_holds", sc.watchdog_holds}, {"velocity_clips", sc.velocity_clips},
          {"joint_margin_clips", sc.joint_margin_clips}, {"torque_clips", sc.torque_clips},
          {"torque_rate_clips", sc.torque_rate_clips}, {"force_limit_cycles", sc.force_limit_cycles},
          {"nonfinite_commands", sc.nonfinite_commands}, {"rejected_guard", sc.rejected_guard},
          {"force_cap_cycles", sc.force_cap_cycles}, {"approach_brake_cycles", sc.approach_brake_cycles},
          {"reapproaches", sc.reapproaches}, {"tracking_reapproaches", sc.tracking_reapproaches},
          {"reflex_recoveries", sc.reflex_recoveries},
          {"goals_dropped_recovering", sc.goals_dropped_recovering},
          {"rejected_ik_branch", sc.rejected_ik_branch}, {"goals_rejected", sc.goalsRejected()}};
}

// a figure, or null where it was not measured (NaN)
nlohmann::json orNull(double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v); }

// tracking of the scripted waypoints: measured by a lockstep waypoint run only (a teleop run
// tracks the commanded pose instead: command_tracking_rms_m), null otherwise
void putFollower(nlohmann::json& j, const FollowerFigures& f, bool waypoint_run) {
  j["max_contact_force_n"] = f.max_contact_force_n;
  j["max_normal_force_n"] = f.max_normal_force_n;
  j["mean_press_force_n"] = f.mean_press_force_n;
  j["max_indentation_m"] = f.max_indentation_m;
  auto w = [&](double v) { return waypoint_run ? nlohmann::json(v) : nlohmann::json(nullptr); };
  j["tracking_rms_m"] = w(f.tracking_rms_m);
  j["tracking_rms_free_m"] = w(f.tracking_rms_free_m);
  j["tracking_max_m"] = w(f.tracking_max_m);
  j["final_error_m"] = w(f.final_error_m);
  j["tracking_rms_tangential_m"] = w(f.tracking_rms_tangential_m);
  j["final_drift_m"] = w(f.final_drift_m);
  j["ik_failures"] = f.safety.rejected_ik;
  j["torque_clipped_cycles"] = f.torque_clipped_cycles;
  j["control_cycles"] = f.control_cycles;
  j["ultrasound_frames"] = f.ultrasound_frames;
  j["rgbd_frames"] = f.rgbd_frames;
  j["safety"] = safetyJson(f.safety);
  j["safety"]["link_goal_rejections"] = f.goal_rejections;
  j["reflex"] = f.reflex;
  j["recovered_reflexes"] = nlohmann::json::array();
  for (const RecoveredReflex& r : f.recovered_reflexes)
    j["recovered_reflexes"].push_back(
        {{"t_s", r.t_s}, {"cause", r.cause}, {"force_n", r.force_n}, {"force_limit_n", r.force_limit_n}});
}

void putTeleop(nlohmann::json& j, const TeleopFigures& t, const LinkFigures& l) {
  j["mode"] = t.mode;
  // means over nothing measured are NaN, null here (a study averaging cases would count a 0)
  j["preview_ncc_mean"] = orNull(t.preview_ncc_mean);
  j["preview_ncc_raw_mean"] = orNull(t.preview_ncc_raw_mean);
  j["preview_coverage_mean"] = orNull(t.preview_coverage_mean);
  j["preview_ncc_samples"] = t.preview_ncc_samples;
  j["calibration_error_mm"] = t.calibration_error_mm;
  j["calibration_error_deg"] = t.calibration_error_deg;
  j["handeye_error_mm"] = t.handeye_error_mm;
  j["handeye_error_deg"] = t.handeye_error_deg;
  j["calibration_markers_used"] = t.calibration_markers_used;
  j["haptic_force_max_n"] = t.haptic_force_max_n;
  j["command_tracking_rms_m"] = orNull(t.command_tracking_rms_m);
  j["goals_sent"] = t.goals_sent;
  uint64_t rejected = 0;
  for (const auto& kv : j["safety"]["link_goal_rejections"].items()) rejected += kv.value().get<uint64_t>();
  j["goals_rejected"] = rejected;  ///< by the follower's link validator, all reasons
  j["console_frames"] = t.console_frames;
  j["sweep_frames"] = t.sweep_frames;
  j["cloud_points"] = t.cloud_points;
  j["fsm_state_at_end"] = t.fsm_state_at_end;
  j["teleop_duration_s"] = t.teleop_duration_s;
  j["wall_to_teleop_s"] = t.wall_to_teleop_s;
  j["phases_cached"] = t.phases_cached;
  j["phase_wall_s"] = t.phase_wall_s;
  const expert::TissueCompression& c = t.sweep_compression;
  j["sweep_volume"] = {{"spacing_m", t.sweep_volume_spacing_m},
                       {"spacing_z_m", t.sweep_volume_spacing_z_m},
                       {"margin_m", t.sweep_volume_margin_m},
                       {"slice_sigma_m", t.sweep_volume_slice_sigma_m},
                       {"compression",
                        {{"enabled", c.enabled},
                         {"decay_length_m", c.decay_length_m},
                         {"thickness_m", c.thickness_m},
                         {"max_indentation_m", c.max_indentation_m},
                         {"surface_radius_m", c.surface_radius_m}}}};
  j["link"] = {{"delay_e2f_mean_s", orNull(l.delay_e2f_mean_s)}, {"delay_f2e_mean_s", orNull(l.delay_f2e_mean_s)},
               {"delay_e2f_max_s", orNull(l.delay_e2f_max_s)}, {"delay_f2e_max_s", orNull(l.delay_f2e_max_s)},
               {"e2f_sent", l.e2f_sent}, {"e2f_delivered", l.e2f_delivered},
               {"f2e_sent", l.f2e_sent}, {"f2e_delivered", l.f2e_delivered},
               {"stale_inputs", l.stale_inputs}};
  j["measured_delay_e2f_s"] = orNull(l.delay_e2f_mean_s);
  j["measured_delay_f2e_s"] = orNull(l.delay_f2e_mean_s);
}

}  // namespace

nlohmann::json toJson(const RunSummary& s) {
  nlohmann::json j;
  j["scenario"] = s.scenario;
  j["name"] = s.name;
  j["seed"] = s.seed;
  j["controller"] = s.controller;
  j["sim_duration_s"] = s.sim_duration_s;
  j["wall_time_s"] = s.wall_time_s;
  j["realtime_factor"] = s.realtime_factor;
  putFollower(j, s.follower, !s.teleop);
  if (s.teleop) putTeleop(j, s.tele, s.link);
  j["task"] = s.task.empty() ? nlohmann::json(nullptr) : s.task;  // null: no operator model ran
  j["lcm_log"] = s.lcm_log;
  j["lcm_log_events"] = s.lcm_log_events;
  j["interrupted"] = s.interrupted;
  return j;
}

void writeSummary(const std::string& out_dir, const RunSummary& s) {
  writeFileAtomic((std::filesystem::path(out_dir) / "summary.json").string(), toJson(s).dump(2) + "\n");
}

}  // namespace vhmmt::chain
