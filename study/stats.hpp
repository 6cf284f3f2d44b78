// Paired statistics for within-subject studies: paired t-test, Wilcoxon signed-rank test (the
// rules of scipy.stats.wilcoxon 1.10 with its defaults), effect sizes with confidence intervals
// and the Holm step-down correction. Distributions from Boost.Math. Checked against SciPy by
// tests/study/stats_test.cpp.
#pragma once

#include <string>
#include <vector>

namespace vhmmt::study {

struct TTestResult {
  double t = 0.0, df = 0.0, p = 1.0;  ///< two-sided
};

/// Paired t-test of d = x - y (scipy.stats.ttest_rel). NaN when fewer than 2 pairs.
TTestResult ttestRel(const std::vector<double>& x, const std::vector<double>& y);

struct WilcoxonResult {
  double statistic = 0.0;  ///< min(R+, R-) (two-sided)
  double p = 1.0;          ///< two-sided
  double z = 0.0;          ///< normal approximation only (NaN for the exact test)
  std::string mode;        ///< "exact" or "approx" ("none": no non-zero differences)
  int n_used = 0;          ///< differences ranked (zeros dropped in the approximation)
};

/// Wilcoxon signed-rank test of d = x - y with SciPy 1.10's defaults (zero_method 'wilcox',
/// correction False, mode 'auto'): exact distribution when n <= 50 and no difference is zero
/// (tied ranks stay in the exact test, R+ truncated to an integer as SciPy does), otherwise the
/// normal approximation with zeros dropped and the tie correction of the variance.
WilcoxonResult wilcoxon(const std::vector<double>& x, const std::vector<double>& y);

/// Holm step-down adjusted p-values (same order as `p`; NaN entries are left out of the family).
std::vector<double> holm(const std::vector<double>& p);

struct Interval {
  double lo = 0.0, hi = 0.0;
};

/// Everything the report shows for one paired comparison of a (reference) with b; d = b - a.
struct PairedComparison {
  int n = 0;  ///< pairs with both values
  double mean_a = 0, sd_a = 0, mean_b = 0, sd_b = 0;
  double mean_diff = 0, sd_diff = 0;
  Interval diff_ci;  ///< t interval of the mean difference
  double d_z = 0;    ///< Cohen's d_z = mean_diff / sd_diff
  Interval d_z_ci;   ///< exact interval from the noncentral t distribution
  double r_rb = 0;   ///< matched-pairs rank-biserial correlation (R+ - R-) / (R+ + R-)
  TTestResult t;
  WilcoxonResult w;
};

/// Pairs are (a[i], b[i]); pairs with a NaN are dropped. `conf` = confidence level of the intervals.
PairedComparison comparePaired(const std::vector<double>& a, const std::vector<double>& b, double conf = 0.95);

/// Confidence interval of Cohen's d_z from n pairs: the noncentralities whose noncentral t
/// (df n-1) puts the observed t = d_z sqrt(n) at the (1 +- conf)/2 quantiles, divided by sqrt(n).
Interval cohenDzInterval(double d_z, int n, double conf);

double mean(const std::vector<double>& v);
double sampleSd(const std::vector<double>& v);  ///< ddof 1

}  // namespace vhmmt::study
