// Teleoperation mapping and the expert state machine: no jump at alignment or re-indexing.
#include <gtest/gtest.h>

#include <cmath>

#include <memory>

#include "expert/teleop_fsm.hpp"

using namespace vhmmt;
using namespace vhmmt::expert;
using Eigen::Isometry3d;
using Eigen::Vector3d;

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

Isometry3d pose(const Vector3d& p, const Vector3d& axis, double angle) {
  Isometry3d T = Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  T.translation() = p;
  return T;
}
double angleBetween(const Isometry3d& a, const Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle();
}
double distance(const Isometry3d& a, const Isometry3d& b) { return (a.translation() - b.translation()).norm(); }

/// A camera 45 deg above the horizontal looking at the robot (sTr), a probe 10 cm below the flange.
struct Scene {
  Isometry3d sTr = pose({1.1, 0.0, 0.7}, {0.3, 1.0, 0.2}, 2.4);
  Isometry3d fTu = pose({0.0, 0.0, 0.105}, {0, 0, 1}, -kPi / 4);
  Isometry3d sTf = pose({0.45, 0.05, 0.25}, {1, 0, 0}, kPi);  // flange pointing down
  /// Handle pose that is exactly aligned with the follower as seen in the camera: mTh = rTu.
  Isometry3d alignedHandle(const Vector3d& p_m) const {
    Isometry3d mTh = sTr.inverse() * sTf * fTu;
    mTh.translation() = p_m;
    return mTh;
  }
};

TeleopInput input(utime_t t, const Isometry3d& mTh, std::uint32_t buttons, const Isometry3d& sTf) {
  TeleopInput in;
  in.utime = t;
  in.mTh = mTh;
  in.buttons = buttons;
  in.sTf_measured = sTf;
  in.robot_state_valid = true;
  return in;
}
}  // namespace

TEST(TeleopMapping, HipAndForceMappingsAreConsistent) {
  Scene s;
  TeleopMapping map(s.sTr, s.fTu);
  const Isometry3d mTh = pose({0.01, -0.02, 0.03}, {1, 2, 3}, 0.4);
  map.alignTo(s.sTf, mTh);
  EXPECT_LT(distance(map.commandedFlange(mTh), s.sTf), 1e-12);
  EXPECT_LT((map.hipInBase(mTh) - (map.commandedFlange(mTh) * s.fTu).translation()).norm(), 1e-12);
  const Vector3d v(0.3, -1.2, 2.0);
  EXPECT_LT((map.forceToMaster(map.vectorToBase(v)) - v).norm(), 1e-12);
  // a handle displacement dx in m moves the HIP by the mapped dx in s
  Isometry3d mTh2 = mTh;
  mTh2.translation() += Vector3d(0.01, 0, 0);
  EXPECT_LT((map.hipInBase(mTh2) - map.hipInBase(mTh) - map.vectorToBase({0.01, 0, 0})).norm(), 1e-12);
  EXPECT_NEAR(map.alignmentError(s.sTf, s.alignedHandle({0, 0, 0})), 0.0, 1e-6);
  EXPECT_NEAR(map.alignmentError(s.sTf, s.alignedHandle({0, 0, 0}) * pose({0, 0, 0}, {0, 1, 0}, 0.3)), 0.3, 1e-9);
}

TEST(TeleopFsm, AlignmentWaitsForThresholdThenDoesNotJump) {
  Scene s;
  TeleopFsmConfig cfg;
  TeleopFsm fsm(TeleopMapping(s.sTr, s.fTu), cfg);
  const Isometry3d aligned = s.alignedHandle({0.01, 0.0, 0.02});
  // the hand starts 40 deg off, rotates to within 2 deg over 2 s, while also drifting 15 mm
  const Vector3d axis = Vector3d(0.2, 1.0, -0.4).normalized();
  auto handle = [&](double t) {
    const double a = std::max(2.0 * kDeg, 40.0 * kDeg * (1.0 - t / 2.0));
    Isometry3d h = aligned * pose({0, 0, 0}, axis, a);
    h.translation() += Vector3d(0.015 * std::min(1.0, t / 3.0), 0, 0);
    return h;
  };
  fsm.step(input(0, handle(0), 0, s.sTf));
  fsm.step(input(1000, handle(0.001), kButtonMode, s.sTf));  // press
  ASSERT_EQ(fsm.state(), TeleopState::Alignment);
  Isometry3d prev_goal = fsm.lastGoal();
  double t_aligned = -1;
  for (int k = 2; k < 4000; ++k) {
    const double t = k * 1e-3;
    const auto out = fsm.step(input(fromSeconds(t), handle(t), 0, s.sTf));
    ASSERT_TRUE(out.send_goal);
    EXPECT_LT(distance(out.sTf_goal, prev_goal), 0.0005) << "jump at t = " << t;
    EXPECT_LT(angleBetween(out.sTf_goal, prev_goal), 0.5 * kDeg) << "jump at t = " << t;
    prev_goal = out.sTf_goal;
    if (out.state == TeleopState::Alignment) {
      EXPECT_LT(distance(out.sTf_goal, s.sTf), 1e-12);  // follower held while aligning
      EXPECT_FALSE(out.haptics_enabled);
    } else if (t_aligned < 0) {
      t_aligned = t;
      EXPECT_EQ(out.state, TeleopState::Teleoperation);
      EXPECT_LT(distance(out.sTf_goal, s.sTf), 0.0005);
      EXPECT_LT(angleBetween(out.sTf_goal, s.sTf), 0.5 * kDeg);
    }
  }
  // 40 deg -> 5 deg takes 1.75 s, plus the 0.2 s hold
  EXPECT_NEAR(t_aligned, 1.75 + cfg.align_hold_s, 0.01);
  ASSERT_GT(fsm.alignmentLog().size(), 10u);
  EXPECT_GT(fsm.alignmentLog().front().second, 35 * kDeg);
  EXPECT_LT(fsm.alignmentLog().back().second, cfg.align_threshold_rad);
  const auto tr = fsm.takeTransitions();
  ASSERT_EQ(tr.size(), 2u);
  EXPECT_EQ(tr[1].to, TeleopState::Teleoperation);
  EXPECT_EQ(toMsg(tr[1], 7).to_state, "teleoperation");
}

