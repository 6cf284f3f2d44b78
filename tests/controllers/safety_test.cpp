#include "controllers/safety.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

using namespace vhmmt::ctrl;

namespace {
Eigen::Isometry3d at(double x, double y, double z) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}
}  // namespace

TEST(Safety, GoalChecks) {
  const Safety s;
  const auto cur = at(0.5, 0, 0.3);
  EXPECT_EQ(s.checkGoal(1000, at(0.52, 0, 0.3), cur, 1000, nullptr), Safety::GoalVerdict::kAccept);
  Eigen::Isometry3d nan = at(0.5, 0, 0.3);
  nan.translation().z() = std::nan("");
  std::string why;
  EXPECT_EQ(s.checkGoal(1000, nan, cur, 1000, &why), Safety::GoalVerdict::kInvalid);
  EXPECT_NE(why.find("finite"), std::string::npos);
  Eigen::Isometry3d scaled = cur;
  scaled.linear() *= 2;
  EXPECT_EQ(s.checkGoal(1000, scaled, cur, 1000, nullptr), Safety::GoalVerdict::kInvalid);
  // 0.3 s old with a 0.25 s limit
  EXPECT_EQ(s.checkGoal(0, cur, cur, 300000, &why), Safety::GoalVerdict::kStale);
  EXPECT_NE(why.find("0.3 s old"), std::string::npos) << why;
  EXPECT_EQ(s.checkGoal(0, at(0.8, 0, 0.3), cur, 0, &why), Safety::GoalVerdict::kJump);
  Eigen::Isometry3d rot = cur;
  rot.linear() = Eigen::AngleAxisd(1.5, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_EQ(s.checkGoal(0, rot, cur, 0, nullptr), Safety::GoalVerdict::kJump);
  SafetyCounters c;
  s.count(Safety::GoalVerdict::kStale, c);
  s.count(Safety::GoalVerdict::kAccept, c);
  EXPECT_EQ(c.goals_received, 2u);
  EXPECT_EQ(c.rejected_stale, 1u);
}

TEST(Safety, TorqueMagnitudeAndRateLimits) {
  Safety s;
  SafetyCounters c;
  s.resetTorque(Vec7::Zero());
  Vec7 want = Vec7::Constant(100.0);
  Vec7 last = Vec7::Zero();
  for (int k = 0; k < 200; ++k) {
    const Vec7 tau = s.limitTorque(want, 0.001, c);
    for (int i = 0; i < kDof; ++i) {
      EXPECT_LE(std::fabs(tau[i]), 0.95 * s.config().tau_max[i] + 1e-12);
      EXPECT_LE(std::fabs(tau[i] - last[i]), 0.95 * 1000 * 0.001 + 1e-12);
    }
    last = tau;
  }
  EXPECT_NEAR(last[0], 0.95 * 87, 1e-9);
  EXPECT_NEAR(last[6], 0.95 * 12, 1e-9);
  EXPECT_GT(c.torque_rate_clips, 0u);
  EXPECT_GT(c.torque_clips, 0u);
  Vec7 bad = last;
  bad[3] = std::nan("");
  const Vec7 tau = s.limitTorque(bad, 0.001, c);
  EXPECT_TRUE(tau.allFinite());
  EXPECT_EQ(c.nonfinite_commands, 1u);
}

TEST(Safety, VelocitySaturationAndJointMargins) {
  const Safety s;
  Vec7 dq = Vec7::Constant(5.0);
  dq[2] = -5;
  dq[4] = std::nan("");
  EXPECT_TRUE(s.saturateVelocity(dq));
  EXPECT_NEAR(dq[0], 0.8 * 2.175, 1e-12);
  EXPECT_NEAR(dq[2], -0.8 * 2.175, 1e-12);
  EXPECT_EQ(dq[4], 0.0);
  Vec7 lo = Vec7::Constant(-1), hi = Vec7::Constant(1);
  Vec7 q = Vec7::Zero();
  q[0] = 2;
  q[1] = -0.97;
  EXPECT_TRUE(s.clampJoints(q, lo, hi));
  EXPECT_NEAR(q[0], 1 - 0.05, 1e-12);
  EXPECT_NEAR(q[1], -1 + 0.05, 1e-12);
  Vec7 ok = Vec7::Constant(0.5);
  EXPECT_FALSE(s.clampJoints(ok, lo, hi));
}

TEST(Safety, ForceBackoffMovesAlongTheForceAndRelaxes) {
  Safety s;
  SafetyCounters c;
  const Eigen::Vector3d f(0, 0, 40);  // the surface pushes the probe up with 40 N (limit 30)
  Eigen::Vector3d off;
  for (int k = 0; k < 100; ++k) off = s.updateBackoff(f, 0.001, c);
  EXPECT_GT(off.z(), 0.0);
  EXPECT_NEAR(off.z(), 100 * 0.001 * 0.01 * 10, 1e-9);  // rate 0.01 m/s/N x 10 N excess
  EXPECT_NEAR(off.head<2>().norm(), 0.0, 1e-12);
  EXPECT_EQ(c.force_limit_cycles, 100u);
  for (int k = 0; k < 100000; ++k) off = s.updateBackoff(f * 100, 0.001, c);
  EXPECT_LE(off.norm(), s.config().backoff_max_m + 1e-12);
  for (int k = 0; k < 5000; ++k) off = s.updateBackoff(Eigen::Vector3d::Zero(), 0.001, c);
  EXPECT_LT(off.norm(), 1e-3);
}

// The depth below the surface at which a controller presses the force limit: its spring's
// stretch F / k_c plus the surface's compression F / k_s (two springs in series).
TEST(Safety, PressDepthAtLimitIsTheSpringStretchPlusTheSurfaceCompression) {
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_DOUBLE_EQ(pressDepthAtLimit(30.0, 300.0, 6000.0), 0.1 + 0.005);  // Cartesian default, gel
  EXPECT_DOUBLE_EQ(pressDepthAtLimit(30.0, inf, 6000.0), 0.005);          // stiff: the gel only
  EXPECT_DOUBLE_EQ(pressDepthAtLimit(30.0, 300.0, 0.0), 0.1);             // surface unknown
  EXPECT_TRUE(std::isinf(pressDepthAtLimit(30.0, 0.0, 6000.0)));          // no spring: never
}

namespace {
/// The surface guard of a 140 x 90 mm block top at (0.5, 0, 0.06), 35 mm of goal depth allowed.
SafetyConfig blockGuard() {
  SafetyConfig c;
  c.surface_plane = true;
  c.surface_point = Eigen::Vector3d(0.5, 0.0, 0.06);
  c.surface_half_extent = Eigen::Vector2d(0.07, 0.045);
  c.max_penetration_m = 0.035;
  return c;
}
}  // namespace

// guardRoom is the surface guard's own boundary: a goal just inside it is accepted, one just
// past it rejected; beside the footprint no penetration is allowed.
TEST(Safety, TheGuardRoomIsWhereTheSurfaceGuardRejects) {
  SafetyConfig c = blockGuard();
  const Safety s(c);
  const Eigen::Isometry3d fTu = Eigen::Isometry3d::Identity();  // the flange is the probe face
  EXPECT_DOUBLE_EQ(allowedPenetration(c, Eigen::Vector3d(0.5, 0.0, 0.0)), 0.035);
  EXPECT_DOUBLE_EQ(allowedPenetration(c, Eigen::Vector3d(0.6, 0.0, 0.0)), 0.0);  // beside it
  EXPECT_NEAR(guardRoom(c, Eigen::Vector3d(0.5, 0.0, 0.07)), 0.045, 1e-12);
  for (const Eigen::Vector2d& xy : {Eigen::Vector2d(0.5, 0.0), Eigen::Vector2d(0.6, 0.0)}) {
    const double room = guardRoom(c, Eigen::Vector3d(xy.x(), xy.y(), 0.06));
    std::string why;
    EXPECT_TRUE(s.guardGoal(at(xy.x(), xy.y(), 0.06 - room + 1e-6), fTu, &why)) << why;
    EXPECT_FALSE(s.guardGoal(at(xy.x(), xy.y(), 0.06 - room - 1e-6), fTu, &why));
    EXPECT_NE(why.find("below the surface"), std::string::npos) << why;
  }
  c.surface_plane = false;
  EXPECT_TRUE(std::isinf(guardRoom(c, Eigen::Vector3d(0.5, 0.0, 0.0))));
}

// The footprint is the block's own: a block turned on the board or tilted keeps penetration over
// its top face and none beside it (the footprint used to be a box along the base axes: a block
// turned 0.6 rad lost a corner of its face to the guard, and the guard allowed presses beside it).
TEST(Safety, TheFootprintTurnsAndTiltsWithTheBlock) {
  SafetyConfig c = blockGuard();
  const Eigen::Matrix3d yaw = Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  c.surface_x_axis = yaw.col(0);
  auto onFace = [&](const Eigen::Matrix3d& R, double x, double y) {
    return Eigen::Vector3d(c.surface_point + R * Eigen::Vector3d(x, y, -0.01));
  };
  EXPECT_DOUBLE_EQ(allowedPenetration(c, onFace(yaw, 0.065, 0.04)), 0.035);  // a corner, |y_s| 0.07
  EXPECT_DOUBLE_EQ(allowedPenetration(c, onFace(yaw, 0.0, 0.05)), 0.0);      // beside it, inside the s box
  EXPECT_DOUBLE_EQ(allowedPenetration(c, onFace(yaw, -0.065, -0.04)), 0.035);
  const Eigen::Matrix3d pitch = Eigen::AngleAxisd(0.35, Eigen::Vector3d::UnitY()).toRotationMatrix();
  c.surface_normal = pitch.col(2);
  c.surface_x_axis = pitch.col(0);
  EXPECT_DOUBLE_EQ(allowedPenetration(c, onFace(pitch, 0.068, 0.0)), 0.035);
  EXPECT_DOUBLE_EQ(allowedPenetration(c, onFace(pitch, 0.072, 0.0)), 0.0);  // |x_s| 0.068 < 0.07
  EXPECT_EQ(footprintCoordinates(Eigen::Vector3d(0.01, 0.02, 0.03), Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX()),
            Eigen::Vector2d(0.01, 0.02));  // level and not turned: the base axes, exactly
}
