// The simulated sonographer: one subject-condition scan in the kinematic harness (headless, one
// core; the live and preview images are simulated by sim::UltrasoundSimulator), reported as the
// real-time factor (simulated seconds per CPU second; the study issue needs >= 12), and one
// Fitts reaching trial of the operator model.
#include <benchmark/benchmark.h>

#include "operator/reaching.hpp"
#include "tests/operator/study.hpp"

using namespace vhmmt::op;
using namespace vhmmt::op::test;

static void BM_SubjectCondition(benchmark::State& st) {
  const Condition c = paperConditions()[size_t(st.range(0))];
  double sim = 0, cpu = 0;
  for (auto _ : st) {
    const HarnessResult r = runSubject(c, 3);
    sim += r.sim_s;
    cpu += r.cpu_s;
    benchmark::DoNotOptimize(r.task);
  }
  st.SetLabel(c.name);
  st.counters["realtime_factor"] = sim / cpu;
  st.counters["sim_s"] = sim / double(st.iterations());
}
BENCHMARK(BM_SubjectCondition)->DenseRange(0, 4)->Iterations(1)->Unit(benchmark::kSecond)->MeasureProcessCPUTime();

static void BM_ReachTrial(benchmark::State& st) {
  const SubjectParams s;
  std::uint64_t k = 0;
  for (auto _ : st) benchmark::DoNotOptimize(simulateReach(s, 0.08, 0.005, 0.225, ++k));
}
BENCHMARK(BM_ReachTrial);

BENCHMARK_MAIN();
