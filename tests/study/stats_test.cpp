// study/stats against Debian's SciPy 1.10 (tests/study/scipy_ref.py) on the same data, to 1e-9:
// paired t-test, Wilcoxon signed-rank (exact, exact with ties, zeros -> normal approximation,
// n > 50), the t interval of the mean difference and the noncentral-t interval of d_z. Holm
// against a hand-worked family.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

#include "study/spec.hpp"
#include "study/stats.hpp"

using namespace vhmmt::study;

namespace {

struct Sample {
  std::string what;
  std::vector<double> x, y;
};

/// y = x + shift + noise; `round` > 0 rounds both to that step (ties, zeros).
Sample make(const std::string& what, int n, double shift, double round, uint64_t seed) {
  Rng r(seed);
  Sample s{what, {}, {}};
  for (int i = 0; i < n; ++i) {
    double x = 100.0 + 20.0 * r.normal(), y = x + shift + 10.0 * r.normal();
    if (round > 0) x = std::round(x / round) * round, y = std::round(y / round) * round;
    s.x.push_back(x);
    s.y.push_back(y);
  }
  return s;
}

/// Tied |differences| but no zero: SciPy keeps the exact test and truncates a fractional R+.
Sample tied() {
  Sample s{"n15 exact with tied ranks", {}, {}};
  const double d[] = {3, -3, 5, 5, -2, 7, 3, 1.5, -1.5, 4, 4, -4, 6, 2.5, 3};
  for (int i = 0; i < 15; ++i) s.x.push_back(50.0 + i), s.y.push_back(50.0 + i + d[i]);
  return s;
}

std::vector<Sample> samples() {
  return {make("n15 exact", 15, -8.0, 0.0, 1), tied(),
          make("n12 with zeros (approx)", 12, 0.0, 10.0, 3), make("n8 exact small", 8, 5.0, 0.0, 4),
          make("n50 exact boundary", 50, 2.0, 0.0, 5), make("n51 approx", 51, 2.0, 0.0, 6),
          make("n60 approx ties and zeros", 60, -2.0, 4.0, 7), make("n15 no effect", 15, 0.0, 0.0, 8)};
}

nlohmann::json scipy(const std::vector<Sample>& ss) {
  const std::string in = "/tmp/vhmmt_stats_in_" + std::to_string(::getpid()) + ".json";
  const std::string out = "/tmp/vhmmt_stats_out_" + std::to_string(::getpid()) + ".json";
  nlohmann::json j = nlohmann::json::array();
  for (const auto& s : ss) j.push_back({{"x", s.x}, {"y", s.y}});
  std::ofstream(in) << j.dump(-1, ' ', false);
  const std::string cmd = "/usr/bin/python3 " VHMMT_SOURCE_DIR "/tests/study/scipy_ref.py " + in + " " + out;
  if (std::system(cmd.c_str()) != 0) return nullptr;
  std::ifstream f(out);
  auto r = nlohmann::json::parse(f);
  std::remove(in.c_str());
  std::remove(out.c_str());
  return r;
}

}  // namespace

TEST(Stats, MatchesScipy) {
  const auto ss = samples();
  const auto ref = scipy(ss);
  ASSERT_TRUE(ref.is_array()) << "python3-scipy needed (tools/setup.sh)";
  ASSERT_EQ(ref.size(), ss.size());
  for (size_t i = 0; i < ss.size(); ++i) {
    SCOPED_TRACE(ss[i].what);
    const auto& r = ref[i];
    const auto c = comparePaired(ss[i].x, ss[i].y);
    EXPECT_NEAR(c.t.t, r["t"].get<double>(), 1e-9);
    EXPECT_NEAR(c.t.p, r["p_t"].get<double>(), 1e-9);
    EXPECT_NEAR(c.w.statistic, r["w"].get<double>(), 1e-9);
    EXPECT_NEAR(c.w.p, r["p_w"].get<double>(), 1e-9) << "mode " << c.w.mode;
    EXPECT_NEAR(c.diff_ci.lo, r["ci"][0].get<double>(), 1e-9);
    EXPECT_NEAR(c.diff_ci.hi, r["ci"][1].get<double>(), 1e-9);
    EXPECT_NEAR(c.d_z, r["dz"].get<double>(), 1e-9);
    EXPECT_NEAR(c.d_z_ci.lo, r["dz_ci"][0].get<double>(), 1e-9);
    EXPECT_NEAR(c.d_z_ci.hi, r["dz_ci"][1].get<double>(), 1e-9);
  }
}

TEST(Stats, WilcoxonModeFollowsScipyRules) {
  const auto ss = samples();
  EXPECT_EQ(comparePaired(ss[0].x, ss[0].y).w.mode, "exact");
  EXPECT_EQ(comparePaired(ss[1].x, ss[1].y).w.mode, "exact");   // ties alone keep the exact test
  EXPECT_EQ(comparePaired(ss[2].x, ss[2].y).w.mode, "approx");  // a zero difference switches
  EXPECT_EQ(comparePaired(ss[4].x, ss[4].y).w.mode, "exact");   // n = 50
  EXPECT_EQ(comparePaired(ss[5].x, ss[5].y).w.mode, "approx");  // n = 51
}

TEST(Stats, ExactWilcoxonSmallCaseByHand) {
  // d = 1..5 all positive: R- = 0, P(R+ = 15) = 1/32, two-sided p = 2/32
  const auto w = wilcoxon({1, 2, 3, 4, 5}, {0, 0, 0, 0, 0});
  EXPECT_EQ(w.mode, "exact");
  EXPECT_DOUBLE_EQ(w.statistic, 0.0);
  EXPECT_DOUBLE_EQ(w.p, 2.0 / 32.0);
}

TEST(Stats, HolmByHand) {
  // sorted 0.01, 0.02, 0.04 (m = 3): 0.03, max(0.03, 0.04) = 0.04, max(0.04, 0.04) = 0.04
  const auto h = holm({0.04, 0.01, 0.02});
  EXPECT_DOUBLE_EQ(h[1], 0.03);
  EXPECT_DOUBLE_EQ(h[2], 0.04);
  EXPECT_DOUBLE_EQ(h[0], 0.04);
  const auto capped = holm({0.5, 0.6, std::nan("")});  // NaN not in the family: m = 2
  EXPECT_DOUBLE_EQ(capped[0], 1.0);
  EXPECT_DOUBLE_EQ(capped[1], 1.0);
  EXPECT_TRUE(std::isnan(capped[2]));
}

TEST(Stats, DropsIncompletePairs) {
  const double nan = std::nan("");
  const auto c = comparePaired({1, 2, nan, 4, 5}, {2, 4, 3, nan, 7});
  EXPECT_EQ(c.n, 3);
  EXPECT_NEAR(c.mean_diff, (1 + 2 + 2) / 3.0, 1e-12);
}
