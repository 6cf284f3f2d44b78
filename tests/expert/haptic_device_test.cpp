// Touch X-like device model, the hand model, and the hand pushing against the virtual fixture.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "expert/haptic_device.hpp"
#include "expert/virtual_fixture.hpp"

using namespace vhmmt;
using namespace vhmmt::expert;
using Eigen::Vector3d;

namespace {
HandTrajectory::Waypoint wp(double t, const Vector3d& p, std::uint32_t buttons = 0) {
  return {t, p, Eigen::Quaterniond::Identity(), buttons};
}
}  // namespace

TEST(HandTrajectory, MinimumJerkThroughWaypoints) {
  HandTrajectory tr({wp(0.0, {0, 0, 0}), wp(1.0, {0.1, 0, 0}, kButtonIndex), wp(2.0, {0.1, 0.05, 0})});
  EXPECT_LT((tr.sample(-1).position_m).norm(), 1e-12);
  EXPECT_LT((tr.sample(0.5).position_m - Vector3d(0.05, 0, 0)).norm(), 1e-12);
  EXPECT_NEAR(tr.sample(0.5).velocity_mps.x(), 0.1 * 1.875, 1e-9);  // peak of min-jerk
  EXPECT_LT(tr.sample(1.0).velocity_mps.norm(), 1e-12);
  EXPECT_EQ(tr.sample(1.5).buttons, kButtonIndex);
  EXPECT_EQ(tr.sample(0.5).buttons, 0u);
  EXPECT_THROW(HandTrajectory({wp(1.0, {0, 0, 0}), wp(1.0, {0, 0, 0})}), std::invalid_argument);
}

TEST(HapticDevice, FreeHandTracksTargetAndReportsButtons) {
  HapticDevice dev;
  dev.reset(Eigen::Isometry3d::Identity());
  HandTrajectory tr({wp(0.0, {0, 0, 0}), wp(1.0, {0.04, -0.02, 0.03}, kButtonIndex | kButtonMode)});
  double worst = 0;
  for (int k = 1; k <= 1500; ++k) {
    const auto tgt = tr.sample(k * 1e-3);
    const auto& s = dev.step(tgt, Vector3d::Zero());
    worst = std::max(worst, (s.mTh.translation() - tgt.position_m).norm());
  }
  EXPECT_LT(worst, 0.005);  // a few mm of lag while moving at up to ~0.1 m/s
  EXPECT_LT((dev.state().mTh.translation() - Vector3d(0.04, -0.02, 0.03)).norm(), 1e-4);
  EXPECT_EQ(dev.state().buttons, kButtonIndex | kButtonMode);
  EXPECT_EQ(dev.state().utime, 1500 * 1000);
  EXPECT_EQ(dev.state().seq, 1500);
}

TEST(HapticDevice, ForceLimitsPeakAndContinuous) {
  HapticDevice dev;
  bool sat = false;
  EXPECT_NEAR(dev.clipForce({20, 0, 0}, &sat).norm(), 7.9, 1e-12);
  EXPECT_TRUE(sat);
  EXPECT_NEAR(dev.clipForce({1, 2, 2}, &sat).norm(), 3.0, 1e-12);
  EXPECT_FALSE(sat);
  // 5 N held for a minute exceeds the 1.75 N continuous rating: the limit drops
  HandTarget hold;
  for (int k = 0; k < 60000; ++k) dev.step(hold, {0, 0, 5.0});
  EXPECT_TRUE(dev.state().thermal_limited);
  EXPECT_NEAR(dev.state().force_n.norm(), 1.75, 1e-9);
  EXPECT_TRUE(dev.state().force_saturated);
}

TEST(HapticDevice, WorkspaceEndStops) {
  HapticDevice dev;
  HandTarget far;
  far.position_m = Vector3d(0.2, 0, 0);  // 120 mm beyond the +x boundary at 80 mm
  for (int k = 0; k < 2000; ++k) dev.step(far, Vector3d::Zero());
  EXPECT_TRUE(dev.state().at_endstop);
  EXPECT_LT(dev.state().mTh.translation().x(), 0.080 + 0.012);  // hand 300 N/m vs stop 5000 N/m
  EXPECT_GT(dev.state().mTh.translation().x(), 0.079);
}

TEST(HapticDevice, MessageAndSdkRoundTrip) {
  HapticDeviceState s;
  s.utime = 123;
  s.seq = 4;
  s.mTh.linear() = Eigen::AngleAxisd(0.3, Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  s.mTh.translation() = Vector3d(0.01, -0.02, 0.03);
  s.velocity_mps = Vector3d(0.1, 0.2, 0.3);
  s.buttons = kButtonMode;
  s.force_n = Vector3d(1, 2, 3);
  const auto m = toMsg(s, "sim");
  const auto b = fromMsg(m);
  EXPECT_TRUE(b.mTh.isApprox(s.mTh, 1e-12));
  EXPECT_EQ(b.buttons, s.buttons);
  EXPECT_TRUE(b.force_n.isApprox(s.force_n));
  const SdkFrame f = toSdk(s);
  EXPECT_NEAR(f.transform_mm[12], 10.0, 1e-12);  // column-major, translation in mm
  const auto c = fromSdk(f, 5);
  EXPECT_TRUE(c.mTh.isApprox(s.mTh, 1e-12));
  EXPECT_TRUE(c.velocity_mps.isApprox(s.velocity_mps, 1e-12));
  auto bad = m;
  bad.position[1] = NAN;
  EXPECT_THROW(fromMsg(bad), std::invalid_argument);
  bad = m;
  bad.orientation[0] = 2.0;
  EXPECT_THROW(fromMsg(bad), std::invalid_argument);
}

// The hand's intention goes 10 mm below a virtual table; the fixture force stops the handle.
TEST(HapticDevice, FixtureResistsTheHand) {
  std::vector<Vector3d> pts;
  for (double x = -0.07; x <= 0.07; x += 0.002)
    for (double y = -0.05; y <= 0.05; y += 0.002) pts.emplace_back(x, y, -0.02);
  auto model = std::make_shared<PointCloudModel>();
  model->build(pts);
  VirtualFixtureConfig vcfg;
  VirtualFixture vf(model, vcfg);
  HapticDevice dev;
  HandConfig hand;  // defaults: 300 N/m
  dev.reset(Eigen::Isometry3d::Identity());
  vf.reset(Vector3d::Zero());
  HandTrajectory tr({wp(0.0, {0, 0, 0}), wp(0.5, {0, 0, -0.03}), wp(1.5, {0.03, 0.0, -0.03})});
  Vector3d force = Vector3d::Zero();
  double lowest = 0.0;
  for (int k = 1; k <= 2500; ++k) {
    const auto& s = dev.step(tr.sample(k * 1e-3), force);
    const auto o = vf.update(s.mTh.translation(), s.velocity_mps);
    force = o.force_n;
    lowest = std::min(lowest, s.mTh.translation().z());
  }
  const double pen = -0.02 - dev.state().mTh.translation().z();
  // static balance: k_hand (10 mm - pen) = k_fix pen  ->  pen = 10 * 300 / 900 = 3.3 mm
  const double expect = 0.010 * hand.stiffness_n_per_m / (hand.stiffness_n_per_m + vcfg.stiffness_n_per_m);
  EXPECT_NEAR(pen, expect, 0.0003);
  EXPECT_GT(lowest, -0.02 - 0.006);  // never near the 10 mm the hand asks for
  EXPECT_NEAR(force.z(), vcfg.stiffness_n_per_m * pen, 0.05);
  EXPECT_NEAR(dev.state().mTh.translation().x(), 0.03, 0.001);  // still slides freely
}
