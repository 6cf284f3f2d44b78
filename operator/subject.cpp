#include "operator/subject.hpp"

#include <random>

namespace vhmmt::op {

#define VHMMT_SUBJECT_FIELDS(X)                                                              \
  X(fitts_a_s) X(fitts_b_s_per_bit) X(reaction_time_s) X(motor_noise_frac)                  \
  X(motor_noise_floor_m) X(tremor_amplitude_m) X(tremor_frequency_hz) X(perception_noise_m) \
  X(layout_error_m) X(yaw_noise_rad) X(wait_factor) X(force_target_n) X(force_variability)  \
  X(force_gain_m_per_ns) X(sweep_speed_mps) X(centre_tolerance_m) X(view_check_s)

const std::vector<std::string>& subjectParamNames() {
#define X(f) #f,
  static const std::vector<std::string> names{VHMMT_SUBJECT_FIELDS(X)};
#undef X
  return names;
}

double* subjectParam(SubjectParams& s, const std::string& name) {
#define X(f) \
  if (name == #f) return &s.f;
  VHMMT_SUBJECT_FIELDS(X)
#undef X
  return nullptr;
}

const ParamSpread* paramSpread(const SubjectDistribution& d, const std::string& name) {
#define X(f) \
  if (name == #f) return &d.f;
  VHMMT_SUBJECT_FIELDS(X)
#undef X
  return nullptr;
}

SubjectParams drawSubject(std::uint64_t seed, const SubjectDistribution& dist) {
  SubjectParams s;
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + 0x51ull);
  std::normal_distribution<double> n01(0.0, 1.0);
  for (const std::string& name : subjectParamNames()) {
    double* v = subjectParam(s, name);
    const ParamSpread* p = paramSpread(dist, name);
    const double mean = *v;
    double x = mean;
    for (int i = 0; i < 100; ++i) {
      x = mean + p->sd * n01(rng);
      if (x >= p->lo && x <= p->hi) break;
      x = mean;
    }
    *v = x;
  }
  return s;
}

nlohmann::json toJson(const SubjectParams& s0) {
  SubjectParams s = s0;
  nlohmann::json j = nlohmann::json::object();
  for (const std::string& name : subjectParamNames()) j[name] = *subjectParam(s, name);
  return j;
}

}  // namespace vhmmt::op
