#include "comm/transport.hpp"

#include <poll.h>

#include <algorithm>
#include <cerrno>

#include "comm/config.hpp"

namespace vhmmt::comm {

void checkLcmUrl(const std::string& url) {
  if (url.rfind("udpm://", 0) != 0) return;
  const size_t q = url.find('?');
  for (size_t at = q; at != std::string::npos && at + 1 < url.size(); at = url.find('&', at + 1)) {
    const std::string kv = url.substr(at + 1, url.find('&', at + 1) - at - 1);
    if (kv.rfind("ttl=", 0) == 0 && kv != "ttl=0")
      throw ConfigError("LCM URL '" + url + "': " + kv + " would send multicast beyond this host; use ttl=0");
  }
}

struct Transport::Sub {
  RawHandler handler;
  lcm_subscription_t* lcm_sub = nullptr;
};

Transport::Transport(const std::string& url) : url_(url), lcm_((checkLcmUrl(url), std::make_unique<lcm::LCM>(url))) {
  if (!lcm_->good())
    throw ConfigError("LCM: cannot open URL '" + url +
                             "' (for udpm: is there a route for 224.0.0.0/4, e.g. on lo?)");
}

Transport::~Transport() {
  for (auto& [id, s] : subs_)
    if (s->lcm_sub) lcm_unsubscribe(lcm_->getUnderlyingLCM(), s->lcm_sub);
  subs_.clear();
}

int Transport::publishRaw(const std::string& channel, const void* data, size_t size) {
  if (size > static_cast<size_t>(UINT32_MAX)) return -1;
  ++published_;
  return lcm_->publish(channel, data, static_cast<unsigned int>(size));
}

void Transport::onMessage(const lcm_recv_buf_t* rbuf, const char* channel, void* user) {
  auto* s = static_cast<Sub*>(user);
  static thread_local std::string ch;
  ch.assign(channel);
  s->handler(ch, static_cast<const uint8_t*>(rbuf->data), rbuf->data_size, rbuf->recv_utime);
}

Transport::SubId Transport::subscribeRaw(const std::string& regex, RawHandler handler, int queue_capacity) {
  auto s = std::make_unique<Sub>();
  s->handler = std::move(handler);
  s->lcm_sub = lcm_subscribe(lcm_->getUnderlyingLCM(), regex.c_str(), &Transport::onMessage, s.get());
  if (!s->lcm_sub)
    throw ConfigError("LCM: cannot subscribe to '" + regex + "' on " + url_ + " (not a valid channel regular expression?)");
  if (queue_capacity > 0) lcm_subscription_set_queue_capacity(s->lcm_sub, queue_capacity);
  const SubId id = next_id_++;
  subs_[id] = std::move(s);
  return id;
}

void Transport::unsubscribe(SubId id) {
  auto it = subs_.find(id);
  if (it == subs_.end()) return;
  lcm_unsubscribe(lcm_->getUnderlyingLCM(), it->second->lcm_sub);
  subs_.erase(it);
}

int Transport::handleTimeoutUs(utime_t timeout_us) {
  if (timeout_us < 0) timeout_us = 0;
  pollfd p{lcm_->getFileno(), POLLIN, 0};
  const timespec ts{static_cast<time_t>(timeout_us / 1000000), static_cast<long>(timeout_us % 1000000) * 1000};
  const int r = ppoll(&p, 1, &ts, nullptr);
  if (r < 0) return errno == EINTR ? 0 : -1;
  if (r == 0) return 0;
  return lcm_->handle() == 0 ? 1 : -1;
}

bool Transport::pending() {
  pollfd p{lcm_->getFileno(), POLLIN, 0};
  return poll(&p, 1, 0) > 0;
}

int Transport::drain(int max) {
  int n = 0;
  while (n < max && handleTimeoutUs(0) > 0) ++n;
  return n;
}

uint64_t Transport::decodeErrorsTotal() const {
  uint64_t n = 0;
  for (auto& [c, k] : decode_errors_) n += k;
  return n;
}

}  // namespace vhmmt::comm
