#include "chain/operator_trace.hpp"

#include <cstdio>
#include <stdexcept>

namespace vhmmt::chain {

OperatorTrace::OperatorTrace(const std::string& path, double rate_hz, const Operator& op)
    : path_(path), op_(op), timer_(rate_hz) {
  if (rate_hz <= 0.0) return;
  f_.open(path_ + ".part");
  if (!f_) throw std::runtime_error("cannot write " + path_ + ".part");
  f_ << "time_s\tstep\tstate\n";
}

void OperatorTrace::record(utime_t now, const Action& a) {
  if (!f_.is_open() || !timer_.due(now)) return;
  char t[32];
  std::snprintf(t, sizeof t, "%.3f", toSeconds(now));
  f_ << t << '\t' << (a.step.empty() ? "-" : a.step) << '\t' << op_.trace() << '\n';
  ++rows_;
}

void OperatorTrace::close() {
  if (!f_.is_open()) return;
  f_.close();
  if (std::rename((path_ + ".part").c_str(), path_.c_str()) != 0)
    throw std::runtime_error("cannot rename " + path_ + ".part");
}

}  // namespace vhmmt::chain
