#include "study/stats.hpp"

#include <algorithm>
#include <boost/math/distributions/non_central_t.hpp>
#include <boost/math/distributions/normal.hpp>
#include <boost/math/distributions/students_t.hpp>
#include <boost/math/tools/roots.hpp>
#include <cmath>
#include <limits>
#include <numeric>

namespace vhmmt::study {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::vector<double> differences(const std::vector<double>& x, const std::vector<double>& y) {
  std::vector<double> d;
  for (size_t i = 0; i < std::min(x.size(), y.size()); ++i)
    if (!std::isnan(x[i]) && !std::isnan(y[i])) d.push_back(x[i] - y[i]);
  return d;
}

/// Average ranks (1-based) of v, ties sharing the mean of their positions.
std::vector<double> averageRanks(const std::vector<double>& v, std::vector<int>* tie_sizes) {
  std::vector<size_t> idx(v.size());
  std::iota(idx.begin(), idx.end(), 0);
  std::stable_sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return v[a] < v[b]; });
  std::vector<double> r(v.size());
  for (size_t i = 0; i < idx.size();) {
    size_t j = i;
    while (j + 1 < idx.size() && v[idx[j + 1]] == v[idx[i]]) ++j;
    const double avg = 0.5 * static_cast<double>(i + j) + 1.0;
    for (size_t k = i; k <= j; ++k) r[idx[k]] = avg;
    if (tie_sizes && j > i) tie_sizes->push_back(static_cast<int>(j - i + 1));
    i = j + 1;
  }
  return r;
}

/// P(R+ = k), k = 0 .. n(n+1)/2, for n untied non-zero differences.
std::vector<double> signedRankPmf(int n) {
  std::vector<double> c{1.0};
  for (int k = 1; k <= n; ++k) {
    std::vector<double> next(static_cast<size_t>(k) * (k + 1) / 2 + 1, 0.0);
    for (size_t i = 0; i < c.size(); ++i) {
      next[i] += 0.5 * c[i];
      next[i + k] += 0.5 * c[i];
    }
    c.swap(next);
  }
  return c;
}
}  // namespace

double mean(const std::vector<double>& v) {
  if (v.empty()) return kNaN;
  return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}

double sampleSd(const std::vector<double>& v) {
  if (v.size() < 2) return kNaN;
  const double m = mean(v);
  double ss = 0.0;
  for (double x : v) ss += (x - m) * (x - m);
  return std::sqrt(ss / static_cast<double>(v.size() - 1));
}

TTestResult ttestRel(const std::vector<double>& x, const std::vector<double>& y) {
  const auto d = differences(x, y);
  TTestResult r;
  if (d.size() < 2) return {kNaN, kNaN, kNaN};
  const double n = static_cast<double>(d.size());
  r.df = n - 1.0;
  r.t = mean(d) / (sampleSd(d) / std::sqrt(n));
  if (std::isnan(r.t)) return {r.t, r.df, kNaN};
  if (std::isinf(r.t)) return {r.t, r.df, 0.0};
  boost::math::students_t dist(r.df);
  r.p = std::min(1.0, 2.0 * boost::math::cdf(boost::math::complement(dist, std::abs(r.t))));
  return r;
}

WilcoxonResult wilcoxon(const std::vector<double>& x, const std::vector<double>& y) {
  auto d = differences(x, y);
  WilcoxonResult w;
  if (d.empty()) return {kNaN, kNaN, kNaN, "none", 0};
  const auto zeros = std::count(d.begin(), d.end(), 0.0);
  w.mode = (d.size() <= 50 && zeros == 0) ? "exact" : "approx";
  if (w.mode == "approx") {
    if (zeros == static_cast<long>(d.size())) return {kNaN, kNaN, kNaN, "none", 0};
    d.erase(std::remove(d.begin(), d.end(), 0.0), d.end());
  }
  std::vector<double> ad(d.size());
  std::transform(d.begin(), d.end(), ad.begin(), [](double v) { return std::abs(v); });
  std::vector<int> ties;
  const auto r = averageRanks(ad, &ties);
  double r_plus = 0.0, r_minus = 0.0;
  for (size_t i = 0; i < d.size(); ++i) (d[i] > 0 ? r_plus : r_minus) += d[i] != 0 ? r[i] : 0.0;
  w.n_used = static_cast<int>(d.size());
  w.statistic = std::min(r_plus, r_minus);
  const double n = static_cast<double>(d.size());
  if (w.mode == "approx") {
    const double mn = n * (n + 1.0) * 0.25;
    double se = n * (n + 1.0) * (2.0 * n + 1.0);
    for (int t : ties) se -= 0.5 * t * (static_cast<double>(t) * t - 1.0);
    se = std::sqrt(se / 24.0);
    w.z = (w.statistic - mn) / se;
    w.p = std::erfc(std::abs(w.z) / std::sqrt(2.0));
    return w;
  }
  w.z = kNaN;
  const auto pmf = signedRankPmf(static_cast<int>(d.size()));
  const auto k = static_cast<size_t>(r_plus);  // SciPy truncates a tied R+ too
  if (k == (pmf.size() - 1) / 2) {
    w.p = 1.0;
  } else {
    double p_less = 0.0, p_greater = 0.0;
    for (size_t i = 0; i <= k; ++i) p_less += pmf[i];
    for (size_t i = k; i < pmf.size(); ++i) p_greater += pmf[i];
    w.p = std::clamp(2.0 * std::min(p_less, p_greater), 0.0, 1.0);
  }
  return w;
}

