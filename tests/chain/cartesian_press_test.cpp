// The demo's press (scenarios/demo.yaml: touch at 3 s, press to 15 N, slide 4-8 s, lift) with the
// Cartesian impedance controller instead of Algorithm 1. Its normal spring (300 N/m) needs the
// goal ~5 cm below the contact for 15 N; the motion guard used to reject every goal past a fixed
// 2 cm, so the press stopped at 5.8 N with 461 goals rejected and a run that exited 0. The
// guard's depth now follows from the controller and the force limit (docs/safety.md).
//
// Independent truth: the force loop is an integrator on the goal depth, d' = g (F* - F), against
// two springs in series, F = k (d - d0) with k = 1 / (1 / k_n + 1 / k_s): the press force
// approaches F* as F* - (F* - F(t0)) exp(-(t - t0) / tau), tau = 1 / (g k) (1.75 s at the demo's
// gain; Algorithm 1, stiff, is the gel alone: 83 ms). And in contact the impedance spring's force
// is k_n times the goal's depth below the probe face.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "chain/follower.hpp"
#include "chain/lockstep.hpp"

using namespace vhmmt;
namespace fs = std::filesystem;

namespace {

struct Row {
  double t_s, probe_z_m, goal_z_m, force_n;
};

/// state.csv's time, probe and goal heights (world) and normal force.
std::vector<Row> readState(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> names;
  for (std::stringstream hs(line); std::getline(hs, line, ',');) names.push_back(line);
  auto col = [&](const std::string& n) { return size_t(std::find(names.begin(), names.end(), n) - names.begin()); };
  const size_t it = col("time_s"), ip = col("probe_z"), ig = col("goal_z"), iff = col("force_n");
  EXPECT_LT(iff, names.size());
  std::vector<Row> rows;
  while (std::getline(in, line)) {
    std::vector<double> v;
    for (std::stringstream ls(line); std::getline(ls, line, ',');) v.push_back(std::stod(line));
    if (v.size() == names.size()) rows.push_back({v[it], v[ip], v[ig], v[iff]});
  }
  return rows;
}

double meanForce(const std::vector<Row>& rows, double t0, double t1) {
  double sum = 0;
  int n = 0;
  for (const Row& r : rows)
    if (r.t_s >= t0 && r.t_s < t1) sum += r.force_n, ++n;
  return n ? sum / n : std::nan("");
}

const Row& at(const std::vector<Row>& rows, double t_s) {
  size_t i = 0;
  while (i + 1 < rows.size() && rows[i + 1].t_s <= t_s + 1e-9) ++i;
  return rows[i];
}

struct DemoRun {
  chain::RunSummary sum;
  std::vector<Row> rows;
  double k_normal = 0;  ///< N/m: the controller's normal spring
  double k_series = 0;  ///< N/m: the controller's normal spring and the gel in series
};

/// The demo with the Cartesian impedance controller (images off), the force loop's gain g.
DemoRun cartesianDemo(double gain_m_per_ns, const std::string& tag) {
  chain::Scenario s = chain::loadScenario("scenarios/demo.yaml");
  s.controller = "cartesian_impedance";
  s.force_gain_m_per_ns = gain_m_per_ns;
  s.rates.ultrasound_hz = s.rates.rgbd_hz = s.rates.video_hz = 0;
  s.output.frames = s.output.video = s.output.lcm_log = false;
  const std::string out = (fs::temp_directory_path() / ("vhmmt_cartesian_press_" + tag)).string();
  DemoRun r;
  r.sum = chain::runLockstep(s, out);
  r.rows = readState(out + "/state.csv");
  const double k_s = chain::Models::load(s).phantom->contact.stiffness_n_per_m;
  r.k_normal = s.cartesian.k_trans_normal;
  r.k_series = 1.0 / (1.0 / r.k_normal + 1.0 / k_s);
  return r;
}

}  // namespace

// The demo as it is (gain 2 mm/(N s)): no goal rejected, and the press force follows the
// first-order loop within 0.75 N (5 % of 15 N: the slide's friction and the arm's dynamics the
// model leaves out) at every second of the press, ending within 1.5 N of 15 N (the model's own
// residual after 5 s = 2.9 tau is 0.8 N). Before: 5.8 N at most, 461 goals rejected from 3.8 s.
TEST(CartesianPress, TheDemoPressFollowsTheForceLoopWithNoGoalRejected) {
  const DemoRun r = cartesianDemo(0.002, "demo");
  const ctrl::SafetyCounters& c = r.sum.follower.safety;
  const double tau = 1.0 / (0.002 * r.k_series), f0 = at(r.rows, 3.0).force_n;
  std::printf("cartesian demo: tau %.2f s, max normal %.2f N, mean press %.2f N; %s\n", tau,
              r.sum.follower.max_normal_force_n, r.sum.follower.mean_press_force_n, c.summary().c_str());
  EXPECT_EQ(r.sum.follower.reflex, "");
  EXPECT_EQ(c.rejected_guard, 0u);
  EXPECT_EQ(c.goalsRejected(), 0u);
  for (double t = 4.0; t <= 8.0; t += 1.0) {
    const double predicted = 15.0 - (15.0 - f0) * std::exp(-(t - 3.0) / tau);
    std::printf("  t %.1f s: %.2f N (first-order loop %.2f N)\n", t, at(r.rows, t).force_n, predicted);
    EXPECT_NEAR(at(r.rows, t).force_n, predicted, 0.75) << t;
  }
  EXPECT_NEAR(at(r.rows, 8.0).force_n, 15.0, 1.5);
  EXPECT_LE(r.sum.follower.max_contact_force_n, 30.0);  // the default limit
}

// With a loop fast enough for the compliant controller (g = 10 mm/(N s), the top of its range:
// tau = 0.35 s) the press reaches and holds the asked force: once past 3 tau (95 % of the step)
// until the lift at 8 s, mean 15 +- 1.5 N over the press and slide and never below 13.5 N (15 N
// - 10 %). And the spring law: the impedance presses k_n times the goal's depth below the probe
// face (within 1 N: the flange, not the probe face, carries the spring, and a tilt under the
// slide's friction moves them apart).
TEST(CartesianPress, AFastEnoughForceLoopHoldsTheAskedForce) {
  const DemoRun r = cartesianDemo(0.01, "fast");
  const ctrl::SafetyCounters& c = r.sum.follower.safety;
  const double settled = 3.0 + 3.0 / (0.01 * r.k_series);
  const double mean = meanForce(r.rows, settled, 8.0);
  double lowest = 1e9, worst_spring = 0;
  for (const Row& x : r.rows) {
    if (x.t_s < settled || x.t_s >= 8.0) continue;
    lowest = std::min(lowest, x.force_n);
    worst_spring = std::max(worst_spring, std::abs(x.force_n - r.k_normal * (x.probe_z_m - x.goal_z_m)));
  }
  std::printf("cartesian demo, g 0.01: mean %.2f N over %.2f-8 s, lowest %.2f N, max |F| %.2f N, spring law "
              "off by %.2f N at most; %s\n", mean, settled, lowest, r.sum.follower.max_contact_force_n, worst_spring,
              c.summary().c_str());
  EXPECT_EQ(r.sum.follower.reflex, "");
  EXPECT_EQ(c.goalsRejected(), 0u);
  EXPECT_NEAR(mean, 15.0, 1.5);
  EXPECT_GT(lowest, 13.5);
  EXPECT_LT(worst_spring, 1.0);
  EXPECT_LE(r.sum.follower.max_contact_force_n, 30.0);
}
