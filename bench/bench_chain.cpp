// The teleoperation phase headless (teleop_demo: live ultrasound at 10 Hz, preview and console
// composition at the console rate without recording, haptics at 1 kHz, the scripted operator),
// CPU time per simulated second, broken down by station and, inside the stations, by part
// (follower.physics_control, follower.US_FRAME = live ultrasound render + encode, follower.RGB_FRAME,
// follower.ROBOT_STATE; expert.haptics, expert.operator (percepts), expert.console (preview
// reslice + console), expert.goal, expert.live_integration). Budget (docs/design.md): <= 50 ms per
// simulated second (>= 20x real time). The phases come from the cache (prepared once).
#include <benchmark/benchmark.h>

#include "chain/expert_station.hpp"
#include "chain/follower_station.hpp"
#include "chain/prepare.hpp"
#include "chain/scheduler.hpp"
#include "chain/scripted_operator.hpp"
#include "chain/teleop.hpp"

using namespace vhmmt;

namespace {

/// ms of CPU per simulated second.
double msPerSimS(double cpu_s, double sim_s) { return 1e3 * cpu_s / sim_s; }

void BM_TeleopPhase(benchmark::State& state) {
  chain::Scenario s = chain::loadScenario(VHMMT_SOURCE_DIR "/scenarios/teleop_demo.yaml");
  s.output = chain::OutputSpec{false, false, false, false, 320, 240};
  const chain::PhaseCache cache(".vhmmt-cache");
  double t_expert = 0, t_follower = 0, t_link = 0, sim_s = 0;
  chain::CpuProfile fprof, eprof;  // per part inside the stations
  for (auto _ : state) {
    state.PauseTiming();
    chain::PreparedChain p = chain::prepareChain(s, "/tmp/vhmmt_bench_chain", cache);
    SimClock clock;
    comm::LockstepLink link(chain::linkConfig(s.teleop.link), s.seed, clock);
    chain::FollowerStationConfig fc;
    fc.streams = s.teleop.streams;
    fc.goal_freshness = chain::freshness(s.teleop.link, comm::Direction::E2F);
    chain::FollowerStation follower(*p.rig, link.follower(), clock, fc);
    follower.holdCurrentPose();
    follower.setProfile(&fprof);
    expert::HapticDevice dev;
    chain::OperatorContext ctx;
    ctx.sTp_script = p.rig->sTw() * p.models.phantom->wTp;
    auto op = chain::makeScriptedOperator(s, ctx);
    chain::ExpertStation expert(s.teleop, p.expert, link.expert(), clock, dev, *op, nullptr);
    expert.setProfile(&eprof);
    state.ResumeTiming();
    const utime_t dt = 1000, t_end = fromSeconds(s.teleop.duration_s);
    for (utime_t now = 0; now < t_end; now += dt) {
      clock.set(now);
      double c0 = chain::CpuProfile::now();
      expert.tick(now);
      double c1 = chain::CpuProfile::now();
      link.pump();
      double c2 = chain::CpuProfile::now();
      follower.step(now);
      double c3 = chain::CpuProfile::now();
      link.pump();
      t_expert += c1 - c0;
      t_link += (c2 - c1) + (chain::CpuProfile::now() - c3);
      t_follower += c3 - c2;
    }
    sim_s += s.teleop.duration_s;
  }
  // the live frames are integrated into the sweep volume by the expert's US_FRAME handler, which
  // runs inside the link pump: count it for the expert
  const double live = eprof.cpu_s["live_integration"];
  state.counters["expert_ms_per_sim_s"] = msPerSimS(t_expert + live, sim_s);
  state.counters["follower_ms_per_sim_s"] = msPerSimS(t_follower, sim_s);
  state.counters["link_ms_per_sim_s"] = msPerSimS(t_link - live, sim_s);
  state.counters["x_real_time"] = sim_s / (t_expert + t_follower + t_link);
  for (const auto& [part, cpu] : fprof.cpu_s) state.counters["follower." + part] = msPerSimS(cpu, sim_s);
  for (const auto& [part, cpu] : eprof.cpu_s) state.counters["expert." + part] = msPerSimS(cpu, sim_s);
}
BENCHMARK(BM_TeleopPhase)->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
