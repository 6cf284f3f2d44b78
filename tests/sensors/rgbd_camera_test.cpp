// RGB-D camera on a hand-made scene: metric depth of known planes, intrinsics/extrinsics,
// point clouds, the noise model and PLY export. Headless (OSMesa).
#include "sim/rgbd_camera.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <memory>

namespace vhmmt::sim {
namespace {

// A floor plane at z = 0, a 10 x 10 x 20 cm box on it at x = 0.2, a camera 1 m above the floor
// looking straight down ("rgbd") and one looking at the origin from 45 degrees ("tilted").
const char* kScene = R"(
<mujoco>
  <statistic extent="1.5" center="0 0 0"/>
  <visual>
    <quality offsamples="0" shadowsize="0"/>
    <map znear="0.01" zfar="3"/>
  </visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom type="plane" size="3 3 0.1" rgba="0.5 0.5 0.5 1"/>
    <geom name="box" type="box" pos="0.2 0 0.1" size="0.05 0.05 0.1" rgba="0.8 0.2 0.2 1"/>
    <camera name="rgbd" pos="0 0 1" xyaxes="1 0 0 0 1 0" fovy="42"/>
    <camera name="tilted" pos="0 -0.8 0.8" xyaxes="1 0 0 0 0.70710678 0.70710678" fovy="42"/>
  </worldbody>
</mujoco>
)";

class RgbdCameraTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto path = std::filesystem::temp_directory_path() / "vhmmt_rgbd_test_scene.xml";
    std::ofstream(path) << kScene;
    char err[1000] = "";
    m_ = mj_loadXML(path.c_str(), nullptr, err, sizeof err);
    ASSERT_NE(m_, nullptr) << err;
    d_ = mj_makeData(m_);
    mj_forward(m_, d_);
  }
  void TearDown() override {
    if (d_) mj_deleteData(d_);
    if (m_) mj_deleteModel(m_);
  }
  static RgbdCameraConfig noNoise(const std::string& name, int w = 320, int h = 240) {
    RgbdCameraConfig c;
    c.camera_name = name;
    c.width = w;
    c.height = h;
    c.noise.enabled = false;
    return c;
  }
  mjModel* m_ = nullptr;
  mjData* d_ = nullptr;
};

TEST_F(RgbdCameraTest, DepthOfAKnownPlaneWithin1mm) {
  RgbdCamera cam(m_, noNoise("rgbd"));
  RgbdFrame f;
  cam.capture(m_, d_, 1000, &f);
  ASSERT_EQ(f.depth.rows, 240);
  ASSERT_EQ(f.depth.cols, 320);
  // the floor is 1 m from the camera along the optical axis everywhere off the box
  int checked = 0;
  double max_err = 0.0;
  const Eigen::Isometry3d wTr = f.wTr;
  for (int v = 0; v < f.depth.rows; v += 3)
    for (int u = 0; u < f.depth.cols; u += 3) {
      const float z = f.depth.at<float>(v, u);
      const Eigen::Vector3d p_w = wTr * Eigen::Vector3d((u - f.intrinsics.cx) / f.intrinsics.fx * z,
                                                        (v - f.intrinsics.cy) / f.intrinsics.fy * z, z);
      if (p_w.x() > 0.14 && p_w.x() < 0.26 && std::abs(p_w.y()) < 0.06) continue;  // box
      max_err = std::max(max_err, std::abs(z - 1.0));
      ++checked;
    }
  EXPECT_GT(checked, 5000);
  EXPECT_LT(max_err, 0.001);
  // box top (z = 0.2) under its centre: 0.8 m
  const Eigen::Vector3d c_r = wTr.inverse() * Eigen::Vector3d(0.2, 0.0, 0.2);
  const double u = f.intrinsics.fx * c_r.x() / c_r.z() + f.intrinsics.cx;
  const double v = f.intrinsics.fy * c_r.y() / c_r.z() + f.intrinsics.cy;
  EXPECT_NEAR(f.depth.at<float>(int(std::lround(v)), int(std::lround(u))), 0.8, 0.001);
}