TEST(TeleopFsm, IndexingFreezesAndResumesWithoutJump) {
  for (bool full : {true, false}) {
    Scene s;
    TeleopFsmConfig cfg;
    cfg.align_hold_s = 0.0;
    cfg.reindex_orientation = full;
    TeleopFsm fsm(TeleopMapping(s.sTr, s.fTu), cfg);
    utime_t t = 0;
    Isometry3d h = s.alignedHandle({0, 0, 0});
    fsm.step(input(t += 1000, h, kButtonMode, s.sTf));
    fsm.step(input(t += 1000, h, 0, s.sTf));
    ASSERT_EQ(fsm.state(), TeleopState::Teleoperation);
    // move 50 mm towards the workspace edge
    for (int k = 0; k < 100; ++k) {
      h.translation() += Vector3d(0.0005, 0, 0);
      fsm.step(input(t += 1000, h, 0, s.sTf));
    }
    const Isometry3d sTf0 = fsm.lastGoal();
    // hold the index button, move back to the centre and (full: also) rotate the handle by 10 deg
    for (int k = 0; k < 100; ++k) {
      h.translation() -= Vector3d(0.0005, 0, 0);
      if (full) h.linear() = h.linear() * Eigen::AngleAxisd(0.1 * kDeg, Vector3d::UnitZ()).toRotationMatrix();
      const auto out = fsm.step(input(t += 1000, h, kButtonIndex, s.sTf));
      ASSERT_EQ(out.state, TeleopState::Indexing);
      EXPECT_TRUE(out.clutch);
      EXPECT_FALSE(out.haptics_enabled);
      EXPECT_LT(distance(out.sTf_goal, sTf0), 1e-12);
    }
    const auto rel = fsm.step(input(t += 1000, h, 0, s.sTf));
    ASSERT_EQ(rel.state, TeleopState::Teleoperation);
    EXPECT_LT(distance(rel.sTf_goal, sTf0), 0.0005) << "full " << full;
    EXPECT_LT(angleBetween(rel.sTf_goal, sTf0), 0.5 * kDeg) << "full " << full;
    // after release the follower moves with the handle again, 1:1 in translation
    Isometry3d h2 = h;
    h2.translation() += Vector3d(0, 0.01, 0);
    const auto moved = fsm.step(input(t += 1000, h2, 0, s.sTf));
    EXPECT_NEAR(distance(moved.sTf_goal * s.fTu, rel.sTf_goal * s.fTu), 0.01, 1e-9);
  }
}

TEST(TeleopFsm, CalibrationAndStopTransitions) {
  Scene s;
  TeleopFsm fsm(TeleopMapping(Isometry3d::Identity(), Isometry3d::Identity()));
  EXPECT_TRUE(fsm.requestCalibration(10));
  EXPECT_EQ(fsm.state(), TeleopState::Calibration);
  const auto out = fsm.step(input(20, Isometry3d::Identity(), kButtonMode, s.sTf));
  EXPECT_EQ(out.state, TeleopState::Calibration);  // buttons do not leave calibration
  EXPECT_FALSE(out.send_goal);
  fsm.finishCalibration(30, s.sTr, s.fTu);
  EXPECT_EQ(fsm.state(), TeleopState::Idle);
  EXPECT_LT(distance(fsm.mapping().sTr(), s.sTr), 1e-12);
  // mode button: idle -> alignment -> idle
  fsm.step(input(40, Isometry3d::Identity(), 0, s.sTf));
  fsm.step(input(50, Isometry3d::Identity(), kButtonMode, s.sTf));
  EXPECT_EQ(fsm.state(), TeleopState::Alignment);
  EXPECT_FALSE(fsm.requestCalibration(55));
  fsm.step(input(60, Isometry3d::Identity(), 0, s.sTf));
  fsm.step(input(70, Isometry3d::Identity(), kButtonMode, s.sTf));
  EXPECT_EQ(fsm.state(), TeleopState::Idle);
  // no robot state yet: alignment cannot start (there is no pose to hold)
  TeleopFsm fresh(TeleopMapping(s.sTr, s.fTu));
  TeleopInput in = input(0, Isometry3d::Identity(), kButtonMode, s.sTf);
  in.robot_state_valid = false;
  fresh.step(in);
  EXPECT_EQ(fresh.state(), TeleopState::Idle);
  TeleopFsmConfig bad;
  bad.align_threshold_rad = 0.0;
  EXPECT_THROW(TeleopFsm(TeleopMapping(s.sTr, s.fTu), bad), std::invalid_argument);
}

