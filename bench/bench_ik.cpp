// IK benchmark: 10,000 random reachable flange poses (FK of random q within the joint limits),
// tolerance 1e-5 m / 1e-5 rad, seeded (a) near the goal (teleoperation: goal q + small
// perturbation) and (b) at the mid-range configuration (TRAC-IK's published test on the
// Panda: 99.88 % success, 0.37 ms mean). Reports success_rate, mean/median/p99/max (us).
//
//   build-ctrl/bin/bench_ik [--benchmark_filter=Mid]   (env VHMMT_IK_BENCH_N overrides 10000)
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <vector>

#include "controllers/ik.hpp"
#include "controllers/rng.hpp"

using namespace vhmmt::ctrl;

namespace {

struct Case {
  Eigen::Isometry3d goal;
  Vec7 seed;
};

std::vector<Case> makeCases(const Kinematics& kin, bool near_seed, int n) {
  Rng rng(near_seed ? 11 : 22);
  std::vector<Case> out;
  out.reserve(n);
  const Vec7 mid = 0.5 * (kin.qMin() + kin.qMax());
  for (int k = 0; k < n; ++k) {
    Vec7 q;
    for (int i = 0; i < kDof; ++i) q[i] = rng.uniform(kin.qMin()[i], kin.qMax()[i]);
    Case c{kin.forward(q), mid};
    if (near_seed) {
      // a teleoperation step: ~1 kHz command at <= 2 rad/s is at most a few mrad per joint;
      // use up to +-0.05 rad to be conservative
      for (int i = 0; i < kDof; ++i) c.seed[i] = q[i] + rng.uniform(-0.05, 0.05);
    }
    out.push_back(c);
  }
  return out;
}

void runIk(benchmark::State& state, bool near_seed) {
  const Kinematics kin =
      Kinematics::fromUrdf(std::string(VHMMT_SOURCE_DIR) + "/models/panda/panda_probe.urdf");
  IkConfig cfg;
  if (const char* m = std::getenv("VHMMT_IK_MODE"))  // "speed" or "distance" (default)
    if (std::string(m) == "speed") cfg.mode = IkConfig::Mode::kSpeed;
  const InverseKinematics ik(kin, cfg);
  int n = 10000;
  if (const char* e = std::getenv("VHMMT_IK_BENCH_N")) n = std::atoi(e);
  const auto cases = makeCases(kin, near_seed, n);
  std::vector<double> us;
  us.reserve(cases.size());
  size_t ok = 0, newton = 0, iters = 0;
  for (auto _ : state) {
    us.clear();
    ok = newton = iters = 0;
    for (size_t k = 0; k < cases.size(); ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      const IkResult r = ik.solve(cases[k].goal, cases[k].seed, k);
      const auto t1 = std::chrono::steady_clock::now();
      benchmark::DoNotOptimize(r.q.data());
      us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      ok += r.success;
      newton += r.solver == IkSolverKind::kNewton;
      iters += r.iterations;
    }
  }
  std::vector<double> s = us;
  std::sort(s.begin(), s.end());
  double mean = 0;
  for (double v : s) mean += v;
  mean /= s.size();
  state.counters["success_rate"] = double(ok) / cases.size();
  state.counters["median_us"] = s[s.size() / 2];
  state.counters["mean_us"] = mean;
  state.counters["p99_us"] = s[size_t(0.99 * (s.size() - 1))];
  state.counters["max_us"] = s.back();
  state.counters["newton_share"] = double(newton) / std::max<size_t>(ok, 1);
  state.counters["mean_iters"] = double(iters) / cases.size();
  state.counters["poses"] = double(cases.size());
}

void BM_IkNearSeed(benchmark::State& state) { runIk(state, true); }
void BM_IkMidRangeSeed(benchmark::State& state) { runIk(state, false); }

}  // namespace

BENCHMARK(BM_IkNearSeed)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_IkMidRangeSeed)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
