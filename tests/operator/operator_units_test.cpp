// Unit checks of the operator room against independent truth: the phantom-pose fit on a synthetic
// cloud of a moved block, image perception on simulated B-mode frames with known geometry, the
// minimum-jerk profile and Fitts' time (closed forms), the subject draw and the strict loader.
#include <gtest/gtest.h>

#include <cmath>

#include "chain/spec.hpp"
#include "comm/config.hpp"
#include "operator/layout.hpp"
#include "operator/loader.hpp"
#include "operator/motor.hpp"
#include "operator/perception.hpp"
#include "operator/subject.hpp"
#include "tests/operator/harness.hpp"

using namespace vhmmt;
using namespace vhmmt::op;

TEST(Layout, ReadsThePublishedLayoutFromThePhantomFile) {
  const PhantomLayout L = PhantomLayout::load(test::phantomPath());
  const sim::PhantomSpec ph = sim::PhantomSpec::load(test::phantomPath());  // the simulator's reader
  ASSERT_EQ(L.vessels.size(), ph.vessels.size());
  EXPECT_DOUBLE_EQ(L.vessel("branch").radius_m, ph.vessels[1].radius_m);
  EXPECT_DOUBLE_EQ(L.view_switch_x_m, ph.view_switch_x_m);
  EXPECT_DOUBLE_EQ(L.sweep_min_x_m[1], ph.sweep_min_x_m[1]);
  Eigen::Vector2d dir;
  const Eigen::Vector3d c = centerlineAtX(L.vessel("branch"), 0.0375, &dir);
  EXPECT_NEAR(c.y(), 0.5 * (0.010 - 0.025), 1e-12);  // midpoint of the branch's segment
  EXPECT_NEAR(std::atan2(dir.y(), dir.x()), std::atan2(-0.035, 0.075), 1e-12);
  EXPECT_THROW(L.vessel("aorta"), std::out_of_range);
}

TEST(Layout, EstimatesAMovedRotatedBlockFromItsPointCloud) {
  sim::PhantomSpec ph = sim::PhantomSpec::load(test::phantomPath());
  const Eigen::Isometry3d wTp = Eigen::Translation3d(0.47, 0.03, 0.06) *
                                Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitZ());
  Eigen::Isometry3d est;
  ASSERT_TRUE(estimatePhantomPose(test::blockCloud(ph, wTp), &est));
  EXPECT_LT((est.translation() - wTp.translation()).norm(), 0.0015);
  EXPECT_NEAR(std::atan2(est.linear()(1, 0), est.linear()(0, 0)), 0.2, 0.01);
  EXPECT_FALSE(estimatePhantomPose({Eigen::Vector3d::Zero()}, &est));
}

namespace {
chain::ShownImage shown(test::KinematicPlant& plant, double x, double y, double psi, double force_pen) {
  const Eigen::Isometry3d wTu = plant.phantom().wTp * test::probeDown(Eigen::Vector3d(x, y, -force_pen), psi);
  chain::ShownImage s;
  s.image = plant.render(wTu, true, 3).clone();
  s.spacing_lateral_m = 0.038 / 256;
  s.spacing_axial_m = 0.050 / 384;
  return s;
}
}  // namespace

TEST(Perception, ReadsLumenOffsetViewTypeAndBifurcationFromSimulatedImages) {
  test::KinematicPlant plant(test::HarnessConfig{});
  const double r = 0.004;
  // transverse over the large vessel (y = 0.010), probe 5 mm to -y: the lumen appears at
  // u x = +p y ... 5 mm right of the centre line
  ImageObservation o = observeImage(shown(plant, -0.04, 0.005, M_PI / 2, 0.0005), 0.0, r);
  ASSERT_TRUE(o.coupled);
  ASSERT_GE(o.n_lumens, 1);
  EXPECT_NEAR(o.lumen[0].lateral_m, 0.005, 0.0007);
  EXPECT_NEAR(o.lumen[0].depth_m, 0.020, 0.0015);
  EXPECT_FALSE(o.longitudinal);
  EXPECT_FALSE(o.bifurcation);
  // longitudinal over the large vessel: a band
  o = observeImage(shown(plant, -0.05, 0.010, 0.0, 0.0005), 0.0, r);
  EXPECT_TRUE(o.longitudinal);
  EXPECT_GT(o.lumen[0].half_height_m, 0.6 * r);
  // transverse past the fork (x = 0.02): two lumens
  o = observeImage(shown(plant, 0.02, 0.005, M_PI / 2, 0.0005), 0.0, r);
  EXPECT_TRUE(o.bifurcation);
  EXPECT_EQ(o.n_lumens, 2);
  // in the air: nothing coupled
  o = observeImage(shown(plant, 0.0, 0.0, 0.0, -0.01), 0.0, r);
  EXPECT_FALSE(o.coupled);
}

