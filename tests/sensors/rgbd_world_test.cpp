// Sensors on the real scene (sim::World): the RGB-D point cloud lands on the phantom's top
// surface, and the ultrasound simulator runs from World's probe pose, phantom pose and contact.
#include <gtest/gtest.h>

#include "sim/rgbd_camera.hpp"
#include "sim/ultrasound.hpp"
#include "sim/world.hpp"

namespace vhmmt::sim {
namespace {

WorldConfig sceneConfig() {
  WorldConfig c;
  c.urdf_path = std::string(VHMMT_SOURCE_DIR) + "/models/panda/panda_probe.urdf";
  c.phantom_path = std::string(VHMMT_SOURCE_DIR) + "/models/phantom/branched_vessel.yaml";
  return c;
}

TEST(RgbdWorld, PointCloudLandsOnThePhantomTopSurface) {
  World world(sceneConfig());
  world.forward();
  RgbdCameraConfig cfg;
  cfg.noise.enabled = false;
  RgbdCamera cam(world.model(), cfg);
  RgbdFrame f;
  cam.capture(world.model(), world.data(), world.timeUs(), &f);
  // ground-truth extrinsics match the configured camera placement
  EXPECT_LT((f.wTr.translation() - world.config().camera.pos_w).norm(), 1e-6);
  const Eigen::Vector3d look = (world.config().camera.target_w - world.config().camera.pos_w).normalized();
  EXPECT_GT(f.wTr.linear().col(2).dot(look), 0.9999);

  const auto pts = depthToPointCloud(f.depth, f.intrinsics, 1);
  const Eigen::Isometry3d pTw = world.phantomPose().inverse();
  const Eigen::Vector3d size = world.phantom().size_m;
  int near_top = 0, on_top = 0;
  for (const auto& p_r : pts) {
    const Eigen::Vector3d p_p = pTw * (f.wTr * p_r.cast<double>());
    // inside the block's footprint (5 mm margin) and within 3 cm of its top: phantom or probe/arm
    if (std::abs(p_p.x()) > 0.5 * size.x() - 0.005 || std::abs(p_p.y()) > 0.5 * size.y() - 0.005) continue;
    if (std::abs(p_p.z()) > 0.03) continue;
    ++near_top;
    on_top += std::abs(p_p.z()) < 0.001;
  }
  std::printf("points near the phantom top: %d, on it within 1 mm: %d\n", near_top, on_top);
  EXPECT_GT(near_top, 500);
  EXPECT_GT(on_top, 0.9 * near_top);  // the rest: the probe and arm above the gel
}

TEST(RgbdWorld, UltrasoundFromWorldState) {
  World world(sceneConfig());
  world.forward();
  UltrasoundSimulator us(world.phantom());
  const UltrasoundInput in = ultrasoundInputFromWorld(world);
  EXPECT_TRUE(in.wTu.isApprox(world.probePose()));
  const UltrasoundFrame f = us.simulate(in);
  ASSERT_EQ(f.image.rows, 384);
  ASSERT_EQ(f.image.cols, 256);
  if (!world.contact().in_contact) {
    // probe in the air: no tissue echo below the lens ring-down (first ~10 mm), black at mid depth
    const cv::Mat mid = f.image.rowRange(int(0.012 / f.pixel_spacing_axial_m), int(0.030 / f.pixel_spacing_axial_m));
    EXPECT_LT(cv::mean(mid)[0], 1.0);
  }
  EXPECT_EQ(f.time_us, world.timeUs());
}

}  // namespace
}  // namespace vhmmt::sim
