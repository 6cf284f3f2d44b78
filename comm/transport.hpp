// LCM transport: publish and subscribe typed (lcm-gen) or raw messages on one LCM URL.
//
// Works with `memq://` (in-process, private to this instance) and
// `udpm://239.255.76.67:7667?ttl=0` (multicast that stays on the host). Typed subscriptions
// decode themselves so that undecodable messages (wrong fingerprint, truncated, trailing bytes)
// are counted per channel instead of being printed and dropped by LCM.
#pragma once

#include <lcm/lcm-cpp.hpp>

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "comm/time.hpp"
#include "vhmmt_msgs/depth_frame_t.hpp"
#include "vhmmt_msgs/point_cloud_t.hpp"
#include "vhmmt_msgs/rgb_frame_t.hpp"
#include "vhmmt_msgs/sweep_frame_t.hpp"
#include "vhmmt_msgs/us_frame_t.hpp"

namespace vhmmt::comm {

/// Called for every received message on a matching channel. `recv_utime` is LCM's receive time
/// (wall clock, us).
using RawHandler = std::function<void(const std::string& channel, const uint8_t* data, size_t size,
                                      utime_t recv_utime)>;
/// Called when a typed subscription could not decode a message (`size` bytes on `channel`).
using DecodeErrorHandler = std::function<void(const std::string& channel, size_t size)>;

/// Messages that end in a variable-length array: bytes per element (0: no such array). The
/// array's int32 length is the last fixed field, at a fixed offset.
template <class T>
struct TrailingArray {
  static constexpr size_t elem_bytes = 0;
};
template <> struct TrailingArray<vhmmt_msgs::us_frame_t> { static constexpr size_t elem_bytes = 1; };
template <> struct TrailingArray<vhmmt_msgs::sweep_frame_t> { static constexpr size_t elem_bytes = 1; };
template <> struct TrailingArray<vhmmt_msgs::rgb_frame_t> { static constexpr size_t elem_bytes = 1; };
template <> struct TrailingArray<vhmmt_msgs::depth_frame_t> { static constexpr size_t elem_bytes = 4; };
template <> struct TrailingArray<vhmmt_msgs::point_cloud_t> { static constexpr size_t elem_bytes = 12; };

/// True unless the declared trailing-array length cannot fit in the bytes that follow it.
/// lcm-gen's decode resizes the array to the declared length BEFORE checking the buffer: a
/// negative length throws std::length_error, 2^31 allocates gigabytes (found by fuzzing).
template <class T>
bool trailingArrayFits(const void* data, size_t size) {
  constexpr size_t elem = TrailingArray<T>::elem_bytes;
  if constexpr (elem == 0) {
    return true;
  } else {
    static const size_t off = static_cast<size_t>(T{}.getEncodedSize()) - 4;  // fingerprint included
    if (size < off + 4) return true;  // too short: decode fails on its own
    const auto* d = static_cast<const uint8_t*>(data) + off;
    const int32_t n = static_cast<int32_t>(uint32_t(d[0]) << 24 | uint32_t(d[1]) << 16 |
                                           uint32_t(d[2]) << 8 | uint32_t(d[3]));
    return n >= 0 && static_cast<uint64_t>(n) * elem <= size - off - 4;
  }
}

/// Decodes an LCM message strictly: the fingerprint must match and the encoded size must equal
/// `size` exactly; array lengths must fit the buffer. Returns false otherwise (never throws).
template <class T>
bool decodeStrict(const void* data, size_t size, T& out) {
  if (size > static_cast<size_t>(INT32_MAX)) return false;
  if (!trailingArrayFits<T>(data, size)) return false;
  try {
    const int n = out.decode(data, 0, static_cast<int>(size));
    return n >= 0 && static_cast<size_t>(n) == size;
  } catch (const std::exception&) {  // e.g. std::bad_alloc on a hostile length lcm-gen accepts
    return false;
  }
}

/// Encodes an LCM message into a byte vector.
template <class T>
std::vector<uint8_t> encode(const T& msg) {
  std::vector<uint8_t> buf(static_cast<size_t>(msg.getEncodedSize()));
  if (msg.encode(buf.data(), 0, static_cast<int>(buf.size())) < 0)
    throw std::runtime_error("LCM encode failed");
  return buf;
}

/// Throws ConfigError unless a udpm URL keeps its multicast on this host: ttl absent (LCM's
/// default, 0) or 0. Other URLs pass. Transport calls it before LCM opens a socket.
void checkLcmUrl(const std::string& url);

class Transport {
 public:
  using SubId = int;