TEST(Motor, MinimumJerkAndFittsClosedForms) {
  EXPECT_DOUBLE_EQ(minimumJerk(0.0), 0.0);
  EXPECT_DOUBLE_EQ(minimumJerk(1.0), 1.0);
  EXPECT_DOUBLE_EQ(minimumJerk(0.5), 0.5);
  EXPECT_NEAR(minimumJerk(0.25), 10 * std::pow(0.25, 3) - 15 * std::pow(0.25, 4) + 6 * std::pow(0.25, 5), 1e-15);
  EXPECT_DOUBLE_EQ(fittsTime(0.2, 0.1, 0.07, 0.01), 0.2 + 0.1 * 3.0);
}

TEST(Motor, EndPointScatterGrowsWithAmplitude) {
  SubjectParams s;
  auto spread = [&](double D) {
    double ss = 0;
    for (int k = 0; k < 400; ++k) {
      MotorSystem m(s, std::uint64_t(k + 1));
      m.reset(Eigen::Vector3d::Zero(), 0.0, 0.0);
      m.moveBy(Eigen::Vector3d(D, 0, 0), 0.01, 0.0);
      const double e = m.q(100.0).x() - D;
      ss += e * e;
    }
    return std::sqrt(ss / 400);
  };
  const double s1 = spread(0.01), s2 = spread(0.08);
  EXPECT_GT(s2, 2.0 * s1);  // signal-dependent noise
  EXPECT_GT(s1, 0.5 * s.motor_noise_floor_m);
}

TEST(Motor, PressingSettlesOnTheAimedFeltForce) {
  SubjectParams s;
  s.force_variability = 0.0;
  MotorSystem m(s, 1);
  m.reset(Eigen::Vector3d::Zero(), -0.01, 0.0);  // 1 cm above the surface
  double t = 0;
  for (; t < 20; t += 1.0 / 30) m.update(t, 600.0 * std::max(0.0, m.depth()), false);
  EXPECT_NEAR(600.0 * m.depth(), s.force_target_n, 0.02);
}

TEST(Subject, DrawIsDeterministicBoundedAndVaries) {
  const SubjectParams a = drawSubject(3), b = drawSubject(3), c = drawSubject(4);
  EXPECT_EQ(toJson(a), toJson(b));
  EXPECT_NE(toJson(a), toJson(c));
  const SubjectDistribution d;
  SubjectParams x = a;
  for (const std::string& n : subjectParamNames()) {
    const ParamSpread* p = paramSpread(d, n);
    EXPECT_GE(*subjectParam(x, n), p->lo) << n;
    EXPECT_LE(*subjectParam(x, n), p->hi) << n;
  }
}

TEST(Loader, StrictOperatorSection) {
  const auto spec = parseOperatorSection(YAML::Load("{type: sonographer, subject_seed: 7, subject: {fitts_a_s: 0.3}}"), "s.yaml");
  EXPECT_EQ(spec.type, "sonographer");
  EXPECT_EQ(spec.sonographer.seed, 7u);
  EXPECT_DOUBLE_EQ(spec.sonographer.subject.fitts_a_s, 0.3);
  EXPECT_DOUBLE_EQ(spec.sonographer.subject.reaction_time_s, drawSubject(7).reaction_time_s);
  try {
    parseOperatorSection(YAML::Load("{type: sonographer, subject: {fitts_z: 1}}"), "s.yaml");
    FAIL() << "unknown key accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("operator.subject.fitts_z"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parseOperatorSection(YAML::Load("{type: robot}"), "s.yaml"), ConfigError);
  EXPECT_EQ(makeOperator(YAML::Load("{type: scripted}"), test::phantomPath()), nullptr);
  EXPECT_NE(makeOperator(YAML::Load("{type: sonographer}"), test::phantomPath()), nullptr);
}

// A scenario read from its text keeps the operator section's positions: an error names the line
// of the value (a tree edited in memory names none, Config.ATreeGivenAsNodesNamesNoLine)
TEST(Loader, OperatorErrorsNameTheScenarioLine) {
  const std::string text =
      "name: x\n"
      "teleop: {mode: vhmmt}\n"
      "operator:\n"
      "  type: sonographer\n"
      "  task:\n"
      "    hold_s: 20\n";
  const chain::Scenario s = chain::parseScenario(text, "s.yaml");
  ASSERT_TRUE(s.teleop.operator_lines);
  try {
    parseOperatorSection(s.teleop.operator_node, s.source, s.teleop.operator_lines);
    FAIL() << "accepted hold_s 20 (range [0, 10])";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), "s.yaml: key 'operator.task.hold_s': value '20' is outside [0, 10] (line 6)");
  }
  const chain::Scenario m = chain::parseScenario(YAML::Load(text), "m.yaml");
  EXPECT_FALSE(m.teleop.operator_lines);
}