TEST_F(RgbdCameraTest, IntrinsicsAndExtrinsicsAreGroundTruth) {
  RgbdCamera cam(m_, noNoise("tilted"));
  const CameraIntrinsics& K = cam.intrinsics();
  EXPECT_NEAR(K.fy, 120.0 / std::tan(21.0 * M_PI / 180.0), 1e-9);
  EXPECT_DOUBLE_EQ(K.fx, K.fy);
  EXPECT_DOUBLE_EQ(K.cx, 159.5);
  EXPECT_DOUBLE_EQ(K.cy, 119.5);
  const Eigen::Isometry3d wTr = cam.wTr(d_);
  // OpenCV frame: z_r looks at the origin, y_r points down in the image (towards -z world here)
  EXPECT_LT((wTr.translation() - Eigen::Vector3d(0, -0.8, 0.8)).norm(), 1e-9);
  EXPECT_LT((wTr.linear().col(2) - Eigen::Vector3d(0, 0.70710678, -0.70710678)).norm(), 1e-6);
  EXPECT_LT((wTr.linear().col(0) - Eigen::Vector3d(1, 0, 0)).norm(), 1e-6);
  // the world origin projects to the principal point, at depth 0.8 sqrt(2)
  RgbdFrame f;
  cam.capture(m_, d_, 0, &f);
  EXPECT_NEAR(0.5 * (f.depth.at<float>(119, 159) + f.depth.at<float>(120, 160)), 0.8 * std::sqrt(2.0), 0.002);
}

TEST_F(RgbdCameraTest, PointCloudLandsOnTheFloorFromAnObliqueView) {
  RgbdCamera cam(m_, noNoise("tilted"));
  RgbdFrame f;
  cam.capture(m_, d_, 0, &f);
  const auto pts = depthToPointCloud(f.depth, f.intrinsics, 2);
  ASSERT_GT(pts.size(), 5000u);
  int on_floor = 0, total = 0;
  for (const auto& p : pts) {
    const Eigen::Vector3d w = f.wTr * p.cast<double>();
    if (w.x() > 0.14 && w.x() < 0.26 && std::abs(w.y()) < 0.06) continue;  // box
    ++total;
    on_floor += std::abs(w.z()) < 0.001;
  }
  EXPECT_GT(on_floor, 0.99 * total);
}

TEST_F(RgbdCameraTest, FarFloorIsAtTheTopOfAnObliqueView) {
  RgbdCamera cam(m_, noNoise("tilted"));
  RgbdFrame f;
  cam.capture(m_, d_, 0, &f);
  const float top = f.depth.at<float>(5, 160), bottom = f.depth.at<float>(234, 160);
  // ray through row v: angle below the optical axis atan((v - cy) / fy); floor distance along z_r
  auto expected = [&](int v) {
    const double a = std::atan((v - f.intrinsics.cy) / f.intrinsics.fy);  // + = downwards in the image
    const double elev = M_PI / 4 + a;                                     // below the horizon
    const double range = 0.8 / std::sin(elev);                           // along the ray
    return range * std::cos(a);                                           // along z_r
  };
  EXPECT_NEAR(top, expected(5), 0.002);
  EXPECT_NEAR(bottom, expected(234), 0.002);
  EXPECT_GT(top, bottom);
}

TEST_F(RgbdCameraTest, RgbRowsAreTopDown) {
  // camera looking down with y_mujoco = +y_world: the image top row sees +y. Put a red box at +y.
  RgbdCamera cam(m_, noNoise("rgbd"));
  RgbdFrame f;
  cam.capture(m_, d_, 0, &f);
  // box at +x world = right of the image (x_r = x_world); it is red
  const Eigen::Vector3d c_r = f.wTr.inverse() * Eigen::Vector3d(0.2, 0.0, 0.2);
  const int u = int(std::lround(f.intrinsics.fx * c_r.x() / c_r.z() + f.intrinsics.cx));
  const int v = int(std::lround(f.intrinsics.fy * c_r.y() / c_r.z() + f.intrinsics.cy));
  EXPECT_GT(u, 160);
  const cv::Vec3b px = f.rgb.at<cv::Vec3b>(v, u);
  EXPECT_GT(px[0], px[1] + 40) << "RGB order, red box";
  // y: world +y is up in the image (v < cy) for this camera (y_r = -y_world)
  EXPECT_LT((f.wTr.linear().col(1) - Eigen::Vector3d(0, -1, 0)).norm(), 1e-6);
}

