// The patient model (the depth camera's cloud the haptic fixture renders) covers the phantom's top
// face however the phantom sits on the board: level, tilted about either axis up to the loader's
// 45 deg, moved and turned. Before, the arm was left over the phantom at the sweep's end pose and
// shadowed part of the top face, and the crop box was aligned with s, so a face tilted more than
// ~15 deg rose out of it: 84 % of the face's 1 cm cells had a point level, 61 % rolled 0.25 rad,
// 69 % pitched 45 deg (now 100 % each).
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

#include "chain/follower.hpp"
#include "chain/phases.hpp"
#include "sim/rgbd_camera.hpp"
#include "tests/chain/phantom_pose.hpp"

namespace vhmmt::chain {
namespace {
namespace fs = std::filesystem;

struct Coverage {
  double cells = 0.0;  ///< fraction of the top face's 1 cm cells with a point within 4 mm of it
  int top_points = 0;
  double top_rms_mm = 0.0;  ///< RMS distance of those points from the true top face
};

/// The patient model of a phantom at this pose, with the arm where the sweep ends (20 mm above
/// the far end of its last pass), measured against the true top face.
Coverage coverage(const std::string& phantom) {
  Scenario s;
  s.phantom_path = phantom;
  Waypoint w;  // the sweep's last pose: lifted at the end of the pass at y = 12 mm
  w.xyz_p = Eigen::Vector3d(0.065, 0.012, 0.020);
  w.rpy = Eigen::Vector3d(0, 0, M_PI / 2);
  s.waypoints = {w};
  const Models m = Models::load(s);
  Follower rig(s, m);
  const sim::World& world = rig.world();
  const int cam = mj_name2id(world.model(), mjOBJ_CAMERA, sim::RgbdCameraConfig{}.camera_name.c_str());
  const Eigen::Isometry3d sTr = rig.sTw() * sim::cameraWTr(world.data(), cam);  // a perfect calibration
  const Eigen::Isometry3d sTp = rig.sTw() * m.phantom->wTp;
  const PatientModelResult r =
      patientModelPhase(s, rig, sTr, sTp.translation(), sTp.linear().col(2), PhaseCache{});
  const Eigen::Vector3d half = 0.5 * m.phantom->size_m;
  bool hit[15][10] = {};
  Coverage c;
  double sq = 0.0;
  for (const auto& p_s : r.cloud_s) {
    const Eigen::Vector3d p = sTp.inverse() * p_s;
    if (std::abs(p.z()) > 0.004 || std::abs(p.x()) > half.x() || std::abs(p.y()) > half.y()) continue;
    ++c.top_points;
    sq += p.z() * p.z();
    hit[std::min(14, int((p.x() + half.x()) / 0.01))][std::min(9, int((p.y() + half.y()) / 0.01))] = true;
  }
  int n = 0;
  for (auto& row : hit)
    for (bool h : row) n += h;
  c.cells = n / 150.0;
  c.top_rms_mm = 1e3 * std::sqrt(sq / std::max(1, c.top_points));
  std::printf("%-34s %4zu points, top face: %4d points (RMS %.2f mm off it), %.0f %% of its 1 cm cells\n",
              fs::path(phantom).filename().c_str(), r.cloud_s.size(), c.top_points, c.top_rms_mm, 100 * c.cells);
  return c;
}

TEST(PatientModel, CoversTheTopFaceOfALevelATiltedAndAMovedPhantomAlike) {
  const Coverage level = coverage(test::referencePhantomPath());
  EXPECT_GE(level.cells, 0.97);
  struct Pose {
    const char* name;
    const char* xyz;
    const char* rpy;
  };
  for (const Pose& q : {Pose{"roll", "[0.50, 0.00, 0.080]", "[0.25, 0.0, 0.0]"},
                        Pose{"pitch", "[0.50, 0.00, 0.090]", "[0.0, 0.35, 0.0]"},
                        Pose{"pitch45", "[0.50, 0.00, 0.100]", "[0.0, 0.785, 0.0]"},
                        Pose{"moved", "[0.45, 0.08, 0.075]", "[0.2, 0.0, 0.6]"}}) {
    const Coverage c = coverage(test::phantomWithPose(q.name, q.xyz, q.rpy));
    EXPECT_GE(c.cells, level.cells - 0.03) << q.name << " " << q.rpy;
    EXPECT_LT(c.top_rms_mm, 2.5) << q.name;
  }
}

}  // namespace
}  // namespace vhmmt::chain
