// One simulated subject: the human-factors parameters of the operator model, drawn per subject
// from stated population distributions with a seed. The population mean of each parameter is the
// field initialiser of SubjectParams (its one home); its spread and bounds are in
// SubjectDistribution. Sources and the MMT-0-ms calibration: docs/operator.md.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace vhmmt::op {

struct SubjectParams {
  double fitts_a_s = 0.20;              ///< Fitts intercept a (s)
  double fitts_b_s_per_bit = 0.15;      ///< Fitts slope b (s/bit)
  double reaction_time_s = 0.25;        ///< visual reaction time (s)
  double motor_noise_frac = 0.05;       ///< end-point SD / movement amplitude (signal-dependent)
  double motor_noise_floor_m = 0.0001;  ///< end-point SD of a tiny movement (m)
  double tremor_amplitude_m = 0.0001;   ///< physiological tremor amplitude (m)
  double tremor_frequency_hz = 10.0;    ///< tremor frequency (Hz)
  double perception_noise_m = 0.0006;   ///< SD of a judged lateral position on the image (m)
  double layout_error_m = 0.004;        ///< SD of where the subject believes a vessel lies (m)
  double yaw_noise_rad = 0.035;         ///< SD of a set probe rotation about the beam (rad)
  double wait_factor = 1.0;             ///< waits until the image is this many delays past the move
  double force_target_n = 0.4;          ///< felt pressing force aimed at (N, device)
  double force_variability = 0.15;      ///< SD of the aimed force / its mean (slow drift)
  double force_gain_m_per_ns = 0.004;   ///< pressing correction rate per N of force error (m/(N s))
  double sweep_speed_mps = 0.0015;      ///< probe speed along a vessel while sweeping (m/s)
  double centre_tolerance_m = 0.0015;   ///< accepts a vessel this close to the centre line (m)
  double view_check_s = 1.0;            ///< time to judge a view before accepting/correcting (s)
};

/// Normal distribution truncated to [lo, hi] (resampled).
struct ParamSpread {
  double sd = 0.0, lo = 0.0, hi = 0.0;
};

struct SubjectDistribution {
  ParamSpread fitts_a_s{0.05, 0.05, 0.5};
  ParamSpread fitts_b_s_per_bit{0.03, 0.07, 0.3};
  ParamSpread reaction_time_s{0.04, 0.15, 0.45};
  ParamSpread motor_noise_frac{0.015, 0.01, 0.12};
  ParamSpread motor_noise_floor_m{0.00003, 0.00003, 0.0005};
  ParamSpread tremor_amplitude_m{0.00003, 0.00002, 0.0003};
  ParamSpread tremor_frequency_hz{1.0, 8.0, 12.0};
  ParamSpread perception_noise_m{0.0002, 0.0002, 0.0015};
  ParamSpread layout_error_m{0.0015, 0.001, 0.008};
  ParamSpread yaw_noise_rad{0.01, 0.01, 0.08};
  ParamSpread wait_factor{0.15, 0.6, 1.6};
  ParamSpread force_target_n{0.1, 0.15, 1.0};
  ParamSpread force_variability{0.05, 0.03, 0.3};
  ParamSpread force_gain_m_per_ns{0.001, 0.0015, 0.007};
  ParamSpread sweep_speed_mps{0.0004, 0.0008, 0.003};
  ParamSpread centre_tolerance_m{0.0004, 0.0007, 0.003};
  ParamSpread view_check_s{0.4, 0.3, 2.5};
};

/// Parameter names, in SubjectParams order (the scenario's operator.subject keys).
const std::vector<std::string>& subjectParamNames();
/// Pointer to the named field; nullptr if unknown.
double* subjectParam(SubjectParams& s, const std::string& name);
const ParamSpread* paramSpread(const SubjectDistribution& d, const std::string& name);

/// Draws one subject: each parameter from N(mean, sd) truncated to [lo, hi]. Deterministic.
SubjectParams drawSubject(std::uint64_t seed, const SubjectDistribution& dist = {});
nlohmann::json toJson(const SubjectParams& s);

}  // namespace vhmmt::op
