// The compliant phantom: indentation grows monotonically with the pressing force and the
// force-indentation slope matches the configured stiffness. The force is measured
// independently of the contact model, from the robot's joint torques at equilibrium
// (F = pinv(J^T) (tau - g)), as a force estimate on a real Panda would.
#include <gtest/gtest.h>

#include <fstream>
#include <iterator>

#include "controllers/ik.hpp"
#include "controllers/joint_pd.hpp"
#include "comm/config.hpp"
#include "sim/phantom.hpp"
#include "sim/robot.hpp"

using namespace vhmmt;

TEST(PhantomContact, IndentationIsMonotoneAndMatchesTheConfiguredStiffness) {
  sim::WorldConfig wc;
  wc.urdf_path = "models/panda/panda_probe.urdf";
  wc.phantom_path = "models/phantom/branched_vessel.yaml";
  wc.friction.scale = 0.0;  // friction would bias the equilibrium; the stiffness is what we test
  const auto kin = ctrl::Kinematics::fromUrdf(wc.urdf_path);
  const ctrl::InverseKinematics ik(kin);
  const sim::PhantomSpec ph = sim::PhantomSpec::load(wc.phantom_path);
  const double k_cfg = ph.contact.stiffness_n_per_m;

  // probe face flat on the gel, over a vessel-free spot
  auto goalAtDepth = [&](double depth) {
    Eigen::Isometry3d pTu = Eigen::Isometry3d::Identity();
    pTu.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
    pTu.translation() = Eigen::Vector3d(-0.03, -0.03, -depth);
    return Eigen::Isometry3d(ph.wTp * pTu * kin.fTu().inverse());
  };
  ctrl::Vec7 home;
  home << 0, 0, 0, -1.5708, 0, 1.5708, -0.7854;
  const auto r0 = ik.solve(goalAtDepth(-0.002), home);
  ASSERT_TRUE(r0.success) << r0.message;
  for (int i = 0; i < 7; ++i) wc.initial_q[i] = r0.q[i];
  sim::World w(wc);
  sim::Robot robot(w, {});
  ctrl::JointImpedanceGains g;

  std::vector<double> forces, indents;
  ctrl::Vec7 q_goal = r0.q;
  for (double goal_depth : {0.004, 0.008, 0.012, 0.016, 0.020}) {
    const auto r = ik.solve(goalAtDepth(goal_depth), q_goal);
    ASSERT_TRUE(r.success) << r.message;
    q_goal = r.q;
    for (int k = 0; k < 3000; ++k) {
      robot.controlOnce([&](const ctrl::RobotState& s, double) {
        ctrl::Torques t;
        t.tau = ctrl::jointImpedanceTorque(g, s, robot.model(), q_goal, ctrl::Vec7::Zero());
        return t;
      });
    }
    const ctrl::RobotState s = robot.readOnce();
    // external force at the probe face from the joint torques: J_u^T F = g - tau
    const ctrl::Jac J = kin.jacobian(s.q, kin.fTu());
    const ctrl::Vec7 tau_ext = robot.model().gravity(s) - s.tau_J_d;
    const Eigen::Matrix<double, 6, 1> W = J.transpose().completeOrthogonalDecomposition().solve(tau_ext);
    const double fn = W.head<3>().dot(ph.wTp.linear().col(2));
    forces.push_back(fn);
    indents.push_back(w.contact().indentation_m);
    EXPECT_NEAR(fn, w.contact().normal_force_n, 0.05 * std::max(1.0, fn)) << "at goal depth " << goal_depth;
    EXPECT_NEAR(w.contact().coupled_fraction, 1.0, 1e-9);
  }
  for (size_t i = 1; i < forces.size(); ++i) {
    EXPECT_GT(forces[i], forces[i - 1]);
    EXPECT_GT(indents[i], indents[i - 1]);
  }
  // least-squares slope through the origin
  double num = 0, den = 0;
  for (size_t i = 0; i < forces.size(); ++i) {
    num += forces[i] * indents[i];
    den += indents[i] * indents[i];
  }
  const double k_meas = num / den;
  EXPECT_NEAR(k_meas, k_cfg, 0.10 * k_cfg) << "measured " << k_meas << " N/m";
  EXPECT_GT(forces.back(), 10.0);  // reaches the paper's force range
  RecordProperty("stiffness_measured_n_per_m", std::to_string(k_meas));
  for (size_t i = 0; i < forces.size(); ++i)
    std::printf("indentation %.3f mm  force %.2f N\n", indents[i] * 1e3, forces[i]);
}

