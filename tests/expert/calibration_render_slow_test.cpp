// Hand-eye calibration on rendered images: sim::World with the default ArUco markers
// (sim/markers) on the Panda, the scene's "rgbd" camera rendered offscreen (OSMesa), markers
// detected with cv::aruco, sTr solved and compared with the simulator's ground truth.
// A minimal renderer lives here so that the test depends only on MuJoCo and OSMesa.
#include <GL/osmesa.h>
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <random>

#include "controllers/kinematics.hpp"
#include "expert/calibration.hpp"
#include "sim/markers.hpp"
#include "sim/world.hpp"

using namespace vhmmt;
using namespace vhmmt::expert;
using Eigen::Isometry3d;
using Eigen::Vector3d;

namespace {
constexpr double kPi = 3.14159265358979323846;

class MiniRenderer {
 public:
  MiniRenderer(const mjModel* m, int w, int h) : w_(w), h_(h), buf_(static_cast<size_t>(w) * h * 4) {
    ctx_ = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 8, nullptr);
    if (!ctx_ || !OSMesaMakeCurrent(ctx_, buf_.data(), GL_UNSIGNED_BYTE, w, h)) throw std::runtime_error("OSMesa context");
    mjv_defaultScene(&scn_);
    mjv_defaultOption(&opt_);
    mjr_defaultContext(&con_);
    mjv_makeScene(m, &scn_, 3000);
    mjr_makeContext(m, &con_, mjFONTSCALE_100);
    mjr_setBuffer(mjFB_OFFSCREEN, &con_);
  }
  ~MiniRenderer() {
    mjr_freeContext(&con_);
    mjv_freeScene(&scn_);
    OSMesaDestroyContext(ctx_);
  }
  /// RGB, rows top-down.
  cv::Mat render(const mjModel* m, mjData* d, int cam_id) {
    OSMesaMakeCurrent(ctx_, buf_.data(), GL_UNSIGNED_BYTE, w_, h_);
    mjvCamera cam;
    mjv_defaultCamera(&cam);
    cam.type = mjCAMERA_FIXED;
    cam.fixedcamid = cam_id;
    const mjrRect vp{0, 0, w_, h_};
    mjv_updateScene(m, d, &opt_, nullptr, &cam, mjCAT_ALL, &scn_);
    mjr_render(vp, &scn_, &con_);
    cv::Mat img(h_, w_, CV_8UC3);
    mjr_readPixels(img.data, nullptr, vp, &con_);
    cv::Mat flipped;
    cv::flip(img, flipped, 0);
    return flipped;
  }

 private:
  int w_, h_;
  std::vector<unsigned char> buf_;
  OSMesaContext ctx_ = nullptr;
  mjvScene scn_;
  mjrContext con_;
  mjvOption opt_;
};
}  // namespace

