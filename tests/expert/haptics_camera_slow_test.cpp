// The virtual fixture built from what the follower's RGB-D camera actually sees: depth frames of
// the phantom scene (sim::RgbdCamera, with its depth noise), compounded in the follower base s
// with the hand-eye transform, stored in the octree; the force on the phantom top must point
// along the phantom's normal, and the proxy must stay on its top surface.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>

#include "expert/point_cloud_model.hpp"
#include "expert/virtual_fixture.hpp"
#include "sim/rgbd_camera.hpp"
#include "sim/world.hpp"

using namespace vhmmt;
using namespace vhmmt::expert;
using Eigen::Vector3d;

TEST(HapticsCamera, FixtureFromCompoundedDepthFramesOfThePhantom) {
  const std::string src = VHMMT_SOURCE_DIR;
  sim::WorldConfig wc;
  wc.urdf_path = src + "/models/panda/panda_probe.urdf";
  wc.phantom_path = src + "/models/phantom/branched_vessel.yaml";
  sim::World world(wc);
  world.forward();
  sim::RgbdCamera cam(world.model());
  // sTr: here the simulator's ground truth (the calibration tests cover estimating it)
  const Eigen::Isometry3d sTr = world.wTs().inverse() * cam.wTr(world.data());
  // D435-like depth noise is ~4 mm at this range: the static camera's depth is averaged per
  // pixel over 30 frames first, then voxel-compounded and smoothed in s
  DepthFrameAverager avg;
  sim::CameraIntrinsics K;
  for (int f = 0; f < 30; ++f) {
    sim::RgbdFrame frame;
    cam.capture(world.model(), world.data(), f * 66667, &frame, false, true);
    avg.add(frame.depth);
    K = frame.intrinsics;
  }
  PointCloudCompounder comp;
  comp.addFrame(sTr, avg.points(K.fx, K.fy, K.cx, K.cy, 15, 1, 2.0));
  auto model = std::make_shared<PointCloudModel>();
  model->build(comp.compounded());
  std::printf("averaged %d depth frames, compounded into %zu points (%zu octree leaves)\n", avg.frames(), model->size(),
              model->leaves());
  ASSERT_GT(model->size(), 1000u);

  const Eigen::Isometry3d sTp = world.wTs().inverse() * world.phantomPose();  // top centre, z up
  const Vector3d n = sTp.linear().col(2);
  {
    PointCloudModel::Scratch sc;
    std::vector<std::uint32_t> idx;
    for (double dz : {0.0, -0.03, -0.06, -0.07}) {
      const int k = model->nearest(sTp * Vector3d(0, 0, dz), 50, 0.01, sc, idx);
      std::printf("points within 10 mm of the phantom axis at %.0f mm: %d\n", dz * 1e3, k);
    }
  }
  // the camera's ~3 mm pixel footprint at 0.9 m and the residual noise call for a wider
  // plane-fit neighbourhood than the clean synthetic clouds
  VirtualFixtureConfig vc;
  vc.n_neighbors = 32;
  vc.search_radius_m = 0.012;
  VirtualFixture vf(model, vc);
  double worst_deg = 0.0;
  for (const Vector3d& xy_p : {Vector3d(0, 0, 0), Vector3d(0.03, 0.02, 0), Vector3d(-0.04, -0.02, 0)}) {
    const Vector3d top = sTp * xy_p;
    vf.reset(top + 0.03 * n);
    FixtureOutput o;
    const int steps = 400;  // 0.1 m/s down to 4 mm below the top
    for (int k = 1; k <= steps; ++k) o = vf.update(top + (0.03 - 0.034 * k / steps) * n, -0.085 * n);
    for (int k = 0; k < 10; ++k) o = vf.update(top - 0.004 * n, Vector3d::Zero());
    ASSERT_TRUE(o.in_contact) << "at phantom point " << xy_p.transpose();
    const double err = std::atan2(o.force_n.cross(n).norm(), o.force_n.dot(n)) * 180.0 / 3.14159265358979323846;
    const double height_mm = (o.proxy_m - top).dot(n) * 1e3;
    std::printf("phantom (%.2f, %.2f): force %.2f N, %.2f deg off the normal, proxy %.2f mm from the top\n",
                xy_p.x(), xy_p.y(), o.force_n.norm(), err, height_mm);
    worst_deg = std::max(worst_deg, err);
    EXPECT_LT(err, 5.0);
    EXPECT_LT(std::abs(height_mm), 1.5);  // depth noise and compounding bias of the D435-like model
  }
  RecordProperty("worst_force_direction_deg", std::to_string(worst_deg));
}