namespace {
// the reference phantom file's text (tests run from the source root); empty if unreadable
std::string referencePhantomText() {
  std::ifstream f("models/phantom/branched_vessel.yaml");
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}
// the load error of a phantom file's text ("" if it loads)
std::string phantomLoadError(const std::string& text, const std::string& name) {
  try {
    sim::PhantomSpec::parse(text, name);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(PhantomFile, CoincidentCentrelinePointsAreALoadErrorNamingThePoint) {
  std::string text = referencePhantomText();
  ASSERT_FALSE(text.empty()) << "run from the source root";
  const std::string second = "[0.000, 0.010, -0.020]";
  const size_t at = text.find(second);
  ASSERT_NE(at, std::string::npos);
  text.replace(at, second.size(), "[-0.075, 0.010, -0.020]");  // = the first point of that vessel
  try {
    sim::PhantomSpec::parse(text, "dup.yaml");
    FAIL() << "accepted a zero-length vessel segment";
  } catch (const ConfigError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("dup.yaml"), std::string::npos) << w;
    EXPECT_NE(w.find("vessels[0].centerline[1]'"), std::string::npos) << w;  // no trailing dot
  }
}

TEST(PhantomFile, AVesselThroughTheTopSurfaceOrATwiceUsedNameIsALoadError) {
  const std::string text = referencePhantomText();
  ASSERT_FALSE(text.empty()) << "run from the source root";
  // the branch (radius 2.2 + wall 0.5 mm) raised to 2 mm deep at its end: it breaks the surface
  std::string shallow = text;
  const std::string end = "[0.075, -0.025, -0.024]";
  ASSERT_NE(shallow.find(end), std::string::npos);
  shallow.replace(shallow.find(end), end.size(), "[0.075, -0.025, -0.002]");
  const std::string e1 = phantomLoadError(shallow, "shallow.yaml");
  EXPECT_NE(e1.find("vessels[1].centerline[1]"), std::string::npos) << e1;
  EXPECT_NE(e1.find("top surface"), std::string::npos) << e1;
  // 3 mm deep clears it (2.7 mm of radius and wall)
  shallow.replace(shallow.find("[0.075, -0.025, -0.002]"), end.size(), "[0.075, -0.025, -0.003]");
  EXPECT_EQ(phantomLoadError(shallow, "ok.yaml"), "");
  std::string twice = text;
  const std::string branch = "- name: branch\n";
  ASSERT_NE(twice.find(branch), std::string::npos);
  twice.replace(twice.find(branch), branch.size(), "- name: large\n");
  const std::string e2 = phantomLoadError(twice, "twice.yaml");
  std::printf("%s\n%s\n", e1.c_str(), e2.c_str());
  EXPECT_NE(e2.find("vessels[1].name"), std::string::npos) << e2;
  EXPECT_NE(e2.find("'large' names two vessels"), std::string::npos) << e2;
}

TEST(PhantomFile, AReversedSweepLandmarkIsALoadError) {
  std::string text = referencePhantomText();
  const std::string fwd = "sweep_min_x_m: [-0.060, 0.060]";
  const size_t at = text.find(fwd);
  ASSERT_NE(at, std::string::npos);
  text.replace(at, fwd.size(), "sweep_min_x_m: [0.060, -0.060]");
  try {
    sim::PhantomSpec::parse(text, "rev.yaml");
    FAIL() << "accepted a sweep landmark that ends before it starts";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("sweep_min_x_m"), std::string::npos) << e.what();
  }
}

namespace {
// the reference phantom file with its pose replaced; the load error's text ("" if it loads)
std::string loadWithPose(const std::string& pose) {
  std::string text = referencePhantomText();
  const std::string ref = "  xyz: [0.50, 0.00, 0.060]               # the block rests on the board (z = 0)\n"
                          "  rpy: [0.0, 0.0, 0.0]";
  const size_t at = text.find(ref);
  if (at == std::string::npos) return "reference pose not found in the phantom file";
  text.replace(at, ref.size(), pose);
  return phantomLoadError(text, "pose.yaml");
}
}  // namespace

TEST(PhantomFile, APoseThatSinksTheBlockOrTurnsItsTopAwayIsALoadError) {
  // the block is 60 mm tall: resting on the board, or on a stand, or tilted on a wedge is fine
  EXPECT_EQ(loadWithPose("  xyz: [0.5, 0, 0.060]\n  rpy: [0, 0, 0]"), "");
  EXPECT_EQ(loadWithPose("  xyz: [0.5, 0, 0.150]\n  rpy: [0, 0, 0.7]"), "");
  EXPECT_EQ(loadWithPose("  xyz: [0.5, 0, 0.120]\n  rpy: [0.5, 0, 0]"), "");  // 29 deg, corners above z = 0
  const std::string sunk = loadWithPose("  xyz: [0.5, 0, 0.040]\n  rpy: [0, 0, 0]");
  EXPECT_NE(sunk.find("pose_in_world.xyz"), std::string::npos) << sunk;
  EXPECT_NE(sunk.find("20.0 mm below the board"), std::string::npos) << sunk;
  std::printf("%s\n", sunk.c_str());
  // level but for a tilt that digs a corner in: 0.3 rad about x lifts one bottom edge, sinks the other
  const std::string corner = loadWithPose("  xyz: [0.5, 0, 0.060]\n  rpy: [0.3, 0, 0]");
  EXPECT_NE(corner.find("below the board"), std::string::npos) << corner;
  const std::string upside_down = loadWithPose("  xyz: [0.5, 0, 0.2]\n  rpy: [3.14159, 0, 0]");
  EXPECT_NE(upside_down.find("pose_in_world.rpy"), std::string::npos) << upside_down;
  EXPECT_NE(upside_down.find("tilted 180.0 deg from level"), std::string::npos) << upside_down;
  EXPECT_NE(loadWithPose("  xyz: [0.5, 0, 0.2]\n  rpy: [0, 0.8, 0]").find("tilted 45.8 deg"), std::string::npos);
}

// the scatterer density is the simulator's lattice (ultrasound.lattice_spacing_m): a phantom file
// that sets one gets an error pointing there, not a setting that silently does nothing
TEST(PhantomFile, AScattererDensityIsRefusedWithWhereItIsSet) {
  std::string text = referencePhantomText();
  const std::string at_key = "  background_echo:";
  const size_t at = text.find(at_key);
  ASSERT_NE(at, std::string::npos);
  text.insert(at, "  scatterers_per_mm3: 5.0\n");
  const std::string w = phantomLoadError(text, "dense.yaml");
  EXPECT_NE(w.find("tissue.scatterers_per_mm3"), std::string::npos) << w;
  EXPECT_NE(w.find("ultrasound.lattice_spacing_m"), std::string::npos) << w;
}
