// Physics + control for one simulated second with the probe pressing on the phantom (contact),
// reported as a real-time factor. Budget (docs/design.md): <= 30 us per simulated ms, i.e. >= 33x.
#include <benchmark/benchmark.h>

#include "controllers/ik.hpp"
#include "controllers/joint_pd.hpp"
#include "sim/robot.hpp"

using namespace vhmmt;

static void BM_PhysicsAndControlOneSecondInContact(benchmark::State& state) {
  sim::WorldConfig wc;
  wc.urdf_path = VHMMT_SOURCE_DIR "/models/panda/panda_probe.urdf";
  wc.phantom_path = VHMMT_SOURCE_DIR "/models/phantom/branched_vessel.yaml";
  const auto kin = ctrl::Kinematics::fromUrdf(wc.urdf_path);
  const ctrl::InverseKinematics ik(kin);
  const auto ph = sim::PhantomSpec::load(wc.phantom_path);
  Eigen::Isometry3d pTu = Eigen::Isometry3d::Identity();
  pTu.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  pTu.translation() = Eigen::Vector3d(0.0, 0.01, -0.004);  // 4 mm into the gel over the vessel
  ctrl::Vec7 home;
  home << 0, 0, 0, -1.5708, 0, 1.5708, -0.7854;
  const auto r = ik.solve(ph.wTp * pTu * kin.fTu().inverse(), home);
  if (!r.success) {
    state.SkipWithError("IK failed");
    return;
  }
  pTu.translation().z() = 0.001;
  const auto r0 = ik.solve(ph.wTp * pTu * kin.fTu().inverse(), r.q);
  for (int i = 0; i < 7; ++i) wc.initial_q[i] = r0.q[i];
  sim::World world(wc);
  sim::Robot robot(world, {});
  const ctrl::JointImpedanceGains g;
  const ctrl::Vec7 q_goal = r.q;
  auto cb = [&](const ctrl::RobotState& s, double) {
    ctrl::Torques t;
    t.tau = ctrl::jointImpedanceTorque(g, s, robot.model(), q_goal, ctrl::Vec7::Zero());
    return t;
  };
  double fmax = 0;
  for (auto _ : state) {
    for (int k = 0; k < 1000; ++k) robot.controlOnce(cb);
    fmax = std::max(fmax, world.contact().normal_force_n);
  }
  state.counters["realtime_factor"] =
      benchmark::Counter(1.0 * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["us_per_sim_ms"] =
      benchmark::Counter(1000.0 * state.iterations(), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["contact_force_n"] = fmax;
}
BENCHMARK(BM_PhysicsAndControlOneSecondInContact)->Unit(benchmark::kMillisecond)->MinTime(2.0);

BENCHMARK_MAIN();