std::vector<double> holm(const std::vector<double>& p) {
  std::vector<size_t> idx;
  for (size_t i = 0; i < p.size(); ++i)
    if (!std::isnan(p[i])) idx.push_back(i);
  std::stable_sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return p[a] < p[b]; });
  std::vector<double> out(p.size(), kNaN);
  const double m = static_cast<double>(idx.size());
  double running = 0.0;
  for (size_t j = 0; j < idx.size(); ++j) {
    running = std::max(running, std::min(1.0, (m - static_cast<double>(j)) * p[idx[j]]));
    out[idx[j]] = running;
  }
  return out;
}

Interval cohenDzInterval(double d_z, int n, double conf) {
  if (n < 2 || !std::isfinite(d_z)) return {kNaN, kNaN};
  const double df = n - 1.0, sn = std::sqrt(static_cast<double>(n)), t = d_z * sn;
  // cdf(t; ncp) falls monotonically with ncp: find ncp with cdf = target by bracketing + TOMS 748
  auto solve = [&](double target) {
    auto f = [&](double ncp) { return boost::math::cdf(boost::math::non_central_t(df, ncp), t) - target; };
    double lo = t - 10.0 - std::abs(t), hi = t + 10.0 + std::abs(t);
    while (f(lo) < 0) lo -= 10.0 + std::abs(lo);
    while (f(hi) > 0) hi += 10.0 + std::abs(hi);
    boost::uintmax_t iters = 200;
    auto r = boost::math::tools::toms748_solve(f, lo, hi, boost::math::tools::eps_tolerance<double>(50), iters);
    return 0.5 * (r.first + r.second);
  };
  const double a = (1.0 - conf) / 2.0;
  return {solve(1.0 - a) / sn, solve(a) / sn};
}

PairedComparison comparePaired(const std::vector<double>& a, const std::vector<double>& b, double conf) {
  PairedComparison c;
  std::vector<double> pa, pb, d;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i)
    if (!std::isnan(a[i]) && !std::isnan(b[i])) {
      pa.push_back(a[i]);
      pb.push_back(b[i]);
      d.push_back(b[i] - a[i]);
    }
  c.n = static_cast<int>(d.size());
  c.mean_a = mean(pa), c.sd_a = sampleSd(pa), c.mean_b = mean(pb), c.sd_b = sampleSd(pb);
  c.mean_diff = mean(d), c.sd_diff = sampleSd(d);
  c.t = ttestRel(pb, pa);
  c.w = wilcoxon(pb, pa);
  if (c.n >= 2) {
    const double q = boost::math::quantile(boost::math::students_t(c.n - 1.0), 0.5 + conf / 2.0);
    const double h = q * c.sd_diff / std::sqrt(static_cast<double>(c.n));
    c.diff_ci = {c.mean_diff - h, c.mean_diff + h};
  } else {
    c.diff_ci = {kNaN, kNaN};
  }
  c.d_z = c.mean_diff / c.sd_diff;
  c.d_z_ci = cohenDzInterval(c.d_z, c.n, conf);
  std::vector<double> ad;
  for (double v : d)
    if (v != 0.0) ad.push_back(std::abs(v));
  const auto r = averageRanks(ad, nullptr);
  double rp = 0.0, rm = 0.0;
  for (size_t i = 0, k = 0; i < d.size(); ++i)
    if (d[i] != 0.0) (d[i] > 0 ? rp : rm) += r[k++];
  c.r_rb = rp + rm > 0 ? (rp - rm) / (rp + rm) : kNaN;
  return c;
}

}  // namespace vhmmt::study
