// The whole chain (scenarios/teleop_demo.yaml, shortened) on a level and on tilted phantoms: the
// scripted operator's task is given in the phantom frame, so what the expert feels and sees, and
// how deep the probe is commanded below the gel, must not depend on the tilt. Before the fixes,
// here: the arm's shadow left a hole in the patient model under the operator's path (0.25 rad
// roll: no fixture there, the hand went the full 4 mm press depth down, 3.2 mm deep on average,
// 11.4 N at the phantom against 5.1 N level), and the device's end stop bent the script's path
// into a pitched phantom (0.35 rad: 3.6 N felt against 0.9 N, 8.8 N at the phantom).
//
// Not compared: the contact force of the pitched phantom is lower than level (2.9 vs 6.1 N peak),
// because Algorithm 1's joint stiffness seen at the probe face along that phantom's normal is a
// third lower (1.0-1.2 vs 1.3-1.8 kN/m, J K^-1 J^T at the press poses): the same commanded depth
// presses less. The test bounds the contact force from above only.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "chain/teleop.hpp"
#include "tests/chain/phantom_pose.hpp"

using namespace vhmmt;
namespace fs = std::filesystem;

namespace {

struct TeleopRun {
  chain::RunSummary sum;
  double depth_mm = 0.0;  ///< mean depth of the commanded probe face below the true top face while evaluated
};

TeleopRun run(const std::string& name, const std::string& phantom) {
  chain::Scenario s = chain::loadScenario("scenarios/teleop_demo.yaml");
  s.phantom_path = phantom;
  s.teleop.duration_s = 10.0;  // alignment, lead-in, the press at the first waypoint, the slide to x = 0
  s.teleop.sweep.lines_y_m = {0.0};
  s.teleop.sweep.pass_duration_s = 4.0;
  s.output.video = false;
  s.output.frames = false;
  s.output.lcm_log = false;
  const fs::path out = fs::temp_directory_path() / ("vhmmt_tilted_" + name);
  fs::remove_all(out);
  TeleopRun r;
  r.sum = chain::runTeleop(s, out.string());
  std::ifstream csv(out / "preview_eval.csv");  // t_s,x_p_m,y_p_m,z_p_m,...: the commanded probe in the true p
  std::string line;
  std::getline(csv, line);
  double sum = 0.0;
  int n = 0;
  while (std::getline(csv, line)) {
    std::vector<double> v;
    std::stringstream in(line);
    for (std::string f; std::getline(in, f, ',');) v.push_back(std::stod(f));
    sum += -v.at(3);
    ++n;
  }
  r.depth_mm = n ? 1e3 * sum / n : 0.0;
  std::printf("%-6s felt %.2f N, contact %.2f N, preview NCC %.3f (coverage %.3f), commanded %.2f mm deep (%d "
              "evaluations)\n", name.c_str(), r.sum.tele.haptic_force_max_n, r.sum.follower.max_contact_force_n,
              r.sum.tele.preview_ncc_mean, r.sum.tele.preview_coverage_mean, r.depth_mm, n);
  return r;
}

}  // namespace

TEST(TiltedPhantom, TheExpertFeelsAndSeesWhatALevelPhantomGives) {
  const TeleopRun level = run("level", test::referencePhantomPath());
  EXPECT_GT(level.sum.tele.preview_ncc_samples, 5u);
  ASSERT_GT(level.depth_mm, 0.5);  // the script pressed
  for (const auto& [name, xyz, rpy] : {std::tuple<const char*, const char*, const char*>{"roll", "[0.50, 0.00, 0.080]", "[0.25, 0.0, 0.0]"},
                                       {"pitch", "[0.50, 0.00, 0.090]", "[0.0, 0.35, 0.0]"}}) {
    const TeleopRun t = run(name, test::phantomWithPose(std::string("slow_") + name, xyz, rpy));
    EXPECT_TRUE(t.sum.follower.reflex.empty()) << name << ": " << t.sum.follower.reflex;
    EXPECT_EQ(t.sum.follower.safety.rejected_jump, 0u) << name;
    // the fixture: the hand stops at the same (cloud) surface; 0.3 N = 0.5 mm on the 600 N/m spring
    EXPECT_NEAR(t.sum.tele.haptic_force_max_n, level.sum.tele.haptic_force_max_n, 0.3) << name;
    // the commanded depth below the true surface: the hand stops on the cloud, whose depth noise
    // leaves local biases along the path (mean over the path, seed 1: +0.2 mm level, +0.6 mm
    // rolled or pitched; seeds 2 and 3: -0.03 to +0.12 mm)
    EXPECT_NEAR(t.depth_mm, level.depth_mm, 0.5) << name;
    EXPECT_NEAR(t.sum.tele.preview_ncc_mean, level.sum.tele.preview_ncc_mean, 0.01) << name;
    EXPECT_NEAR(t.sum.tele.preview_coverage_mean, level.sum.tele.preview_coverage_mean, 0.02) << name;
    EXPECT_LT(t.sum.follower.max_contact_force_n, level.sum.follower.max_contact_force_n + 1.5) << name;
  }
}