// The whole 1 kHz expert loop: hand -> device -> FSM -> fixture -> force, against a virtual
// table 10 mm below the follower's probe; alignment, contact, indexing, release.
TEST(TeleopLoop, AlignTouchIndexWithoutJumps) {
  Scene s;
  const Isometry3d sTu = s.sTf * s.fTu;
  const double z_surf = sTu.translation().z() - 0.010;
  std::vector<Vector3d> pts;
  for (double x = -0.1; x <= 0.1; x += 0.002)
    for (double y = -0.1; y <= 0.1; y += 0.002) pts.push_back(sTu.translation() + Vector3d(x, y, 0) + Vector3d(0, 0, z_surf - sTu.translation().z()));
  auto model = std::make_shared<PointCloudModel>();
  model->build(pts);
  VirtualFixture fixture(model);
  HapticDevice device;
  TeleopFsm fsm(TeleopMapping(s.sTr, s.fTu));
  TeleopLoop loop(device, fsm, &fixture);

  const Eigen::Quaterniond q_al(s.alignedHandle({0, 0, 0}).linear());
  const Vector3d down_m = s.sTr.linear().transpose() * Vector3d(0, 0, -1);  // s's -z seen in m
  const Vector3d c(0, 0, 0);
  using W = HandTrajectory::Waypoint;
  HandTrajectory hand({W{0.0, c, q_al, 0}, W{0.1, c, q_al, kButtonMode}, W{0.15, c, q_al, 0},
                       W{0.5, c, q_al, 0},                                     // aligned, teleop from ~0.35 s
                       W{1.5, c + 0.02 * down_m, q_al, 0},                     // push 20 mm "down"
                       W{2.5, c + 0.02 * down_m, q_al, 0},                     // hold
                       W{2.6, c + 0.02 * down_m, q_al, kButtonIndex},          // clutch ...
                       W{3.6, c - 0.01 * down_m, q_al, kButtonIndex},          // ... move back up 30 mm
                       W{3.7, c - 0.01 * down_m, q_al, 0},                     // release
                       W{4.5, c - 0.01 * down_m, q_al, 0}});
  device.reset(Isometry3d(q_al), 0);
  Isometry3d prev = s.sTf;
  bool have_prev = false;
  double max_jump = 0, max_rot = 0, min_hip_z = 1e9;
  Vector3d f_contact_m = Vector3d::Zero();
  int indexing_ticks = 0;
  for (int k = 1; k <= 4500; ++k) {
    const auto t = loop.step(hand.sample(k * 1e-3), s.sTf, true);
    if (t.teleop.send_goal) {
      if (have_prev) {
        max_jump = std::max(max_jump, distance(t.teleop.sTf_goal, prev));
        max_rot = std::max(max_rot, angleBetween(t.teleop.sTf_goal, prev));
      }
      prev = t.teleop.sTf_goal;
      have_prev = true;
    }
    if (t.teleop.state == TeleopState::Teleoperation) min_hip_z = std::min(min_hip_z, t.hip_s.z());
    if (k == 2400) {
      ASSERT_EQ(t.teleop.state, TeleopState::Teleoperation);
      ASSERT_TRUE(t.fixture.in_contact);
      f_contact_m = t.force_m;
    }
    if (t.teleop.state == TeleopState::Indexing) {
      ++indexing_ticks;
      EXPECT_EQ(t.force_m.norm(), 0.0);
    }
  }
  std::printf("loop: max goal step %.4f mm %.4f deg, deepest HIP %.2f mm below the surface, contact force %.2f N, "
              "%d indexing ticks\n",
              max_jump * 1e3, max_rot / kDeg, (z_surf - min_hip_z) * 1e3, f_contact_m.norm(), indexing_ticks);
  EXPECT_EQ(fsm.state(), TeleopState::Teleoperation);
  EXPECT_GT(indexing_ticks, 900);
  EXPECT_LT(max_jump, 0.0005) << "goal jumped by " << max_jump * 1e3 << " mm in one tick";
  EXPECT_LT(max_rot, 0.5 * kDeg);
  // the surface held the hand: 20 mm intended, 10 mm to the surface, ~3.3 mm penetration
  EXPECT_GT(min_hip_z, z_surf - 0.005);
  EXPECT_LT(std::acos(f_contact_m.normalized().dot(-down_m)) / kDeg, 5.0);
  EXPECT_NEAR(f_contact_m.norm(), 600.0 * 0.0033, 0.5);
}
