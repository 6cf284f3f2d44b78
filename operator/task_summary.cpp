// TaskRecorder::summary: the "task" object of summary.json (briefs/task_schema.md).
#include "operator/task.hpp"

#include <cmath>

namespace vhmmt::op {
namespace {

nlohmann::json numOrNull(double v, bool ok) { return ok ? nlohmann::json(v) : nlohmann::json(nullptr); }

struct Stats {
  int n = 0;
  double rmse_px = 0, rmse_m = 0, ecc_mean = 0, ecc_sd = 0;
};

template <class V>
Stats stats(const V& a, const V& b) {
  Stats s;
  double so = 0, som = 0, se = 0, see = 0;
  for (const V* v : {&a, &b})
    for (const auto& x : *v) {
      ++s.n;
      so += x.lateral_px * x.lateral_px;
      som += x.lateral_m * x.lateral_m;
      se += x.ecc;
      see += x.ecc * x.ecc;
    }
  if (s.n == 0) return s;
  s.rmse_px = std::sqrt(so / s.n);
  s.rmse_m = std::sqrt(som / s.n);
  s.ecc_mean = se / s.n;
  s.ecc_sd = s.n > 1 ? std::sqrt(std::max(0.0, (see - s.n * s.ecc_mean * s.ecc_mean) / (s.n - 1))) : 0.0;
  return s;
}

}  // namespace

nlohmann::json TaskRecorder::summary() const {
  nlohmann::json j;
  j["completed"] = completed_;
  if (!failure_.empty()) j["failure"] = failure_;
  nlohmann::json steps = nlohmann::json::array();
  double find = 0, sweep = 0;
  bool find_ok = true, sweep_ok = true;
  for (int i = 0; i < 5; ++i) {
    const StepRecord& r = steps_[i];
    const bool f = isFinding(TaskStep(i));
    const bool done = r.success && r.start_s >= 0;
    steps.push_back({{"name", stepName(TaskStep(i))}, {"kind", f ? "finding" : "sweeping"},
                     {"success", r.success}, {"start_s", numOrNull(r.start_s, r.start_s >= 0)},
                     {"end_s", numOrNull(r.end_s, r.end_s >= 0)}});
    const double d = r.end_s - r.start_s;
    if (f) find += d, find_ok = find_ok && done;
    else sweep += d, sweep_ok = sweep_ok && done;
  }
  j["steps"] = steps;
  j["time_finding_s"] = numOrNull(find, find_ok);
  j["time_sweeping_s"] = numOrNull(sweep, sweep_ok);
  j["time_total_s"] = numOrNull(find + sweep, find_ok && sweep_ok);
  const std::vector<SweepSample> none;
  const Stats all = stats(sweep_[0], sweep_[1]), lg = stats(sweep_[0], none), br = stats(sweep_[1], none);
  j["lateral_rmse_px"] = numOrNull(all.rmse_px, all.n > 0);
  j["lateral_rmse_mm"] = numOrNull(1e3 * all.rmse_m, all.n > 0);
  j["lateral_rmse_large_px"] = numOrNull(lg.rmse_px, lg.n > 0);
  j["lateral_rmse_branch_px"] = numOrNull(br.rmse_px, br.n > 0);
  j["ecc_large_mean"] = numOrNull(lg.ecc_mean, lg.n > 0);
  j["ecc_large_sd"] = numOrNull(lg.ecc_sd, lg.n > 1);
  j["ecc_branch_mean"] = numOrNull(br.ecc_mean, br.n > 0);
  j["ecc_branch_sd"] = numOrNull(br.ecc_sd, br.n > 1);
  j["sweep_frames"] = {{"large", lg.n}, {"branch", br.n}};
  j["proxies"] = {{"submovements", submovements_}, {"waiting_time_s", waiting_s_},
                  {"path_length_m", path_m_}, {"corrections", corrections_},
                  {"indexing_count", indexing_}};
  return j;
}

}  // namespace vhmmt::op
