// The reference of the performance regression check (tools/perf_check.py): one MuJoCo step of
// the project's scene (Panda + probe + phantom, generated from the URDF), arm at rest in free
// space. Every hot path is compared as a ratio to this, measured in the same CI run, so that a
// slower or busier machine moves both alike.
#include <benchmark/benchmark.h>
#include <mujoco/mujoco.h>

#include "sim/world.hpp"

using namespace vhmmt;

static void BM_MujocoStepScene(benchmark::State& state) {
  sim::WorldConfig wc;
  wc.urdf_path = VHMMT_SOURCE_DIR "/models/panda/panda_probe.urdf";
  wc.phantom_path = VHMMT_SOURCE_DIR "/models/phantom/branched_vessel.yaml";
  sim::World world(wc);
  mjModel* m = mj_copyModel(nullptr, world.model());
  m->opt.gravity[2] = 0.0;  // at rest without a controller: every step costs the same
  mjData* d = mj_makeData(m);
  mju_copy(d->qpos, world.data()->qpos, m->nq);
  mj_forward(m, d);
  for (auto _ : state) {
    mj_step(m, d);
    benchmark::DoNotOptimize(d->qacc[0]);
  }
  mj_deleteData(d);
  mj_deleteModel(m);
}
BENCHMARK(BM_MujocoStepScene)->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
