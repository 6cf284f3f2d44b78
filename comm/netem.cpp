#include "comm/netem.hpp"

#include <sys/select.h>

#include <algorithm>
#include <cerrno>
#include <sstream>

#include "vhmmt_msgs/link_stats_t.hpp"

namespace vhmmt::comm {

unsigned waitReadable(const int* fds, int n, utime_t timeout_us) {
  fd_set set;
  FD_ZERO(&set);
  int maxfd = -1;
  for (int i = 0; i < n; ++i) {
    FD_SET(fds[i], &set);
    maxfd = std::max(maxfd, fds[i]);
  }
  timeout_us = std::max<utime_t>(0, timeout_us);
  timeval tv{static_cast<time_t>(timeout_us / 1000000), static_cast<suseconds_t>(timeout_us % 1000000)};
  const int r = select(maxfd + 1, &set, nullptr, nullptr, &tv);
  if (r <= 0) return 0;
  unsigned mask = 0;
  for (int i = 0; i < n; ++i)
    if (FD_ISSET(fds[i], &set)) mask |= 1u << i;
  return mask;
}

NetemRelay::NetemRelay(const std::string& expert_url, const std::string& follower_url, const LinkConfig& cfg,
                       uint64_t seed)
    : expert_(std::make_unique<Transport>(expert_url)),
      follower_(std::make_unique<Transport>(follower_url)),
      relay_(std::make_unique<Relay>(*expert_, *follower_, cfg, seed, clock_, true)),
      started_(clock_.now()) {}

size_t NetemRelay::pollOnce(utime_t max_wait_us) {
  size_t n = relay_->releaseDue();
  const utime_t next = relay_->nextRelease();
  utime_t wait = max_wait_us;
  if (next != DelayLine::kNever) wait = std::min(wait, next - clock_.now());
  const int fds[2] = {expert_->fileno(), follower_->fileno()};
  const unsigned ready = wait > 0 ? waitReadable(fds, 2, wait) : waitReadable(fds, 2, 0);
  if (ready & 1u) expert_->drain(10000);
  if (ready & 2u) follower_->drain(10000);
  n += relay_->releaseDue();
  return n;
}

void NetemRelay::run(const std::atomic<bool>& stop, utime_t duration_us, utime_t stats_period_us,
                     const std::function<void(NetemRelay&)>& on_stats) {
  const utime_t t0 = clock_.now();
  utime_t next_stats = t0 + stats_period_us;
  while (!stop.load()) {
    const utime_t now = clock_.now();
    if (duration_us > 0 && now - t0 >= duration_us) break;
    utime_t wait = 20000;
    if (stats_period_us > 0) wait = std::min(wait, next_stats - now);
    pollOnce(std::max<utime_t>(0, wait));
    if (stats_period_us > 0 && clock_.now() >= next_stats) {
      if (on_stats) on_stats(*this);
      next_stats += stats_period_us;
    }
  }
}

void NetemRelay::publishStats() {
  for (int dir = 0; dir < 2; ++dir) {
    const DelayStats& st = dir == 0 ? relay_->e2f().stats() : relay_->f2e().stats();
    vhmmt_msgs::link_stats_t m{};
    m.utime = clock_.now();
    m.source = "netem";
    m.direction = dir == 0 ? "e2f" : "f2e";
    m.received = static_cast<int64_t>(st.received);
    m.delivered = static_cast<int64_t>(st.delivered);
    m.dropped_loss = static_cast<int64_t>(st.dropped_loss);
    m.dropped_queue = static_cast<int64_t>(st.dropped_queue);
    m.bytes = static_cast<int64_t>(st.bytes_out);
    m.delay_mean_ms = st.meanDelayUs() / 1000.0;
    expert_->publish(ch::kLinkStats, m);
    follower_->publish(ch::kLinkStats, m);
  }
}

std::string NetemRelay::statsLine() const {
  std::ostringstream os;
  os << "netem: " << toSeconds(clock_.now() - started_) << " s; " << relay_->describe()
     << "; queued e2f " << relay_->e2f().queued() << " f2e " << relay_->f2e().queued();
  return os.str();
}

}  // namespace vhmmt::comm
