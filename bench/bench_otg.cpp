// OTG benchmark: one 7-DoF update() (plan + step) per iteration.
//  - BM_OtgTeleop: re-planning every 1 ms towards a target that moves like a teleoperation goal
//    (smooth random walk, IK goals arriving at 100 Hz with small jumps).
//  - BM_OtgRandomPlans: planning from random feasible states to random targets.
// Target: <= 5 us per 7-DoF cycle.
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "controllers/otg.hpp"
#include "controllers/rng.hpp"

using namespace vhmmt::ctrl;

static void BM_OtgTeleop(benchmark::State& state) {
  const double dt = 0.001;
  Otg otg(dt);
  Rng rng(1);
  OtgInput in;
  in.current_position << 0, 0, 0, -1.5708, 0, 1.5708, -0.7854;
  in.target_position = in.current_position;
  OtgOutput out;
  Vec7 goal = in.target_position, vel = Vec7::Zero();
  long k = 0;
  double evals = 0;
  for (auto _ : state) {
    for (int i = 0; i < kDof; ++i) {
      vel[i] = 0.995 * vel[i] + rng.uniform(-0.05, 0.05);
      goal[i] += vel[i] * dt;
    }
    if (k++ % 10 == 0) in.target_position = goal;  // a new IK goal every 10 ms
    benchmark::DoNotOptimize(otg.update(in, out));
    out.passToInput(in);
    evals += out.root_iterations;
  }
  state.counters["profile_evals"] = evals / std::max<long>(k, 1);
}
BENCHMARK(BM_OtgTeleop);

static void BM_OtgRandomPlans(benchmark::State& state) {
  Otg otg(0.001);
  Rng rng(2);
  std::vector<OtgInput> cases(4096);
  for (auto& in : cases) {
    const JointMotionLimits& L = in.limits;
    for (int i = 0; i < kDof; ++i) {
      const double a = rng.uniform(-L.a_max[i], L.a_max[i]);
      const double dv = a * std::fabs(a) / (2 * L.j_max[i]);
      in.current_acceleration[i] = a;
      in.current_velocity[i] =
          rng.uniform(std::max(-L.v_max[i], -L.v_max[i] - dv), std::min(L.v_max[i], L.v_max[i] - dv));
      in.current_position[i] = rng.uniform(-2.5, 2.5);
      in.target_position[i] = rng.uniform(-2.5, 2.5);
    }
  }
  OtgOutput out;
  size_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(otg.update(cases[k++ & 4095], out));
  }
}
BENCHMARK(BM_OtgRandomPlans);

BENCHMARK_MAIN();
