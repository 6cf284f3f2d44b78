#include "controllers/ik.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "controllers/rng.hpp"

using namespace vhmmt::ctrl;

namespace {

const Kinematics& kin() {
  static const Kinematics k = Kinematics::fromUrdf("models/panda/panda_probe.urdf");
  return k;
}

Vec7 home() {
  Vec7 q;
  q << 0, 0, 0, -1.5708, 0, 1.5708, -0.7854;
  return q;
}

/// Probe pointing down (flange z along -world z) at position p.
Eigen::Isometry3d downPose(const Eigen::Vector3d& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  T.translation() = p;
  return T;
}

}  // namespace

TEST(Ik, SolvesRandomReachablePosesWithinToleranceAndLimits) {
  const InverseKinematics ik(kin());
  Rng rng(7);
  const Vec7 mid = 0.5 * (kin().qMin() + kin().qMax());
  int ok = 0;
  const int n = 300;
  for (int k = 0; k < n; ++k) {
    Vec7 q;
    for (int i = 0; i < kDof; ++i) q[i] = rng.uniform(kin().qMin()[i], kin().qMax()[i]);
    const Eigen::Isometry3d goal = kin().forward(q);
    const IkResult r = ik.solve(goal, mid, k);
    if (!r.success) continue;
    ++ok;
    const Vec6 e = poseError(goal, kin().forward(r.q));
    EXPECT_LE(e.head<3>().norm(), 1e-5);
    EXPECT_LE(e.tail<3>().norm(), 1e-5);
    EXPECT_TRUE((r.q.array() >= kin().qMin().array()).all());
    EXPECT_TRUE((r.q.array() <= kin().qMax().array()).all());
    EXPECT_NE(r.solver, IkSolverKind::kNone);
  }
  EXPECT_GE(ok, n - 1);
}

TEST(Ik, NearSeedReturnsTheNearbySolution) {
  const InverseKinematics ik(kin());
  Rng rng(3);
  for (int k = 0; k < 200; ++k) {
    Vec7 q;
    for (int i = 0; i < kDof; ++i)
      q[i] = rng.uniform(kin().qMin()[i] + 0.1, kin().qMax()[i] - 0.1);
    Vec7 seed = q;
    for (int i = 0; i < kDof; ++i) seed[i] += rng.uniform(-0.01, 0.01);
    const IkResult r = ik.solve(kin().forward(q), seed, k);
    ASSERT_TRUE(r.success) << r.message;
    // the redundancy lets the solution drift along the self-motion manifold, but only by
    // about the seed perturbation
    EXPECT_LT((r.q - q).cwiseAbs().maxCoeff(), 0.1) << "k=" << k;
  }
}

TEST(Ik, UnreachableGoalFailsWithMessage) {
  const InverseKinematics ik(kin());
  const IkResult r = ik.solve(downPose({1.5, 0.0, 0.3}), home(), 1);
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.status, IkStatus::kNotFound);
  EXPECT_GT(r.pos_error_m, 0.1);
  EXPECT_NE(r.message.find("no solution"), std::string::npos) << r.message;
}

TEST(Ik, InvalidGoalIsRejected) {
  const InverseKinematics ik(kin());
  Eigen::Isometry3d g = downPose({0.5, 0, 0.2});
  g.translation().x() = std::nan("");
  IkResult r = ik.solve(g, home());
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.status, IkStatus::kInvalidGoal);
  Eigen::Isometry3d g2 = downPose({0.5, 0, 0.2});
  g2.linear() *= 1.1;  // not a rotation
  r = ik.solve(g2, home());
  EXPECT_EQ(r.status, IkStatus::kInvalidGoal);
  EXPECT_NE(r.message.find("invalid goal"), std::string::npos);
}

TEST(Ik, DeterministicForTheSameSeed) {
  const InverseKinematics ik(kin());
  const Vec7 mid = 0.5 * (kin().qMin() + kin().qMax());
  Rng rng(5);
  for (int k = 0; k < 50; ++k) {
    Vec7 q;
    for (int i = 0; i < kDof; ++i) q[i] = rng.uniform(kin().qMin()[i], kin().qMax()[i]);
    const auto g = kin().forward(q);
    const IkResult a = ik.solve(g, mid, k), b = ik.solve(g, mid, k);
    EXPECT_EQ(a.success, b.success);
    EXPECT_EQ(a.attempts, b.attempts);
    for (int i = 0; i < kDof; ++i) EXPECT_EQ(a.q[i], b.q[i]);  // bitwise
  }
}

