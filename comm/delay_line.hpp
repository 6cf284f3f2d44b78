// The delay line: one direction of the emulated network.
//
// As in the paper's experiments, every message is stored with its arrival time and released
// only when the configured delay has elapsed. On top: optional jitter (uniform or normal, with or
// without reordering), random (Bernoulli) or bursty (Gilbert-Elliott) loss, a bandwidth cap with
// a bounded transmit queue. Time comes from the caller (any Clock: simulated in lockstep, wall in
// real time); randomness from a seeded generator, so a run is reproducible from its seed.
#pragma once

#include <cstdint>
#include <functional>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "comm/config.hpp"
#include "comm/time.hpp"

namespace vhmmt::comm {

enum class JitterDist { Uniform, Normal };

struct LinkParams {
  utime_t delay_us = 0;        ///< one-way base delay
  utime_t jitter_us = 0;       ///< uniform: +-jitter_us; normal: standard deviation
  JitterDist jitter_dist = JitterDist::Uniform;
  bool reorder = false;        ///< false: jittered messages still leave in arrival order
  double loss = 0.0;           ///< mean loss rate [0, 1)
  double burst = 1.0;          ///< mean loss-burst length (messages); > 1 selects Gilbert-Elliott
  /// Explicit Gilbert-Elliott parameters (used if ge_p >= 0): P(good->bad), P(bad->good),
  /// loss probability in each state. Otherwise derived from loss/burst (loss 0 in good, 1 in bad).
  double ge_p = -1.0, ge_r = -1.0, ge_loss_good = 0.0, ge_loss_bad = 1.0;
  double bandwidth_bps = 0.0;  ///< 0 = unlimited; else serialisation time bytes*8/bandwidth
  uint64_t queue_limit_bytes = 0;  ///< bandwidth-limited backlog above which messages are dropped (0 = unlimited)
  /// Outages (silence windows: every message is dropped): random ones starting at
  /// outage_rate_hz (Poisson) and lasting U(outage_min_s, outage_max_s), plus fixed windows
  /// [start, end) in microseconds of the caller's clock.
  double outage_rate_hz = 0.0;
  double outage_min_s = 0.5, outage_max_s = 5.0;
  std::vector<std::pair<utime_t, utime_t>> outage_windows;
  /// Delay spikes: starting at spike_rate_hz (Poisson), lasting spike_duration_s, adding
  /// spike_delay_us to every message sent during the spike.
  double spike_rate_hz = 0.0;
  double spike_duration_s = 0.2;
  utime_t spike_delay_us = 200000;

  /// @throws std::invalid_argument naming the bad field.
  void validate() const;
  std::string describe() const;
  bool gilbertElliott() const { return ge_p >= 0.0 || burst > 1.0; }
  /// Long-run loss rate the parameters imply.
  double expectedLoss() const;

  /// Reads keys delay_ms, jitter_ms, jitter (uniform|normal), reorder, loss, burst,
  /// gilbert_elliott {p, r, loss_good, loss_bad}, bandwidth_kbps, queue_limit_kb,
  /// outages {rate_hz, min_s, max_s, windows: [[start_s, end_s], ...]},
  /// delay_spikes {rate_hz, duration_s, delay_ms}; missing keys
  /// keep `defaults`.
  static LinkParams fromConfig(const Config& c, const LinkParams& defaults);
  static LinkParams fromConfig(const Config& c) { return fromConfig(c, LinkParams()); }
};

struct Packet {
  std::string channel;
  std::vector<uint8_t> data;
  utime_t arrival = 0;   ///< when the message entered the line
  utime_t release = 0;   ///< when it leaves
  uint64_t id = 0;       ///< arrival order
};

struct DelayStats {
  uint64_t received = 0;       ///< messages pushed
  uint64_t delivered = 0;      ///< messages released
  uint64_t dropped_loss = 0;   ///< lost by the loss model
  uint64_t dropped_queue = 0;  ///< dropped because the bandwidth queue was full
  uint64_t dropped_outage = 0; ///< dropped during an outage (silence window)
  uint64_t spiked = 0;         ///< delayed by a delay spike
  uint64_t reordered = 0;      ///< released before an earlier-arrived message
  uint64_t bytes_in = 0, bytes_out = 0;
  int64_t delay_sum_us = 0, delay_min_us = INT64_MAX, delay_max_us = 0;
  double meanDelayUs() const { return delivered ? static_cast<double>(delay_sum_us) / delivered : 0.0; }
  std::string describe() const;
};

/// Deterministic random source (mt19937_64 is fully specified; the distributions here are ours,
/// so the sequence is identical on every platform).
class Rng {
 public:
  explicit Rng(uint64_t seed) : g_(seed) {}
  double uniform() { return static_cast<double>(g_() >> 11) * (1.0 / 9007199254740992.0); }  ///< [0,1)
  double normal();
  uint64_t next() { return g_(); }

 private:
  std::mt19937_64 g_;
  bool has_spare_ = false;
  double spare_ = 0.0;
};

/// Mixes a seed with a stream index (SplitMix64), for independent per-direction generators.
uint64_t deriveSeed(uint64_t seed, uint64_t stream);

class DelayLine {
 public:
  static constexpr utime_t kNever = INT64_MAX;

  explicit DelayLine(const LinkParams& p = {}, uint64_t seed = 1);

  /// Enqueues a message that arrived at `arrival`. Returns false if the link dropped it.
  bool push(const std::string& channel, const void* data, size_t size, utime_t arrival);
  bool push(Packet p);

  /// Time of the next release, kNever if empty.
  utime_t nextRelease() const { return heap_.empty() ? kNever : heap_.front().release; }
  /// Releases every message due at `now` (release <= now), in release order, ties in arrival
  /// order. Returns how many.
  size_t release(utime_t now, const std::function<void(const Packet&)>& out);

  size_t queued() const { return heap_.size(); }
  const DelayStats& stats() const { return stats_; }
  const LinkParams& params() const { return p_; }
  void resetStats() { stats_ = {}; }

 private:
  bool lose();
  utime_t jitter();
  bool inOutage(utime_t t);     // advances the random outage process to t
  utime_t spikeDelay(utime_t t);  // extra delay of a message sent at t
  double exponential(double rate_hz);  // s, from the fault generator

  LinkParams p_;
  Rng rng_;
  Rng fault_rng_;  // outages and spikes: their own stream, the loss/jitter sequence is unchanged
  bool faults_started_ = false;
  utime_t outage_start_ = 0, outage_end_ = 0, spike_start_ = 0, spike_end_ = 0;
  bool ge_bad_ = false;
  double ge_p_ = 0, ge_r_ = 0;
  utime_t busy_until_ = INT64_MIN;    ///< bandwidth model: link busy transmitting until
  utime_t last_release_ = INT64_MIN;  ///< for FIFO order without reorder
  uint64_t next_id_ = 0;
  uint64_t max_released_id_ = 0;
  bool any_released_ = false;
  std::vector<Packet> heap_;          ///< min-heap on (release, id)
  DelayStats stats_;
};

}  // namespace vhmmt::comm