  /// Opens `url`. @throws vhmmt::ConfigError naming the URL if LCM cannot open it, or if a udpm URL
  /// sets a ttl other than 0 (multicast must stay on this host).
  explicit Transport(const std::string& url);
  ~Transport();
  Transport(const Transport&) = delete;
  Transport& operator=(const Transport&) = delete;

  const std::string& url() const { return url_; }
  /// The underlying instance, for subscriptions. Publish through publish()/publishRaw(): a
  /// LockstepLink only looks for traffic that went through them.
  lcm::LCM& lcm() { return *lcm_; }

  /// Publishes raw bytes. Returns 0 on success (LCM's convention).
  int publishRaw(const std::string& channel, const void* data, size_t size);
  template <class T>
  int publish(const std::string& channel, const T& msg) {
    ++published_;
    return lcm_->publish(channel, &msg);
  }
  /// Messages published through this Transport (lets LockstepLink skip polling when idle).
  uint64_t publishedCount() const { return published_; }

  /// Subscribes to channels matching `regex` (LCM semantics: whole-name match).
  /// `queue_capacity` is LCM's per-subscription receive queue (default LCM is 30; a relay at
  /// kHz rates needs more).
  SubId subscribeRaw(const std::string& regex, RawHandler handler, int queue_capacity = 1000);

  /// Typed subscription; messages that do not decode strictly go to `on_error` (and are counted).
  template <class T>
  SubId subscribe(const std::string& regex,
                  std::function<void(const std::string& channel, const T& msg, utime_t recv_utime)> handler,
                  DecodeErrorHandler on_error = {}, int queue_capacity = 1000) {
    auto msg = std::make_shared<T>();
    return subscribeRaw(
        regex,
        [this, msg, handler = std::move(handler), on_error = std::move(on_error)](
            const std::string& ch, const uint8_t* data, size_t size, utime_t t) {
          if (!decodeStrict(data, size, *msg)) {
            ++decode_errors_[ch];
            if (on_error) on_error(ch, size);
            return;
          }
          handler(ch, *msg, t);
        },
        queue_capacity);
  }

  void unsubscribe(SubId id);

  /// Handles at most one message, waiting up to `timeout_us` (0 = poll). Returns 1 if one was
  /// handled, 0 on timeout, < 0 on error.
  int handleTimeoutUs(utime_t timeout_us);
  /// As LCM's handleTimeout (milliseconds).
  int handleTimeout(int timeout_ms) { return handleTimeoutUs(static_cast<utime_t>(timeout_ms) * 1000); }
  /// Handles every message already pending without blocking (at most `max`). Returns the count.
  int drain(int max = 1000000);
  /// True if a message is waiting (never blocks).
  bool pending();
  int fileno() { return lcm_->getFileno(); }

  /// Undecodable messages seen by typed subscriptions, per channel.
  const std::map<std::string, uint64_t>& decodeErrors() const { return decode_errors_; }
  uint64_t decodeErrorsTotal() const;

 private:
  struct Sub;
  static void onMessage(const lcm_recv_buf_t* rbuf, const char* channel, void* user);

  std::string url_;
  std::unique_ptr<lcm::LCM> lcm_;
  std::map<SubId, std::unique_ptr<Sub>> subs_;
  SubId next_id_ = 1;
  std::map<std::string, uint64_t> decode_errors_;
  uint64_t published_ = 0;
};

}  // namespace vhmmt::comm