TEST(Ik, SqpAloneSolvesFromTheSeed) {
  IkConfig cfg;
  cfg.newton_max_iterations = 0;  // force the SLSQP path
  const InverseKinematics ik(kin(), cfg);
  Vec7 q = home();
  q[0] += 0.2;
  q[3] += 0.3;
  const IkResult r = ik.solve(kin().forward(q), home(), 1);
  ASSERT_TRUE(r.success) << r.message;
  EXPECT_EQ(r.solver, IkSolverKind::kSqp);
}

TEST(Ik, SpeedAndDistanceModesBothSolve) {
  IkConfig cfg;
  cfg.mode = IkConfig::Mode::kDistance;
  cfg.extra_restarts = 5;
  cfg.sqp_always_from_seed = true;
  const InverseKinematics ik(kin(), cfg);
  const auto g = downPose({0.5, 0.1, 0.15});
  const IkResult r = ik.solve(g, home(), 9);
  ASSERT_TRUE(r.success) << r.message;
  EXPECT_GE(r.solutions, 1);
}

// A probe path over the phantom (circle of radius 5 cm at z = 0.12 m, then a line down to
// z = 0.06 m and back), each solve seeded by the previous solution: the joint path must be
// continuous (no elbow flips / branch jumps).
TEST(Ik, ContinuousCartesianPathGivesContinuousJointPath) {
  const InverseKinematics ik(kin());
  std::vector<Eigen::Vector3d> path;
  const double step = 0.0005;  // 0.5 mm between goals (0.5 m/s at 1 kHz)
  const int n_circle = int(2 * M_PI * 0.05 / step);
  for (int k = 0; k <= n_circle; ++k) {
    const double a = 2 * M_PI * k / n_circle;
    path.emplace_back(0.5 + 0.05 * std::cos(a), 0.05 * std::sin(a), 0.12);
  }
  for (double z = 0.12; z >= 0.06; z -= step) path.emplace_back(0.55, 0.0, z);
  for (double y = 0.0; y <= 0.2; y += step) path.emplace_back(0.55, y, 0.06);
  for (double z = 0.06; z <= 0.2; z += step) path.emplace_back(0.55, 0.2, z);

  // start: solve the first pose from home
  IkResult r = ik.solve(downPose(path[0]), home(), 0);
  ASSERT_TRUE(r.success) << r.message;
  Vec7 prev = r.q;
  double max_step = 0;
  for (size_t k = 1; k < path.size(); ++k) {
    // slowly rotate the probe about its axis too
    Eigen::Isometry3d g = downPose(path[k]);
    g.linear() = g.linear() * Eigen::AngleAxisd(0.3 * std::sin(k * 0.002), Eigen::Vector3d::UnitZ());
    r = ik.solve(g, prev, k);
    ASSERT_TRUE(r.success) << "k=" << k << ": " << r.message;
    max_step = std::max(max_step, (r.q - prev).cwiseAbs().maxCoeff());
    prev = r.q;
  }
  // 0.5 mm of probe motion maps to a few mrad of joint motion; a branch jump would be ~1 rad
  EXPECT_LT(max_step, 0.02) << "max joint step " << max_step << " rad";
}

TEST(KinematicsErrors, GarbageDirectoryAndMissingUrdfNameTheFile) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "vhmmt_kin_errors";
  fs::create_directories(dir);
  const fs::path garbage = dir / "garbage.urdf";
  std::ofstream(garbage) << "this is not <xml";
  auto message = [](const std::string& p) {
    try {
      vhmmt::ctrl::Kinematics::fromUrdf(p);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  std::string m = message(garbage.string());
  EXPECT_NE(m.find(garbage.string()), std::string::npos) << m;
  EXPECT_NE(m.find("cannot be parsed"), std::string::npos) << m;
  m = message(dir.string());
  EXPECT_NE(m.find("is a directory"), std::string::npos) << m;
  m = message((dir / "none.urdf").string());
  EXPECT_NE(m.find("file not found"), std::string::npos) << m;
  fs::remove_all(dir);
}
