// The link between the expert side and the follower side: a Relay that takes messages from one
// LCM transport, passes them through a DelayLine per direction and republishes them on the other.
//
// - Real time (`vhmmt netem`): two udpm URLs, WallClock, arrival = LCM's receive time.
// - Lockstep (`LockstepLink`): two private memq:// instances, SimClock, pumped by the runner.
// Direction is decided by channel name (LinkConfig::e2f_channels / f2e_channels), so a relay
// never picks up its own republished messages.
#pragma once

#include <memory>
#include <regex>
#include <string>
#include <unordered_map>

#include "comm/channels.hpp"
#include "comm/delay_line.hpp"
#include "comm/transport.hpp"

namespace vhmmt::comm {

struct LinkConfig {
  LinkParams e2f, f2e;  ///< expert-to-follower, follower-to-expert
  std::string e2f_channels = channelRegex(Direction::E2F);
  std::string f2e_channels = channelRegex(Direction::F2E);
  std::string channels = ".*";  ///< extra filter: only matching channels are relayed at all

  /// Same settings both ways.
  static LinkConfig symmetric(const LinkParams& p) {
    LinkConfig c;
    c.e2f = c.f2e = p;
    return c;
  }
  /// Reads a `link:` section: shared keys (LinkParams::fromConfig) at the top, optional
  /// `e2f:` / `f2e:` maps overriding them per direction, optional `e2f_channels`,
  /// `f2e_channels`, `channels` regexes.
  static LinkConfig fromConfig(const Config& c);
};

class Relay {
 public:
  /// `expert`, `follower` must outlive the relay. `use_recv_time`: stamp arrival with LCM's
  /// receive time (real time); otherwise with clock.now() at handling (lockstep).
  Relay(Transport& expert, Transport& follower, const LinkConfig& cfg, uint64_t seed, const Clock& clock,
        bool use_recv_time);
  ~Relay();

  /// Publishes every message due at clock.now() on the far side. Returns how many.
  size_t releaseDue();
  /// Earliest pending release over both directions (DelayLine::kNever if none).
  utime_t nextRelease() const;

  DelayLine& e2f() { return e2f_; }
  DelayLine& f2e() { return f2e_; }
  const DelayLine& e2f() const { return e2f_; }
  const DelayLine& f2e() const { return f2e_; }
  uint64_t filtered() const { return filtered_; }   ///< messages not relayed (channel filter)
  uint64_t publishErrors() const { return publish_errors_; }
  std::string describe() const;

 private:
  bool pass(const std::string& channel);

  Transport& expert_;
  Transport& follower_;
  LinkConfig cfg_;
  const Clock& clock_;
  bool use_recv_time_;
  DelayLine e2f_, f2e_;
  std::regex filter_;
  bool filter_all_ = true;
  std::unordered_map<std::string, bool> filter_cache_;
  Transport::SubId sub_e_ = 0, sub_f_ = 0;
  uint64_t filtered_ = 0, publish_errors_ = 0;
};

/// The in-process link for the lockstep runner: two private memq:// LCM instances (expert side,
/// follower side) joined by a Relay on the simulated clock.
///
/// Use: expert-side code publishes/subscribes on expert(), follower-side code on follower().
/// Call pump() once per simulated tick after the tick's publishers ran. A message published at
/// simulated time t is delivered to the other side's subscribers during the first pump() with
/// clock.now() >= t + delay (+ jitter), i.e. exactly at t + delay if pumps fall on it (call
/// pump() at nextDelivery() to make any delay exact).
class LockstepLink {
 public:
  LockstepLink(const LinkConfig& cfg, uint64_t seed, const Clock& clock);

  Transport& expert() { return *expert_; }
  Transport& follower() { return *follower_; }

  /// Moves everything published since the last pump into the delay lines (stamped now), releases
  /// what is due, and dispatches it to subscribers on both sides. Returns messages delivered.
  size_t pump();
  /// Earliest time a queued message becomes due (DelayLine::kNever if none).
  utime_t nextDelivery() const { return relay_->nextRelease(); }

  const DelayStats& statsE2F() const { return relay_->e2f().stats(); }
  const DelayStats& statsF2E() const { return relay_->f2e().stats(); }
  Relay& relay() { return *relay_; }
  /// pump() skips the system call when nothing was published through expert()/follower() since
  /// the last pump. Set true if code publishes on the raw lcm() instances directly.
  void setPollAlways(bool on) { poll_always_ = on; }

 private:
  const Clock& clock_;
  bool poll_always_ = false;
  uint64_t seen_e_ = ~0ull, seen_f_ = ~0ull;
  std::unique_ptr<Transport> expert_, follower_;
  std::unique_ptr<Relay> relay_;
};

}  // namespace vhmmt::comm
