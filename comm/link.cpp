#include "comm/link.hpp"

#include <poll.h>

#include <sstream>

namespace vhmmt::comm {

LinkConfig LinkConfig::fromConfig(const Config& c) {
  LinkConfig out;
  // shared keys at the top level, per-direction maps override them
  const char* shared[] = {"delay_ms", "jitter_ms", "jitter", "reorder", "loss", "burst",
                          "gilbert_elliott", "bandwidth_kbps", "queue_limit_kb"};
  bool any_shared = false;
  for (auto k : shared) any_shared |= c.has(k);
  LinkParams base = any_shared ? LinkParams::fromConfig(c) : LinkParams{};
  out.e2f = c.has("e2f") ? LinkParams::fromConfig(c.child("e2f"), base) : base;
  out.f2e = c.has("f2e") ? LinkParams::fromConfig(c.child("f2e"), base) : base;
  out.e2f_channels = c.getString("e2f_channels", out.e2f_channels);
  out.f2e_channels = c.getString("f2e_channels", out.f2e_channels);
  out.channels = c.getString("channels", out.channels);
  for (auto key : {"e2f_channels", "f2e_channels", "channels"}) {
    try {
      std::regex r(c.getString(key, ".*"));
    } catch (const std::regex_error& e) {
      c.fail(key, std::string("not a valid regex: ") + e.what());
    }
  }
  return out;
}

Relay::Relay(Transport& expert, Transport& follower, const LinkConfig& cfg, uint64_t seed, const Clock& clock,
             bool use_recv_time)
    : expert_(expert),
      follower_(follower),
      cfg_(cfg),
      clock_(clock),
      use_recv_time_(use_recv_time),
      e2f_(cfg.e2f, deriveSeed(seed, 0)),
      f2e_(cfg.f2e, deriveSeed(seed, 1)) {
  filter_all_ = cfg.channels.empty() || cfg.channels == ".*";
  if (!filter_all_) filter_ = std::regex(cfg.channels);
  sub_e_ = expert_.subscribeRaw(
      cfg.e2f_channels,
      [this](const std::string& ch, const uint8_t* d, size_t n, utime_t t) {
        if (!pass(ch)) return;
        e2f_.push(ch, d, n, use_recv_time_ ? t : clock_.now());
      },
      100000);
  sub_f_ = follower_.subscribeRaw(
      cfg.f2e_channels,
      [this](const std::string& ch, const uint8_t* d, size_t n, utime_t t) {
        if (!pass(ch)) return;
        f2e_.push(ch, d, n, use_recv_time_ ? t : clock_.now());
      },
      100000);
}

Relay::~Relay() {
  expert_.unsubscribe(sub_e_);
  follower_.unsubscribe(sub_f_);
}

bool Relay::pass(const std::string& channel) {
  if (filter_all_) return true;
  auto it = filter_cache_.find(channel);
  if (it == filter_cache_.end()) it = filter_cache_.emplace(channel, std::regex_match(channel, filter_)).first;
  if (!it->second) ++filtered_;
  return it->second;
}

size_t Relay::releaseDue() {
  const utime_t now = clock_.now();
  size_t n = e2f_.release(now, [this](const Packet& p) {
    if (follower_.publishRaw(p.channel, p.data.data(), p.data.size()) != 0) ++publish_errors_;
  });
  n += f2e_.release(now, [this](const Packet& p) {
    if (expert_.publishRaw(p.channel, p.data.data(), p.data.size()) != 0) ++publish_errors_;
  });
  return n;
}

utime_t Relay::nextRelease() const { return std::min(e2f_.nextRelease(), f2e_.nextRelease()); }

std::string Relay::describe() const {
  std::ostringstream os;
  os << "e2f: " << e2f_.stats().describe() << "; f2e: " << f2e_.stats().describe();
  if (filtered_) os << "; filtered " << filtered_;
  if (publish_errors_) os << "; publish errors " << publish_errors_;
  return os.str();
}

LockstepLink::LockstepLink(const LinkConfig& cfg, uint64_t seed, const Clock& clock)
    : clock_(clock),
      expert_(std::make_unique<Transport>("memq://")),
      follower_(std::make_unique<Transport>("memq://")),
      relay_(std::make_unique<Relay>(*expert_, *follower_, cfg, seed, clock, false)) {}

size_t LockstepLink::pump() {
  // Each round: capture what both sides published (stamped now) and dispatch pending deliveries
  // to their subscribers, then release what is due onto the other side. Subscribers that publish
  // from a callback get their messages captured in the same pump, with the same time stamp.
  size_t delivered = 0;
  for (int round = 0; round < 64; ++round) {
    // one poll() for both sides: an idle tick costs a single system call
    // and none at all when nothing was published through either Transport since the last look
    const uint64_t pe = expert_->publishedCount(), pf = follower_->publishedCount();
    const bool maybe = poll_always_ || pe != seen_e_ || pf != seen_f_;
    seen_e_ = pe;
    seen_f_ = pf;
    pollfd p[2] = {{expert_->fileno(), POLLIN, 0}, {follower_->fileno(), POLLIN, 0}};
    int handled = 0;
    if (maybe && poll(p, 2, 0) > 0) {
      if (p[0].revents & POLLIN) handled += expert_->drain();
      if (p[1].revents & POLLIN) handled += follower_->drain();
    }
    const size_t released = relay_->releaseDue();
    delivered += released;
    if (handled == 0 && released == 0) break;
  }
  return delivered;
}

}  // namespace vhmmt::comm
