// sim::World and sim::Robot against independent truth: the URDF kinematics (urdfdom),
// finite differences, MuJoCo's own Jacobians, an analytic spring for the phantom contact.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <unistd.h>

#include <opencv2/imgcodecs.hpp>

#include "controllers/joint_pd.hpp"
#include "controllers/kinematics.hpp"
#include "sim/robot.hpp"
#include "sim/world.hpp"

using namespace vhmmt;

namespace {
sim::WorldConfig defaultConfig() {
  sim::WorldConfig c;
  c.urdf_path = "models/panda/panda_probe.urdf";
  c.phantom_path = "models/phantom/branched_vessel.yaml";
  return c;
}

ctrl::Vec7 randomQ(std::mt19937_64& rng, const ctrl::Kinematics& k) {
  ctrl::Vec7 q;
  for (int i = 0; i < 7; ++i) q[i] = std::uniform_real_distribution<double>(k.qMin()[i], k.qMax()[i])(rng);
  return q;
}
}  // namespace

TEST(WorldKinematics, UrdfForwardKinematicsMatchesMujocoBodyPoses) {
  sim::World w(defaultConfig());
  const auto kin = ctrl::Kinematics::fromUrdf("models/panda/panda_probe.urdf");
  std::mt19937_64 rng(7);
  double worst_p = 0, worst_r = 0;
  for (int n = 0; n < 1000; ++n) {
    const ctrl::Vec7 q = randomQ(rng, kin);
    const double dq[7] = {0};
    w.setJointState(q.data(), dq);
    const auto poses = kin.linkPoses(q);
    ASSERT_EQ(poses.size(), kin.linkNames().size());
    for (size_t i = 0; i < poses.size(); ++i) {
      const Eigen::Isometry3d T_mj = w.bodyPose(kin.linkNames()[i]);
      worst_p = std::max(worst_p, (T_mj.translation() - poses[i].translation()).norm());
      worst_r = std::max(worst_r, (T_mj.linear() - poses[i].linear()).cwiseAbs().maxCoeff());
    }
    const Eigen::Isometry3d wTu = w.probePose();
    const Eigen::Isometry3d sTu = kin.forward(q) * kin.fTu();
    worst_p = std::max(worst_p, (wTu.translation() - sTu.translation()).norm());
  }
  EXPECT_LT(worst_p, 1e-9);
  EXPECT_LT(worst_r, 1e-9);
}

TEST(WorldKinematics, JacobianMatchesFiniteDifferencesAndMujoco) {
  sim::World w(defaultConfig());
  const auto kin = ctrl::Kinematics::fromUrdf("models/panda/panda_probe.urdf");
  std::mt19937_64 rng(11);
  const mjModel* m = w.model();
  const int site = mj_name2id(m, mjOBJ_SITE, "panda_link8_site");
  ASSERT_GE(site, 0);
  for (int n = 0; n < 50; ++n) {
    const ctrl::Vec7 q = randomQ(rng, kin);
    const ctrl::Jac J = kin.jacobian(q);
    // finite differences of position and orientation
    const double h = 1e-7;
    for (int i = 0; i < 7; ++i) {
      ctrl::Vec7 qp = q, qm = q;
      qp[i] += h;
      qm[i] -= h;
      const auto Tp = kin.forward(qp), Tm = kin.forward(qm);
      const Eigen::Vector3d dp = (Tp.translation() - Tm.translation()) / (2 * h);
      const Eigen::Vector3d dr = ctrl::rotationError(Tp.linear(), Tm.linear()) / (2 * h);
      EXPECT_LT((dp - J.block<3, 1>(0, i)).norm(), 1e-6);
      EXPECT_LT((dr - J.block<3, 1>(3, i)).norm(), 1e-6);
    }
    const double dq0[7] = {0};
    w.setJointState(q.data(), dq0);
    std::vector<double> jp(3 * m->nv), jr(3 * m->nv);
    mj_jacSite(m, w.data(), jp.data(), jr.data(), site);
    for (int r = 0; r < 3; ++r)
      for (int i = 0; i < 7; ++i) {
        EXPECT_NEAR(J(r, i), jp[r * m->nv + w.dofAdr(i)], 1e-9);
        EXPECT_NEAR(J(3 + r, i), jr[r * m->nv + w.dofAdr(i)], 1e-9);
      }
  }
}

TEST(WorldConstruction, MissingModelFileIsNamed) {
  auto c = defaultConfig();
  c.urdf_path = "models/panda/nope.urdf";
  try {
    sim::World w(c);
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("nope.urdf"), std::string::npos) << e.what();
  }
}

