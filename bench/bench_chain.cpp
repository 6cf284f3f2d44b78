// The teleoperation phase headless (teleop_demo: live ultrasound at 10 Hz, preview and console
// composition at the console rate without recording, haptics at 1 kHz, the scripted operator),
// CPU time per simulated second, broken down by station. Budget (docs/design.md): <= 50 ms per
// simulated second (>= 20x real time). The phases come from the cache (prepared once).
#include <benchmark/benchmark.h>

#include <chrono>
#include <ctime>

#include "chain/expert_station.hpp"
#include "chain/follower_station.hpp"
#include "chain/prepare.hpp"
#include "chain/scripted_operator.hpp"
#include "chain/teleop.hpp"

using namespace vhmmt;

namespace {

double cpuNow() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

void BM_TeleopPhase(benchmark::State& state) {
  chain::Scenario s = chain::loadScenario(VHMMT_SOURCE_DIR "/scenarios/teleop_demo.yaml");
  s.output = chain::OutputSpec{false, false, false, false, 320, 240};
  const chain::PhaseCache cache(".vhmmt-cache");
  double t_expert = 0, t_follower = 0, t_link = 0, sim_s = 0;
  for (auto _ : state) {
    state.PauseTiming();
    chain::PreparedChain p = chain::prepareChain(s, "/tmp/vhmmt_bench_chain", cache);
    SimClock clock;
    comm::LockstepLink link(chain::linkConfig(s.teleop.link), s.seed, clock);
    chain::FollowerStationConfig fc;
    fc.streams = s.teleop.streams;
    fc.goal_freshness = chain::freshness(s.teleop.link);
    chain::FollowerStation follower(*p.rig, link.follower(), clock, fc);
    follower.holdCurrentPose();
    expert::HapticDevice dev;
    chain::OperatorContext ctx;
    ctx.sTp_script = p.rig->sTw() * p.models.phantom->wTp;
    auto op = chain::makeScriptedOperator(s, ctx);
    chain::ExpertStation expert(s.teleop, p.expert, link.expert(), clock, dev, *op, nullptr);
    state.ResumeTiming();
    const utime_t dt = 1000, t_end = fromSeconds(s.teleop.duration_s);
    for (utime_t now = 0; now < t_end; now += dt) {
      clock.set(now);
      double c0 = cpuNow();
      expert.tick(now);
      double c1 = cpuNow();
      link.pump();
      double c2 = cpuNow();
      follower.step(now);
      double c3 = cpuNow();
      link.pump();
      t_expert += c1 - c0;
      t_link += (c2 - c1) + (cpuNow() - c3);
      t_follower += c3 - c2;
    }
    sim_s += s.teleop.duration_s;
  }
  state.counters["expert_ms_per_sim_s"] = 1e3 * t_expert / sim_s;
  state.counters["follower_ms_per_sim_s"] = 1e3 * t_follower / sim_s;
  state.counters["link_ms_per_sim_s"] = 1e3 * t_link / sim_s;
  state.counters["x_real_time"] = sim_s / (t_expert + t_follower + t_link);
}
BENCHMARK(BM_TeleopPhase)->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
