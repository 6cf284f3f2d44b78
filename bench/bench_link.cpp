// The link's hot paths: what the delay line / relay adds at zero configured delay (median, p99 as
// counters), the in-process lockstep path, and ultrasound-frame (256 x 384 bytes) throughput via
// memq. Real-udpm end-to-end numbers come from tests/comm/netem_udpm_slow_test.sh (linkprobe).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <vector>

#include "comm/link.hpp"
#include "comm/netem.hpp"
#include "vhmmt_msgs/goal_pose_t.hpp"
#include "vhmmt_msgs/us_frame_t.hpp"

using namespace vhmmt;
using namespace vhmmt::comm;

namespace {
using steady = std::chrono::steady_clock;

vhmmt_msgs::goal_pose_t goal(int64_t seq) {
  vhmmt_msgs::goal_pose_t g{};
  g.seq = seq;
  g.position[0] = 0.4;
  g.position[2] = 0.3;
  g.orientation[0] = 1;
  g.mode = 4;
  return g;
}

void percentiles(benchmark::State& st, std::vector<double>& ns) {
  if (ns.empty()) return;
  std::sort(ns.begin(), ns.end());
  st.counters["median_us"] = ns[ns.size() / 2] * 1e-3;
  st.counters["p99_us"] = ns[std::min(ns.size() - 1, ns.size() * 99 / 100)] * 1e-3;
}
}  // namespace

// DelayLine push + release of one 94-byte goal at zero delay.
static void BM_DelayLineZeroDelay(benchmark::State& st) {
  DelayLine dl(LinkParams{}, 1);
  auto bytes = encode(goal(0));
  utime_t t = 0;
  size_t n = 0;
  for (auto _ : st) {
    dl.push("GOAL_POSE", bytes.data(), bytes.size(), ++t);
    n += dl.release(t, [](const Packet& p) { benchmark::DoNotOptimize(p.data.data()); });
  }
  st.SetItemsProcessed(static_cast<int64_t>(n));
}
BENCHMARK(BM_DelayLineZeroDelay);

// Same with jitter, reordering and bursty loss enabled (the random draws and the heap).
static void BM_DelayLineJitterLoss(benchmark::State& st) {
  LinkParams p;
  p.delay_us = 100000;
  p.jitter_us = 5000;
  p.reorder = true;
  p.loss = 0.05;
  p.burst = 3;
  DelayLine dl(p, 1);
  auto bytes = encode(goal(0));
  utime_t t = 0;
  for (auto _ : st) {
    t += 1000;
    dl.push("GOAL_POSE", bytes.data(), bytes.size(), t);
    dl.release(t, [](const Packet& pk) { benchmark::DoNotOptimize(pk.data.data()); });
  }
  st.SetItemsProcessed(st.iterations());
}
BENCHMARK(BM_DelayLineJitterLoss);

// Lockstep path: expert publishes a goal on memq, pump(), follower subscriber decodes it.
static void BM_LockstepGoalRoundTrip(benchmark::State& st) {
  SimClock clock;
  LockstepLink link(LinkConfig{}, 1, clock);
  int64_t got = 0;
  link.follower().subscribe<vhmmt_msgs::goal_pose_t>(
      "GOAL_POSE", [&](const std::string&, const vhmmt_msgs::goal_pose_t& g, utime_t) { got += g.seq >= 0; });
  std::vector<double> ns;
  ns.reserve(1 << 20);
  int64_t i = 0;
  for (auto _ : st) {
    const auto a = steady::now();
    clock.advance(1000);
    link.expert().publish("GOAL_POSE", goal(i++));
    link.pump();
    if (ns.size() < ns.capacity()) ns.push_back(std::chrono::duration<double, std::nano>(steady::now() - a).count());
  }
  if (got != i) st.SkipWithError("lost messages");
  st.SetItemsProcessed(i);
  percentiles(st, ns);
}
BENCHMARK(BM_LockstepGoalRoundTrip);

// A lockstep tick with nothing to do (the cost every simulated ms pays).
static void BM_LockstepIdlePump(benchmark::State& st) {
  SimClock clock;
  LockstepLink link(LinkConfig{}, 1, clock);
  for (auto _ : st) {
    clock.advance(1000);
    benchmark::DoNotOptimize(link.pump());
  }
}
BENCHMARK(BM_LockstepIdlePump);