// The task record names the console's mode and delay from the first percept on, also when the
// task never starts (before: MMT and 0 s until the alignment was done); none seen: null
TEST(Loader, TheTaskRecordNamesTheConsoleItSaw) {
  const chain::OperatorPtr op = makeOperator(YAML::Load("{type: sonographer}"), test::phantomPath());
  ASSERT_NE(op, nullptr);
  EXPECT_TRUE(op->summary()["mode"].is_null());
  EXPECT_TRUE(op->summary()["delay_s"].is_null());
  chain::Percept p;
  p.utime = 1000;
  p.mode = expert::ConsoleMode::kVHMMT;
  p.delay_s_shown = 0.7;
  p.fsm_state = expert::TeleopState::Idle;  // not teleoperating yet: the operator only waits
  op->act(p);
  EXPECT_EQ(op->summary()["mode"], "VHMMT");
  EXPECT_DOUBLE_EQ(op->summary()["delay_s"].get<double>(), 0.7);
}

// The task scans two named vessels of the phantom: names it lacks are a configuration error naming
// the key and the vessels the file has; another phantom's names are set in operator.task
TEST(Loader, TheTaskVesselsMustExistInThePhantom) {
  PhantomLayout L = PhantomLayout::load(test::phantomPath());
  TaskConfig task;
  EXPECT_NO_THROW(requireTaskVessels(L, task, "s.yaml"));
  L.vessels[1].name = "renal";
  try {
    requireTaskVessels(L, task, "s.yaml");
    FAIL() << "accepted a phantom without a vessel named 'branch'";
  } catch (const ConfigError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("s.yaml: key 'operator.task.branch_vessel'"), std::string::npos) << w;
    EXPECT_NE(w.find("its vessels: large, renal"), std::string::npos) << w;
  }
  const auto spec = parseOperatorSection(YAML::Load("{type: sonographer, task: {branch_vessel: renal}}"), "s.yaml");
  EXPECT_EQ(spec.sonographer.task.branch_vessel, "renal");
  EXPECT_NO_THROW(requireTaskVessels(L, spec.sonographer.task, "s.yaml"));
  EXPECT_THROW(parseOperatorSection(YAML::Load("{type: sonographer, task: {branch_vessel: large}}"), "s.yaml"),
               ConfigError);
}

// A preview is black where the sweep did not pass (mask 0). That region is "no data", not a
// lumen: with it drawn at the edge of the image, the vessel is still the one lumen seen, and
// reading the same picture without its mask does see a second, false lumen (test sanity).
TEST(Perception, PreviewRegionsWithoutSweepDataAreNotLumens) {
  test::KinematicPlant plant(test::HarnessConfig{});
  const double r = 0.004;
  chain::ShownImage img = shown(plant, -0.04, 0.005, M_PI / 2, 0.0005);
  img.mask = cv::Mat(img.image.size(), CV_8UC1, cv::Scalar(255));
  const int band = img.image.cols / 5;  // the left fifth (the lumen sits right of the centre)
  img.image.colRange(0, band).setTo(cv::Scalar(0));
  img.mask.colRange(0, band).setTo(cv::Scalar(0));
  const ImageObservation o = observeImage(img, 0.0, r);
  ASSERT_TRUE(o.coupled);
  ASSERT_EQ(o.n_lumens, 1);
  EXPECT_NEAR(o.lumen[0].lateral_m, 0.005, 0.0007);
  chain::ShownImage unmasked = img;
  unmasked.mask = cv::Mat();
  const ImageObservation u = observeImage(unmasked, 0.0, r);
  bool false_lumen = false;
  for (int i = 0; i < u.n_lumens; ++i) false_lumen |= u.lumen[i].lateral_m < -0.01;
  EXPECT_TRUE(false_lumen) << "the black band should look like a lumen without the mask";
}
