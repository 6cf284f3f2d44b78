#include <gtest/gtest.h>
#include <cstdlib>
#include <iostream>
#include "operator/sonographer.hpp"
#include "tests/operator/harness.hpp"

using namespace vhmmt;
TEST(Smoke, One) {
  op::test::HarnessConfig hc;
  const char* m = std::getenv("MODE");
  hc.mode = (m && std::string(m) == "vh") ? expert::ConsoleMode::kVHMMT : expert::ConsoleMode::kMMT;
  const char* d = std::getenv("DELAY");
  hc.delay_s = d ? std::atof(d) : 0.0;
  const char* sd = std::getenv("SEED");
  op::SonographerConfig c;
  c.seed = sd ? std::atoi(sd) : 1;
  c.subject = op::drawSubject(c.seed);
  if (std::getenv("FT")) c.subject.force_target_n = std::atof(std::getenv("FT"));
  op::Sonographer s(op::PhantomLayout::load(op::test::phantomPath()), c);
  op::test::KinematicPlant plant(hc);
  double next = 0;
  if (std::getenv("DBG")) plant.debug_ = [&](double t) { if (t >= next) { next += std::atof(std::getenv("DBG")); std::cout << s.debugLine(t) << " P=" << plant.commandedInP().transpose() << " H=" << plant.hand().transpose() << "\n"; } };
  auto r = plant.run(s);
  std::cout << r.task.dump(1) << "\nsim " << r.sim_s << " wall " << r.wall_s << " cpu " << r.cpu_s << "\n";
}
