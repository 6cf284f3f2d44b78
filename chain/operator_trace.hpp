// operator_trace.tsv: what the operator was doing, sampled at output.operator_trace_hz. One row per
// sample: expert time (s), the task step the operator reports, and its trace() line. Written to
// PATH.part and renamed on close(), so a complete file is never mistaken for a partial one.
#pragma once

#include <fstream>
#include <string>

#include "chain/operator.hpp"
#include "chain/scheduler.hpp"

namespace vhmmt::chain {

class OperatorTrace {
 public:
  /// rate_hz <= 0: records nothing and writes no file.
  OperatorTrace(const std::string& path, double rate_hz, const Operator& op);
  ~OperatorTrace() { close(); }
  void record(utime_t now, const Action& a);
  void close();
  std::size_t rows() const { return rows_; }

 private:
  std::string path_;
  const Operator& op_;
  RateTimer timer_;
  std::ofstream f_;
  std::size_t rows_ = 0;
};

}  // namespace vhmmt::chain