TEST(CalibrationRender, HandEyeFromRenderedMarkersMatchesGroundTruth) {
  const std::string src = VHMMT_SOURCE_DIR;
  const std::string out = (std::filesystem::temp_directory_path() / "vhmmt_calibration_render").string();
  sim::WorldConfig wc;
  wc.urdf_path = src + "/models/panda/panda_probe.urdf";
  wc.phantom_path = src + "/models/phantom/branched_vessel.yaml";
  const auto placements = sim::defaultRobotMarkers();
  sim::addMarkersTo(wc, sim::buildMarkerAssets(placements, out));
  wc.mjcf_out_path = out + "/scene_with_markers.xml";
  sim::World world(wc);
  const mjModel* m = world.model();
  mjData* d = world.data();
  const int cam = mj_name2id(m, mjOBJ_CAMERA, wc.camera.name.c_str());
  ASSERT_GE(cam, 0);

  const int W = 1280, H = 960;  // the colour stream is calibrated at full resolution
  MiniRenderer rr(m, W, H);
  const auto K = CameraIntrinsics::fromFovy(m->cam_fovy[cam] * kPi / 180.0, W, H);

  // the expert station's knowledge: the URDF and the marker models (here: exact)
  const auto kin = ctrl::Kinematics::fromUrdf(wc.urdf_path);
  std::vector<MarkerModel> models;
  for (const auto& p : placements) models.push_back({p.id, p.body, p.size_m, p.bodyTa});
  HandEyeCalibrator cal(kin, models, K);

  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int used = 0;
  for (int view = 0; view < 16; ++view) {
    ctrl::Vec7 q;
    q << 0.4 * u(rng), 0.1 + 0.25 * u(rng), 0.3 * u(rng), -2.1 + 0.3 * u(rng), 0.3 * u(rng), 2.1 + 0.3 * u(rng),
        0.785 + 1.2 * u(rng);
    const double dq[7] = {0, 0, 0, 0, 0, 0, 0};
    world.setJointState(q.data(), dq);
    const cv::Mat rgb = rr.render(m, d, cam);
    if (view == 0) cv::imwrite(out + "/view0.png", rgb);
    used += cal.addView(rgb, q);
  }
  ASSERT_GE(used, 12) << "markers detected in too few views (see " << out << "/view0.png)";

  // ground truth from the simulator: the MuJoCo camera (looks along -z, y up) as the OpenCV frame
  Isometry3d wTc = Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) wTc.linear()(r, c) = d->cam_xmat[9 * cam + 3 * r + c];
    wTc.translation()[r] = d->cam_xpos[3 * cam + r];
  }
  Isometry3d cTr = Isometry3d::Identity();
  cTr.linear() = Vector3d(1, -1, -1).asDiagonal();
  const Isometry3d sTr_true = world.wTs().inverse() * wTc * cTr;

  if (std::getenv("VHMMT_DEBUG_CALIB"))
    for (const auto& smp : cal.samples()) {
      const auto e = poseError(sTr_true * smp.rTa, smp.sTa);
      std::printf("  marker %2d: %.2f mm %.2f deg (depth %.3f m)", smp.marker_id, e.translation_mm, e.rotation_deg,
                  smp.rTa.translation().z());
      const auto c = markerCorners(smp.size_m);
      for (int i = 0; i < 4; ++i) {
        const Vector3d p = sTr_true.inverse() * (smp.sTa * c[i]);
        std::printf(" [%.1f %.1f | %.1f %.1f]", K.fx * p.x() / p.z() + K.cx, K.fy * p.y() / p.z() + K.cy,
                    smp.corners_px[i].x(), smp.corners_px[i].y());
      }
      std::printf("\n");
    }
  const auto sep = cal.solve(false);
  SeparableOptions zhuang;
  zhuang.rotation = SeparableRotation::Orientations;
  const auto sep_o = cal.solve(false, zhuang);
  const auto ref = cal.solve(true);
  const auto es = poseError(sep.sTr, sTr_true), eo = poseError(sep_o.sTr, sTr_true), er = poseError(ref.sTr, sTr_true);
  std::printf("rendered hand-eye, %d marker views in %d images at %dx%d:\n"
              "  separable (corner positions) %.2f mm %.3f deg\n"
              "  separable (orientations, Zhuang-style) %.2f mm %.3f deg\n"
              "  + reprojection refinement %.2f mm %.3f deg, %.2f px RMS\n",
              used, cal.views(), W, H, es.translation_mm, es.rotation_deg, eo.translation_mm, eo.rotation_deg,
              er.translation_mm, er.rotation_deg, ref.reprojection_rms_px);
  // per-marker PnP depth is poor for 40 mm markers at 0.6-0.9 m: the separable solution is
  // good to several mm; using all corners of all views at once brings it below 1 mm
  EXPECT_LT(es.translation_mm, 15.0);
  EXPECT_LT(es.rotation_deg, 1.0);
  EXPECT_LT(er.translation_mm, 2.0);
  EXPECT_LT(er.rotation_deg, 0.2);
  EXPECT_LT(ref.reprojection_rms_px, 1.0);

  // probe: the model's fTu (URDF) against the simulator's probe frame, and the pivot check
  const Isometry3d fTu_true = world.flangePose().inverse() * world.probePose();
  const auto e_model = poseError(kin.fTu(), fTu_true);
  const auto poses = simulatePivotPoses(fTu_true.translation(), kin.forward(ctrl::Vec7::Zero()), 30, 0.5, 1e-4,
                                        0.02 * kPi / 180.0, 5);
  const auto piv = pivotCalibration(poses);
  std::printf("probe: model fTu vs simulator %.3f mm %.3f deg; pivot tip vs model %.3f mm (rms %.3f mm)\n",
              e_model.translation_mm, e_model.rotation_deg, 1e3 * (piv.tip_f - kin.fTu().translation()).norm(),
              1e3 * piv.rms_residual_m);
  EXPECT_LT(e_model.translation_mm, 0.01);
  EXPECT_LT(1e3 * (piv.tip_f - kin.fTu().translation()).norm(), 1.0);  // the paper: within 1 mm
}
