// Steady holding on the full simulation: the robot (joint impedance, lockstep MuJoCo) presses the
// probe into the phantom and holds its goal; the B-mode frames taken at the chain's ultrasound
// rate must then be steady (consecutive-frame NCC >= 0.95, issue 13). Also measures where any
// frame-to-frame motion comes from: the probe pose in the phantom frame (along the beam, lateral,
// elevational) and the contact state (force, indentation).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "controllers/joint_impedance.hpp"
#include "sim/robot.hpp"
#include "sim/ultrasound.hpp"
#include "sim/world.hpp"
#include "tests/sensors/us_test_util.hpp"

namespace vhmmt::sim {
namespace {

const ctrl::Kinematics& kin() {
  static const ctrl::Kinematics k = ctrl::Kinematics::fromUrdf("models/panda/panda_probe.urdf");
  return k;
}

Eigen::Isometry3d downPose(const Eigen::Vector3d& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  T.translation() = p;
  return T;
}

WorldConfig worldAt(const Eigen::Isometry3d& sTf) {
  WorldConfig wc;
  wc.urdf_path = "models/panda/panda_probe.urdf";
  wc.phantom_path = "models/phantom/branched_vessel.yaml";
  ctrl::Vec7 home;
  home << 0, 0, 0, -1.5708, 0, 1.5708, -0.7854;
  const ctrl::IkResult r = ctrl::InverseKinematics(kin()).solve(sTf, home);
  EXPECT_TRUE(r.success) << r.message;
  for (int i = 0; i < 7; ++i) wc.initial_q[i] = r.q[i];
  return wc;
}

double ncc(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat fa, fb;
  a.convertTo(fa, CV_64F);
  b.convertTo(fb, CV_64F);
  fa -= cv::mean(fa)[0];
  fb -= cv::mean(fb)[0];
  return fa.dot(fb) / std::sqrt(fa.dot(fa) * fb.dot(fb));
}

TEST(UltrasoundHold, HeldProbeGivesSteadyFrames) {
  // flange 1 cm + 0.16 m above the gel surface (z = 0.06 m), then 3 mm into the gel over 1 s
  const Eigen::Vector3d above(0.5, 0.0, 0.06 + 0.16 + 0.01);
  World world(worldAt(downPose(above)));
  RobotConfig rc;
  rc.limit_rate = false;
  Robot robot(world, rc);
  ctrl::JointImpedanceConfig jc;
  // VHMMT_HOLD_KE=<1/s>: another drift-compensation gain (0 = none), to tell its share of the motion
  if (const char* e = std::getenv("VHMMT_HOLD_KE")) jc.k_e = ctrl::Vec7::Constant(std::atof(e));
  ctrl::JointImpedanceController ctl(kin(), robot.model(), jc);
  const auto cb = ctl.callback();
  UltrasoundSimulator us(world.phantom());
  constexpr int kFramePeriodMs = 100;  // chain/spec.hpp: ultrasound_hz = 10
  // the press ends at 1 s; frames from 0.5 s later (the settling after a press: docs/ultrasound.md)
  constexpr int kSettleMs = 1500, kEndMs = 4500;
  std::vector<UltrasoundFrame> frames;
  std::vector<ContactState> contacts;
  for (int k = 0; k <= kEndMs; ++k) {
    const double t = 1e-3 * k;
    const double z = above.z() - std::min(1.0, t / 1.0) * 0.013;
    ctl.submitGoal(robot.lastState().time_us, downPose({above.x(), above.y(), z}));
    ASSERT_NO_THROW(robot.controlOnce(cb)) << "cycle " << k;
    if (k >= kSettleMs && k % kFramePeriodMs == 0) {
      frames.push_back(us.simulate(ultrasoundInputFromWorld(world, frames.size())));
      contacts.push_back(world.contact());
    }
  }
  ASSERT_GE(frames.size(), 10u);
  ASSERT_TRUE(contacts.back().in_contact);
  double worst = 1.0, max_axial_um = 0.0, sum_axial_um = 0.0, last_s_um = 0.0;
  std::printf("frame  force (N)  indent (um)  d_axial (um)  d_lateral (um)  d_elev (um)  NCC\n");
  for (size_t i = 1; i < frames.size(); ++i) {
    // probe motion between frames in the previous frame's image axes (u), phantom-fixed
    const Eigen::Vector3d d = frames[i - 1].pTu.linear().transpose() *
                              (frames[i].pTu.translation() - frames[i - 1].pTu.translation());
    const cv::Mat a = frames[i - 1].image.rowRange(38, 346), b = frames[i].image.rowRange(38, 346);
    const double n = ncc(a, b);
    worst = std::min(worst, n);
    max_axial_um = std::max(max_axial_um, std::abs(1e6 * d.z()));
    sum_axial_um += 1e6 * d.z();
    if (i + 10 >= frames.size()) last_s_um = std::max(last_s_um, 1e6 * d.norm());
    std::printf("%5zu  %8.3f  %10.1f  %11.2f  %13.2f  %11.2f  %.3f\n", i, contacts[i].normal_force_n,
                1e6 * contacts[i].indentation_m, 1e6 * d.z(), 1e6 * d.x(), 1e6 * d.y(), n);
  }
  const double mean_axial_um = sum_axial_um / double(frames.size() - 1);
  std::printf("held probe: mean axial motion %.2f um/frame, max %.2f um, last second max |d| %.2f um/frame, "
              "worst consecutive NCC %.3f\n", mean_axial_um, max_axial_um, last_s_um, worst);
  EXPECT_GT(contacts.back().normal_force_n, 1.0);  // it really presses
  EXPECT_GE(worst, 0.95);
  // the motion settles (a transient after the press, not a steady creep)
  EXPECT_LT(last_s_um, 5.0);
}

}  // namespace
}  // namespace vhmmt::sim