// Real-time relay core (NetemRelay on two memq instances, zero delay): latency it adds between
// publish on the expert side and dispatch on the follower side (select + copy + republish).
static void BM_RelayAddedLatencyZeroDelay(benchmark::State& st) {
  NetemRelay relay("memq://", "memq://", LinkConfig{}, 1);
  int64_t got = 0;
  relay.follower().subscribe<vhmmt_msgs::goal_pose_t>(
      "GOAL_POSE", [&](const std::string&, const vhmmt_msgs::goal_pose_t&, utime_t) { ++got; });
  std::vector<double> ns;
  ns.reserve(1 << 20);
  int64_t i = 0;
  for (auto _ : st) {
    const auto a = steady::now();
    relay.expert().publish("GOAL_POSE", goal(i++));
    relay.pollOnce(0);
    relay.follower().drain();
    if (ns.size() < ns.capacity()) ns.push_back(std::chrono::duration<double, std::nano>(steady::now() - a).count());
  }
  if (got != i) st.SkipWithError("lost messages");
  st.SetItemsProcessed(i);
  percentiles(st, ns);
}
BENCHMARK(BM_RelayAddedLatencyZeroDelay);

// Baseline for the above: publish + handle on one memq instance, no relay.
static void BM_MemqGoalBaseline(benchmark::State& st) {
  Transport t("memq://");
  int64_t got = 0;
  t.subscribe<vhmmt_msgs::goal_pose_t>("GOAL_POSE",
                                       [&](const std::string&, const vhmmt_msgs::goal_pose_t&, utime_t) { ++got; });
  std::vector<double> ns;
  ns.reserve(1 << 20);
  int64_t i = 0;
  for (auto _ : st) {
    const auto a = steady::now();
    t.publish("GOAL_POSE", goal(i++));
    t.drain();
    if (ns.size() < ns.capacity()) ns.push_back(std::chrono::duration<double, std::nano>(steady::now() - a).count());
  }
  st.SetItemsProcessed(i);
  percentiles(st, ns);
}
BENCHMARK(BM_MemqGoalBaseline);

// Ultrasound frames 256 x 384 (98 kB): encode, memq, strict decode; messages/s and bytes/s.
static void BM_UsFrameMemq(benchmark::State& st) {
  Transport t("memq://");
  vhmmt_msgs::us_frame_t f{};
  f.width = 256;
  f.height = 384;
  f.num_pixels = 256 * 384;
  f.pixels.assign(f.num_pixels, 128);
  f.spacing[0] = f.spacing[1] = 1.5e-4;
  f.sTi.orientation[0] = 1;
  int64_t got = 0;
  t.subscribe<vhmmt_msgs::us_frame_t>("US_FRAME",
                                      [&](const std::string&, const vhmmt_msgs::us_frame_t& m, utime_t) { got += m.num_pixels > 0; });
  for (auto _ : st) {
    ++f.seq;
    t.publish("US_FRAME", f);
    t.drain();
  }
  if (got != static_cast<int64_t>(st.iterations())) st.SkipWithError("lost frames");
  st.SetItemsProcessed(st.iterations());
  st.SetBytesProcessed(st.iterations() * static_cast<int64_t>(f.getEncodedSize()));
}
BENCHMARK(BM_UsFrameMemq);

// The same frames through the lockstep link (two memq instances + delay line copy).
static void BM_UsFrameLockstep(benchmark::State& st) {
  SimClock clock;
  LockstepLink link(LinkConfig{}, 1, clock);
  vhmmt_msgs::us_frame_t f{};
  f.width = 256;
  f.height = 384;
  f.num_pixels = 256 * 384;
  f.pixels.assign(f.num_pixels, 128);
  f.sTi.orientation[0] = 1;
  int64_t got = 0;
  link.expert().subscribe<vhmmt_msgs::us_frame_t>(
      "US_FRAME", [&](const std::string&, const vhmmt_msgs::us_frame_t& m, utime_t) { got += m.num_pixels > 0; });
  for (auto _ : st) {
    ++f.seq;
    clock.advance(1000);
    link.follower().publish("US_FRAME", f);
    link.pump();
  }
  if (got != static_cast<int64_t>(st.iterations())) st.SkipWithError("lost frames");
  st.SetItemsProcessed(st.iterations());
  st.SetBytesProcessed(st.iterations() * static_cast<int64_t>(f.getEncodedSize()));
}
BENCHMARK(BM_UsFrameLockstep);

BENCHMARK_MAIN();