TEST_F(RgbdCameraTest, NoiseGrowsWithRangeIsSeededAndDropsOut) {
  RgbdCameraConfig cfg = noNoise("rgbd");
  cfg.noise.enabled = true;
  cfg.noise.random_dropout = 0.0;
  RgbdCamera cam(m_, cfg);
  RgbdFrame a, b, c;
  cam.capture(m_, d_, 5000, &a);
  cam.capture(m_, d_, 5000, &b);
  cam.capture(m_, d_, 6000, &c);
  EXPECT_EQ(cv::norm(a.depth, b.depth, cv::NORM_INF), 0.0);  // same key -> same realisation
  EXPECT_GT(cv::norm(a.depth, c.depth, cv::NORM_INF), 0.0);
  // std on the floor (1 m) matches sigma0 + Z^2 s / (f B)
  std::vector<double> err;
  for (int v = 10; v < 230; ++v)
    for (int u = 10; u < 130; ++u) {  // left part of the image: floor only
      const float z = a.depth.at<float>(v, u);
      if (z > 0) err.push_back(z - 1.0);
    }
  ASSERT_GT(err.size(), 10000u);
  double s2 = 0;
  for (double e : err) s2 += e * e;
  const double sd = std::sqrt(s2 / err.size());
  const double expect = cfg.noise.sigma0_m + cfg.noise.subpixel_disparity_px / (cfg.noise.sensor_focal_px * cfg.noise.baseline_m);
  EXPECT_NEAR(sd, expect, 0.15 * expect);
  // out of range: nothing comes back
  RgbdCameraConfig near = cfg;
  near.noise.max_range_m = 0.9;
  RgbdCamera cam2(m_, near);
  RgbdFrame e;
  cam2.capture(m_, d_, 0, &e);
  EXPECT_EQ(cv::countNonZero(e.depth.colRange(0, 120)), 0);
  // grazing incidence drops out: the tilted view sees the floor at 45 +- 21 degrees; with a
  // 55-degree limit the top rows (far floor, up to 66 deg) lose returns, the bottom rows do not
  RgbdCameraConfig tilt = cfg;
  tilt.camera_name = "tilted";
  tilt.noise.grazing_angle_deg = 55.0;
  RgbdCamera cam3(m_, tilt);
  cam3.capture(m_, d_, 0, &e);
  const int top = cv::countNonZero(e.depth.rowRange(2, 40)), bottom = cv::countNonZero(e.depth.rowRange(200, 238));
  std::printf("grazing: returns in top rows %d, bottom rows %d\n", top, bottom);
  EXPECT_LT(top, 0.85 * bottom);
  EXPECT_GT(bottom, 0.95 * 38 * 320);
}

TEST_F(RgbdCameraTest, RendererIsMovable) {
  OffscreenRenderer r(m_, 64, 48);
  OffscreenRenderer r2(std::move(r));
  r2.renderCamera(m_, d_, 0);
  std::vector<uint8_t> rgb(64 * 48 * 3);
  std::vector<float> depth(64 * 48);
  r2.read(rgb.data(), depth.data());
  EXPECT_GT(depth[24 * 64 + 32], 0.0f);
  EXPECT_LT(depth[24 * 64 + 32], 1.0f);
  EXPECT_THROW(r.renderCamera(m_, d_, 0), std::logic_error);
  OffscreenRenderer r3(m_, 2000, 1500);  // larger than the model's default offscreen buffer
  r3.renderCamera(m_, d_, 0);
  EXPECT_THROW(RgbdCamera(m_, noNoise("nope")), std::invalid_argument);
}

TEST_F(RgbdCameraTest, PlyExportAsciiAndBinary) {
  RgbdCamera cam(m_, noNoise("tilted"));
  RgbdFrame f;
  cam.capture(m_, d_, 0, &f);
  std::vector<std::array<uint8_t, 3>> col;
  const auto pts = depthToPointCloud(f.depth, f.intrinsics, 4, 10.0, &f.rgb, &col);
  ASSERT_EQ(col.size(), pts.size());
  const auto dir = std::filesystem::temp_directory_path();
  for (bool binary : {false, true}) {
    const std::string path = (dir / (binary ? "vhmmt_rgbd_b.ply" : "vhmmt_rgbd_a.ply")).string();
    savePly(path, pts, col, binary, binary ? "world frame w" : "camera frame r (x right, y down, z forward)");
    std::ifstream in(path, std::ios::binary);
    std::string line, header;
    while (std::getline(in, line) && line != "end_header") header += line + "\n";
    // the header names the frame the points are in
    EXPECT_NE(header.find(binary ? "comment frame world frame w\n" : "comment frame camera frame r"), std::string::npos);
    EXPECT_NE(header.find("element vertex " + std::to_string(pts.size())), std::string::npos);
    EXPECT_NE(header.find(binary ? "binary_little_endian" : "ascii"), std::string::npos);
    if (binary) {
      float xyz[3];
      in.read(reinterpret_cast<char*>(xyz), sizeof xyz);
      EXPECT_FLOAT_EQ(xyz[2], pts[0].z());
      const auto size = std::filesystem::file_size(path);
      EXPECT_EQ(size, in.tellg() - std::streamoff(12) + std::streamoff(pts.size() * 15));
    } else {
      float x, y, z;
      in >> x >> y >> z;
      EXPECT_NEAR(z, pts[0].z(), 1e-4);
    }
  }
  EXPECT_THROW(savePly("/nonexistent_dir/x.ply", pts), std::runtime_error);
}

}  // namespace
}  // namespace vhmmt::sim
