// One scheduler for every run: rate tasks on one clock. A task at `hz` fires on the first tick
// at or after each of its instants k / hz (k = 0, 1, 2, ...), whatever the tick period, so a
// rate that does not divide the control rate (300 Hz on a 1 kHz clock) keeps its mean rate
// exactly and never drifts. Deterministic: integer instants, no accumulated floating point.
#pragma once

#include <time.h>

#include <cmath>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "comm/time.hpp"

namespace vhmmt::chain {

class RateTimer {
 public:
  /// hz <= 0: never due.
  explicit RateTimer(double hz = 0.0, utime_t start = 0) : hz_(hz), start_(start) {}
  /// True once per instant, on the first call with now >= that instant (later instants that
  /// were skipped by a coarse clock fire once, not in a burst).
  bool due(utime_t now) {
    if (hz_ <= 0.0 || now < next()) return false;
    k_ = static_cast<int64_t>(std::floor(static_cast<double>(now - start_) * hz_ * 1e-6 + 1e-9)) + 1;
    return true;
  }
  /// The next instant (us).
  utime_t next() const { return start_ + static_cast<utime_t>(std::ceil(static_cast<double>(k_) * 1e6 / hz_ - 1e-6)); }
  double hz() const { return hz_; }
  int64_t fired() const { return k_; }

 private:
  double hz_;
  utime_t start_;
  int64_t k_ = 0;
};

/// CPU time of this thread spent per named part (s), for benchmarks: stations fill one only
/// when given one (setProfile), so a run without it reads no clock.
struct CpuProfile {
  std::map<std::string, double> cpu_s;
  /// This thread's CPU time (s).
  static double now() {
    timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
  }
};

/// Adds the CPU time of its scope to `part` of a profile (nothing if the profile is null).
class CpuScope {
 public:
  CpuScope(CpuProfile* p, const char* part) : p_(p), part_(part), t0_(p ? CpuProfile::now() : 0.0) {}
  ~CpuScope() {
    if (p_) p_->cpu_s[part_] += CpuProfile::now() - t0_;
  }
  CpuScope(const CpuScope&) = delete;
  CpuScope& operator=(const CpuScope&) = delete;

 private:
  CpuProfile* p_;
  const char* part_;
  double t0_;
};

/// Named rate tasks stepped in registration order at each tick.
class Scheduler {
 public:
  /// Tasks then add their CPU time to `p` under their names (null: off).
  void setProfile(CpuProfile* p) { prof_ = p; }
  using Task = std::function<void(utime_t now)>;
  /// Adds a task; hz <= 0 registers nothing (a stream that is off).
  void add(const std::string& name, double hz, Task task, utime_t start = 0) {
    if (hz > 0.0) tasks_.push_back({name, RateTimer(hz, start), std::move(task)});
  }
  /// Adds a task run at every tick.
  void everyTick(const std::string& name, Task task) { ticks_.push_back({name, RateTimer(), std::move(task)}); }
  /// Runs every task due at `now` (every-tick tasks first, then rate tasks, each in order).
  void tick(utime_t now) {
    for (auto& t : ticks_) run(t, now);
    for (auto& t : tasks_)
      if (t.timer.due(now)) run(t, now);
  }

 private:
  struct Entry {
    std::string name;
    RateTimer timer;
    Task fn;
  };
  void run(Entry& t, utime_t now) {
    if (!prof_) return t.fn(now);
    CpuScope scope(prof_, t.name.c_str());
    t.fn(now);
  }
  std::vector<Entry> ticks_, tasks_;
  CpuProfile* prof_ = nullptr;
};

}  // namespace vhmmt::chain
