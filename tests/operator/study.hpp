// The paper's five conditions over sampled subjects in the kinematic harness (tests and bench).
#pragma once

#include <string>
#include <vector>

#include "operator/sonographer.hpp"
#include "tests/operator/harness.hpp"

namespace vhmmt::op::test {

struct Condition {
  std::string name;
  expert::ConsoleMode mode;
  double delay_s;
};

inline std::vector<Condition> paperConditions() {
  using expert::ConsoleMode;
  return {{"MMT 0 ms", ConsoleMode::kMMT, 0.0},
          {"MMT 500 ms", ConsoleMode::kMMT, 0.5},
          {"VH-MMT 500 ms", ConsoleMode::kVHMMT, 0.5},
          {"MMT 1000 ms", ConsoleMode::kMMT, 1.0},
          {"VH-MMT 1000 ms", ConsoleMode::kVHMMT, 1.0}};
}

/// One subject (seed) under one condition; the subject's parameters are drawn from the seed.
inline HarnessResult runSubject(const Condition& c, std::uint64_t seed, HarnessConfig hc = {}) {
  hc.mode = c.mode;
  hc.delay_s = c.delay_s;
  SonographerConfig sc;
  sc.seed = seed;
  sc.subject = drawSubject(seed);
  Sonographer op(PhantomLayout::load(phantomPath()), sc);
  KinematicPlant plant(hc);
  return plant.run(op);
}

}  // namespace vhmmt::op::test
