// The Fitts'-law reaching benchmark of the operator model (issue 10, deliverable 4): movement time
// over indices of difficulty ID = log2(D/W + 1) and display lags; MT = a + b ID is fitted per lag
// (means over subjects and trials, as MacKenzie & Ware 1993 fitted their means).
#include <gtest/gtest.h>

#include <cstdio>
#include <numeric>

#include "operator/reaching.hpp"

using namespace vhmmt::op;

namespace {
struct LagFit {
  double lag;
  LineFit fit;
  double mean_mt;
};

std::vector<LagFit> runBenchmark(const std::vector<double>& lags, int subjects, int trials) {
  const double D = 0.08;
  std::vector<LagFit> out;
  for (double lag : lags) {
    std::vector<double> ids, mts;
    for (int id = 1; id <= 6; ++id) {
      const double W = D / (std::pow(2.0, id) - 1.0);
      double sum = 0;
      for (int s = 0; s < subjects; ++s) {
        const SubjectParams sp = drawSubject(std::uint64_t(100 + s));
        for (int k = 0; k < trials; ++k)
          sum += simulateReach(sp, D, W, lag, std::uint64_t(1000 * s + k + 1)).movement_time_s;
      }
      ids.push_back(id);
      mts.push_back(sum / (subjects * trials));
    }
    out.push_back({lag, fitLine(ids, mts), std::accumulate(mts.begin(), mts.end(), 0.0) / mts.size()});
  }
  return out;
}
}  // namespace

TEST(FittsBenchmark, FitsFittsLawAndLagRaisesTheSlope) {
  const std::vector<double> lags{0.0, 0.075, 0.225, 0.45};
  const auto fits = runBenchmark(lags, 15, 40);
  std::printf("lag_s  a_s    b_s/bit  R2     mean_MT_s  MT_vs_lag0\n");
  for (const auto& f : fits)
    std::printf("%.3f  %.3f  %.3f    %.3f  %.3f      %+.0f %%\n", f.lag, f.fit.intercept, f.fit.slope,
                f.fit.r2, f.mean_mt, 100.0 * (f.mean_mt / fits[0].mean_mt - 1.0));
  std::vector<double> l, b;
  for (const auto& f : fits) l.push_back(f.lag), b.push_back(f.fit.slope);
  const LineFit lb = fitLine(l, b);
  std::printf("b(lag) = %.3f + %.3f lag  (s/bit, lag in s); MacKenzie & Ware 1993: +64 %% MT at 225 ms\n",
              lb.intercept, lb.slope);
  for (const auto& f : fits) EXPECT_GE(f.fit.r2, 0.9) << "lag " << f.lag;
  EXPECT_GT(lb.slope, 0.0);                         // lag multiplies the index of difficulty
  EXPECT_GT(fits[2].mean_mt, 1.2 * fits[0].mean_mt);  // 225 ms lag slows reaching clearly
}

TEST(FittsBenchmark, LineFitIsExactOnALine) {
  const LineFit f = fitLine({1, 2, 3, 4}, {0.5, 0.7, 0.9, 1.1});
  EXPECT_NEAR(f.intercept, 0.3, 1e-12);
  EXPECT_NEAR(f.slope, 0.2, 1e-12);
  EXPECT_NEAR(f.r2, 1.0, 1e-12);
}