TEST(RobotModel, GravityAndMassAgreeWithInverseDynamics) {
  // holding torque from Model::gravity keeps the arm at rest: the simulated acceleration with
  // tau = g(q) (and friction zero at rest) is ~0
  auto c = defaultConfig();
  sim::World w(c);
  sim::Robot r(w, {});
  const auto s = r.readOnce();
  const ctrl::Vec7 g = r.model().gravity(s);
  EXPECT_GT(g.norm(), 1.0);  // the arm does weigh something
  w.step(g.data());
  double dq[7];
  w.dq(dq);
  for (int i = 0; i < 7; ++i) EXPECT_NEAR(dq[i], 0.0, 1e-9) << "joint " << i + 1;
  const ctrl::Mat7 M = r.model().mass(s);
  EXPECT_LT((M - M.transpose()).norm(), 1e-12);
  EXPECT_GT(M.ldlt().vectorD().minCoeff(), 0.0);
}

TEST(RobotControl, GravityCompensatedHoldDriftsLessThanOneMillimetreInTenSeconds) {
  sim::World w(defaultConfig());
  sim::Robot r(w, {});
  const ctrl::Vec7 q0 = r.readOnce().q;
  const Eigen::Vector3d p0 = w.flangePose().translation();
  ctrl::JointImpedanceGains g;
  for (int k = 0; k < 10000; ++k) {
    r.controlOnce([&](const ctrl::RobotState& s, double) {
      ctrl::Torques t;
      t.tau = ctrl::jointImpedanceTorque(g, s, r.model(), q0, ctrl::Vec7::Zero());
      return t;
    });
  }
  EXPECT_LT((w.flangePose().translation() - p0).norm(), 1e-3);
  EXPECT_NEAR(w.timeS(), 10.0, 1e-9);
}

TEST(RobotControl, TorqueRateViolationStopsTheMotionWithoutRateLimiting) {
  sim::World w(defaultConfig());
  sim::RobotConfig rc;
  rc.limit_rate = false;
  sim::Robot r(w, rc);
  auto hold = [&](const ctrl::RobotState& s, double) {
    ctrl::Torques t;
    t.tau = r.model().gravity(s);
    return t;
  };
  r.controlOnce(hold);
  try {
    r.controlOnce([&](const ctrl::RobotState& s, double) {
      ctrl::Torques t;
      t.tau = r.model().gravity(s);
      t.tau[3] += 5.0;  // 5 Nm in 1 ms = 5000 Nm/s
      return t;
    });
    FAIL() << "expected a reflex";
  } catch (const ctrl::ControlException& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("joint 4"), std::string::npos) << msg;
    EXPECT_NE(msg.find("1000"), std::string::npos) << msg;
  }
}

TEST(RobotControl, RateLimitingClipsInsteadOfStopping) {
  sim::World w(defaultConfig());
  sim::Robot r(w, {});
  ctrl::Vec7 last;
  for (int k = 0; k < 3; ++k) {
    r.controlOnce([&](const ctrl::RobotState& s, double) {
      ctrl::Torques t;
      t.tau = r.model().gravity(s);
      if (k == 2) t.tau[0] += 50.0;
      return t;
    });
    if (k == 1) last = r.lastState().tau_J_d;
  }
  EXPECT_NEAR(r.lastState().tau_J_d[0] - last[0], 1.0, 0.05);  // 1000 Nm/s * 1 ms
  EXPECT_EQ(r.clippedCycles(), 1u);
}

TEST(WorldConstruction, TheSceneFileIsWrittenWholeAndATemporaryOneIsRemoved) {
  namespace fs = std::filesystem;
  auto c = defaultConfig();
  {
    sim::World w(c);  // no mjcf_out_path: a temporary file, gone once MuJoCo has read it
    EXPECT_FALSE(fs::exists(w.mjcfPath())) << w.mjcfPath();
  }
  const fs::path dir = fs::temp_directory_path() / ("vhmmt_world_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  c.mjcf_out_path = (dir / "scene.xml").string();
  // an asset beside the scene (given by absolute path) is referenced relative to it: the folder can move
  ASSERT_TRUE(cv::imwrite((dir / "t.png").string(), cv::Mat(8, 8, CV_8UC3, cv::Scalar(200, 200, 200))));
  c.extra_assets_xml = "    <texture name=\"t\" type=\"2d\" file=\"" + (dir / "t.png").string() + "\"/>\n";
  {
    sim::World w(c);
    EXPECT_EQ(w.mjcfPath(), c.mjcf_out_path);
  }
  EXPECT_TRUE(fs::exists(c.mjcf_out_path));
  for (const auto& e : fs::directory_iterator(dir))  // no partial file left behind
    EXPECT_TRUE(e.path().filename() == "scene.xml" || e.path().filename() == "t.png") << e.path();
  std::ifstream f(c.mjcf_out_path);
  const std::string xml((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  EXPECT_EQ(xml.find(dir.string()), std::string::npos) << "the scene names its own folder absolutely";
  EXPECT_NE(xml.find("file=\"t.png\""), std::string::npos);
  fs::remove_all(dir);
}
