// Newest-value hand-over between threads on moodycamel's lock-free queue (the paper's
// "fast, thread-safe, lock-less queue"): the producer pushes every value, the consumer drains
// the queue and keeps the last one. Values are copied whole by the queue (no torn reads).
// moodycamel keeps FIFO order per producer, so with ONE producer thread the last value
// dequeued is the newest pushed; with several producers "newest" is per producer only.
#pragma once

#include <concurrentqueue/concurrentqueue.h>

namespace vhmmt::ctrl {

template <class T>
class NewestQueue {
 public:
  /// Producer side (one thread).
  void push(const T& v) { q_.enqueue(v); }
  /// Consumer side (one thread): drain; true and out = newest value if anything was queued.
  bool popNewest(T& out) {
    bool got = false;
    T tmp;
    while (q_.try_dequeue(tmp)) {
      out = tmp;
      got = true;
    }
    return got;
  }
  size_t sizeApprox() const { return q_.size_approx(); }

 private:
  moodycamel::ConcurrentQueue<T> q_;
};

}  // namespace vhmmt::ctrl
