// Per-cycle cost of the follower controllers (thread 2 only; the Model is a cheap stand-in so
// that only the controller is measured): Algorithm 1 with a moving goal (feed-forward on and
// off) and the Cartesian impedance controller.
#include <benchmark/benchmark.h>

#include <cmath>

#include "controllers/cartesian_impedance.hpp"
#include "controllers/joint_impedance.hpp"

using namespace vhmmt::ctrl;

namespace {
const Kinematics& kin() {
  static const Kinematics k =
      Kinematics::fromUrdf(std::string(VHMMT_SOURCE_DIR) + "/models/panda/panda_probe.urdf");
  return k;
}
class FakeModel : public ModelInterface {
 public:
  Eigen::Isometry3d pose(const RobotState& s) const override { return kin().forward(s.q); }
  Jac zeroJacobian(const RobotState& s) const override { return kin().jacobian(s.q); }
  Mat7 mass(const RobotState&) const override { return Mat7::Identity() + Mat7::Constant(0.05); }
  Vec7 coriolis(const RobotState&) const override { return Vec7::Zero(); }
  Vec7 gravity(const RobotState&) const override { return Vec7::Constant(1.0); }
};
Vec7 start() {
  Vec7 q;
  q << 0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.8;
  return q;
}

void runAlg1(benchmark::State& state, bool ff) {
  FakeModel model;
  JointImpedanceConfig cfg;
  cfg.feedforward_goal_velocity = ff;
  cfg.safety.goal_max_age_s = 0;
  JointImpedanceController c(kin(), model, cfg);
  RobotState s;
  s.q = start();
  const Eigen::Isometry3d g0 = kin().forward(start());
  long k = 0;
  for (auto _ : state) {
    state.PauseTiming();  // the goal (IK) is thread 1's work
    Eigen::Isometry3d g = g0;
    g.translation() += 0.025 * Eigen::Vector3d(std::cos(0.004 * k) - 1, std::sin(0.004 * k), 0);
    c.submitGoal(s.time_us, g);
    state.ResumeTiming();
    const Torques t = c.update(s, 0.001);
    benchmark::DoNotOptimize(t.tau.data());
    s.q = t.q_d;
    s.dq = t.dq_d;
    s.tau_J_d = t.tau;
    s.time_us += 1000;
    ++k;
  }
}
void BM_Algorithm1Cycle(benchmark::State& state) { runAlg1(state, true); }
void BM_Algorithm1CyclePaper(benchmark::State& state) { runAlg1(state, false); }

void BM_CartesianImpedanceCycle(benchmark::State& state) {
  FakeModel model;
  CartesianImpedanceController c(kin(), model);
  RobotState s;
  s.q = start();
  const Eigen::Isometry3d g0 = kin().forward(start());
  long k = 0;
  for (auto _ : state) {
    Eigen::Isometry3d g = g0;
    g.translation().y() += 0.01 * std::sin(0.004 * k++);
    c.submitGoal(s.time_us, g);
    const Torques t = c.update(s, 0.001);
    benchmark::DoNotOptimize(t.tau.data());
    s.time_us += 1000;
  }
}
}  // namespace

BENCHMARK(BM_Algorithm1Cycle);
BENCHMARK(BM_Algorithm1CyclePaper);
BENCHMARK(BM_CartesianImpedanceCycle);
BENCHMARK_MAIN();
