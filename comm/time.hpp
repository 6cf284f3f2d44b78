// Time in vhmmt: int64 microseconds ("utime", as LCM). Simulated in lockstep mode, wall clock
// in real-time mode.
#pragma once

#include <chrono>
#include <cstdint>

namespace vhmmt {

using utime_t = int64_t;  ///< microseconds

constexpr utime_t kUsPerS = 1000000;
inline constexpr double toSeconds(utime_t us) { return static_cast<double>(us) * 1e-6; }
inline constexpr utime_t fromSeconds(double s) { return static_cast<utime_t>(s * 1e6 + (s >= 0 ? 0.5 : -0.5)); }

/// Wall-clock microseconds since the epoch (real-time mode).
inline utime_t wallNowUs() {
  using namespace std::chrono;
  return duration_cast<microseconds>(system_clock::now().time_since_epoch()).count();
}

/// A clock that is either the simulation's (set by the lockstep scheduler) or the wall clock.
class Clock {
 public:
  virtual ~Clock() = default;
  virtual utime_t now() const = 0;
};

class SimClock : public Clock {
 public:
  utime_t now() const override { return t_; }
  void set(utime_t t) { t_ = t; }
  void advance(utime_t dt) { t_ += dt; }

 private:
  utime_t t_ = 0;
};

class WallClock : public Clock {
 public:
  utime_t now() const override { return wallNowUs(); }
};

}  // namespace vhmmt
