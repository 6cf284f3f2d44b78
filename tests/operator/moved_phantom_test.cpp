// The operator uses no simulator truth: with the phantom moved by centimetres and turned, it still
// completes the task at the right places (checked here in the TRUE phantom frame, which the
// operator never sees), while a stand-in that trusts the phantom's nominal pose (its 3D panel
// shows the block where the file says it is) puts its views and sweeps in the wrong places.
#include <gtest/gtest.h>

#include "tests/operator/study.hpp"

using namespace vhmmt;
using namespace vhmmt::op;
using namespace vhmmt::op::test;

namespace {
struct PlacedRun {
  bool completed = false;
  Eigen::Vector3d at_end[5];  ///< commanded probe (true p) when each step ended
};

PlacedRun run(bool cloud_at_nominal) {
  HarnessConfig hc;
  hc.mode = expert::ConsoleMode::kMMT;
  hc.delay_s = 0.0;
  hc.duration_s = 400.0;
  hc.phantom_offset = Eigen::Translation3d(-0.025, 0.020, 0.0) * Eigen::AngleAxisd(0.15, Eigen::Vector3d::UnitZ());
  hc.cloud_at_nominal_pose = cloud_at_nominal;
  SonographerConfig sc;
  sc.seed = 2;
  sc.subject = drawSubject(sc.seed);
  sc.task.step_timeout_s = 60.0;
  Sonographer op(PhantomLayout::load(phantomPath()), sc);
  KinematicPlant plant(hc);
  PlacedRun r;
  int last = 0;
  plant.debug_ = [&](double) {
    const int s = int(op.recorder().step());
    for (; last < s && last < 5; ++last) r.at_end[last] = plant.commandedInP();
  };
  const HarnessResult h = plant.run(op);
  r.completed = h.task.value("completed", false);
  return r;
}

/// The views are where the task wants them, in the true phantom frame.
bool placedRight(const PlacedRun& r, const PhantomLayout& L) {
  return r.completed && r.at_end[0].x() + 0.019 <= L.view_switch_x_m + 0.003 &&  // left of the marker
         std::fabs(r.at_end[0].y() - 0.010) < 0.003 &&                           // on the large vessel
         r.at_end[3].x() >= L.sweep_min_x_m[1] - 0.003;                           // swept to the line
}
}  // namespace

TEST(MovedPhantom, OperatorSucceedsWhereANominalPoseStandInFails) {
  const PhantomLayout L = PhantomLayout::load(phantomPath());
  const PlacedRun ok = run(false);
  EXPECT_TRUE(ok.completed);
  EXPECT_TRUE(placedRight(ok, L)) << "step 1 end (true p): " << ok.at_end[0].transpose()
                                  << ", step 4 end: " << ok.at_end[3].transpose();
  const PlacedRun standin = run(true);
  EXPECT_FALSE(placedRight(standin, L)) << "the stand-in should be misplaced: " << standin.at_end[0].transpose();
}
