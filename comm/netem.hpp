// Real-time network emulator: a Relay between two LCM URLs on the wall clock, driven by a poll
// loop that sleeps until the next message arrives or falls due (used by `vhmmt netem`).
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>

#include "comm/link.hpp"

namespace vhmmt::comm {

/// Waits until one of `fds` is readable or `timeout_us` passes. Returns a bitmask of the ready
/// fds (bit i for fds[i]); 0 on timeout or EINTR.
unsigned waitReadable(const int* fds, int n, utime_t timeout_us);

class NetemRelay {
 public:
  /// `expert_url` is the expert side (--from), `follower_url` the follower side (--to).
  NetemRelay(const std::string& expert_url, const std::string& follower_url, const LinkConfig& cfg, uint64_t seed);

  /// Releases what is due, waits for traffic at most `max_wait_us` (less if a release is due
  /// sooner), handles it, releases again. Returns messages delivered.
  size_t pollOnce(utime_t max_wait_us);
  /// Runs until `stop` is set (or `duration_us` > 0 has passed); calls `on_stats` every
  /// `stats_period_us` (> 0).
  void run(const std::atomic<bool>& stop, utime_t duration_us = 0, utime_t stats_period_us = 0,
           const std::function<void(NetemRelay&)>& on_stats = {});
  /// Publishes one link_stats_t per direction on LINK_STATS on both sides.
  void publishStats();

  Transport& expert() { return *expert_; }
  Transport& follower() { return *follower_; }
  const Relay& relay() const { return *relay_; }
  /// "netem: <elapsed> s; e2f: ...; f2e: ...".
  std::string statsLine() const;

 private:
  WallClock clock_;
  std::unique_ptr<Transport> expert_, follower_;
  std::unique_ptr<Relay> relay_;
  utime_t started_;
};

}  // namespace vhmmt::comm
