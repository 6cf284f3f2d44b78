// Integration with the real ultrasound simulator (sim/ultrasound.hpp): a transverse sweep over
// the branched-vessel phantom is compounded, and the preview re-sliced at an unseen oblique
// pose is compared with the frame the simulator renders at that pose.
// Set VHMMT_WRITE_DOC_IMAGES=1 to also write docs/images/console_{vhmmt,mmt}.png.
#include "expert/console.hpp"
#include "expert/image_metrics.hpp"
#include "expert/reslice.hpp"
#include "expert/scan_task.hpp"
#include "expert/sweep_volume.hpp"
#include "sim/phantom.hpp"
#include "sim/ultrasound.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>

using namespace vhmmt::expert;

namespace {

constexpr double kDeg = 3.141592653589793 / 180.0;

/// Transverse probe on the phantom surface at p-frame (x, y): lateral axis along p.y, beam down.
Eigen::Isometry3d probeOnSurface(const vhmmt::sim::PhantomSpec& ph, double x, double y, double yaw,
                                 double tilt) {
  Eigen::Matrix3d R0;
  R0.col(0) = Eigen::Vector3d::UnitY();   // lateral along the block's short axis
  R0.col(2) = -Eigen::Vector3d::UnitZ();  // beam into the gel
  R0.col(1) = R0.col(2).cross(R0.col(0));
  Eigen::Isometry3d pTu = Eigen::Isometry3d::Identity();
  pTu.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * R0 *
                 Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()).toRotationMatrix();
  pTu.translation() = Eigen::Vector3d(x, y, 0.0);
  return ph.wTp * pTu;
}

PosedImage toPosed(const vhmmt::sim::UltrasoundFrame& f) {
  // the glue the lead needs: world w = base s here (robot base at the world origin)
  PosedImage p;
  p.image = f.image.clone();
  p.sTu = f.wTu;
  p.spacing_lateral_m = f.pixel_spacing_lateral_m;
  p.spacing_axial_m = f.pixel_spacing_axial_m;
  p.utime = f.time_us;
  return p;
}

vhmmt::sim::UltrasoundFrame render(vhmmt::sim::UltrasoundSimulator& us, const vhmmt::sim::PhantomSpec& ph,
                                   const Eigen::Isometry3d& wTu, uint64_t seed) {
  vhmmt::sim::UltrasoundInput in;
  in.wTp = ph.wTp;
  in.wTu = wTu;
  in.contact.in_contact = true;
  in.contact.normal_force_n = 0.5;
  in.contact.lateral_coupling = {1.0};
  in.noise_seed = seed;
  return us.simulate(in);
}

}  // namespace

TEST(SweepWithSimulator, ObliquePreviewMatchesSimulatedFrame) {
  const auto ph = vhmmt::sim::PhantomSpec::load(std::string(VHMMT_SOURCE_DIR) + "/models/phantom/branched_vessel.yaml");
  vhmmt::sim::UltrasoundSimulator us(ph);
  // transverse sweep along the large vessel (p.x), lateral centre on the vessel (p.y = 10 mm)
  std::vector<PosedImage> sweep;
  const auto t0 = std::chrono::steady_clock::now();
  int k = 0;
  // sweep frame spacing, voxel size (lateral, and along s z = the beam) and compounding slice
  // sigma (m); the environment overrides them (VHMMT_SWEEP_FRAME_M, VHMMT_SWEEP_VOXEL_M,
  // VHMMT_SWEEP_VOXEL_Z_M, VHMMT_SWEEP_SLICE_SIGMA_M) for the preview fidelity table in
  // docs/ultrasound.md. 0.25 x 0.25 x 0.1 mm voxels with a 0.25 mm slice: raw NCC 0.754 (cubic
  // 0.2 mm voxels: 0.730; 0.3 mm voxels, 0.5 mm slice, the compounding defaults: 0.68)
  auto env = [](const char* name, double dflt) {
    const char* e = std::getenv(name);
    return e ? std::atof(e) : dflt;
  };
  const double fs = env("VHMMT_SWEEP_FRAME_M", 0.0005);
  for (double x = -0.035; x <= 0.035 + 1e-9; x += fs, ++k)
    sweep.push_back(toPosed(render(us, ph, probeOnSurface(ph, x, 0.010, 0.0, 3 * kDeg * std::sin(0.3 * k)), k)));
  const double sim_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto t1 = std::chrono::steady_clock::now();
  SweepVolumeConfig vcfg;
  vcfg.slice_sigma_m = env("VHMMT_SWEEP_SLICE_SIGMA_M", 0.00025);
  const double voxel_m = env("VHMMT_SWEEP_VOXEL_M", 0.00025);
  const double voxel_z_m = env("VHMMT_SWEEP_VOXEL_Z_M", 0.0001);
  if (env("VHMMT_SWEEP_NEAREST", 0.0) > 0) vcfg.splatting = Splatting::kNearest;
  SweepVolume vol = SweepVolume::fromSweep(sweep, voxel_m, 0.002, vcfg, voxel_z_m);
  const double comp_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  std::printf("sweep: %zu frames simulated in %.2f s, compounded in %.3f s (%.0f frames/s incl. hole filling), grid %dx%dx%d\n",
              sweep.size(), sim_s, comp_s, sweep.size() / comp_s, vol.grid().nx, vol.grid().ny, vol.grid().nz);
  std::printf("  of which integrate %.3f s, refresh (mean + hole filling + quads) %.3f s\n",
              vol.stats().integrate_s, vol.stats().refresh_s);

  // unseen oblique pose between frames
  const Eigen::Isometry3d wTu = probeOnSurface(ph, 0.00325, 0.012, 20 * kDeg, 6 * kDeg);
  const auto truth = render(us, ph, wTu, 9999);
  ImageGeometry g = ImageGeometry::centred(truth.image.cols, truth.image.rows, truth.pixel_spacing_lateral_m,
                                           truth.pixel_spacing_axial_m);
  const ResliceResult res = reslice(vol, wTu, g);
  const double ncc_raw = normalizedCrossCorrelation(res.image, truth.image, res.mask);
  // raw (unblurred) preview against the live image: the speckle decorrelates over the slice
  // thickness (~0.8 mm FWHM), so frames 0.5 mm apart keep much of it; voxels 0.1 mm along the
  // beam keep most of the 0.19 mm axial grain that trilinear splatting and sampling of 0.2-0.3 mm
  // voxels blur (0.754 measured; what is left is the oblique cut and the interpolation between
  // frames, docs/ultrasound.md; the anatomy-scale comparison below is the other half of the check)
  cv::Mat a, b;
  cv::GaussianBlur(res.image, a, cv::Size(), 4.0);
  cv::GaussianBlur(truth.image, b, cv::Size(), 4.0);
  cv::Mat inner;
  cv::erode(res.mask, inner, cv::Mat(), cv::Point(-1, -1), 8);
  const double ncc_smooth = normalizedCrossCorrelation(a, b, inner);
  std::printf("simulator oblique preview (frames %.3f mm apart, voxels %.3f x %.3f x %.3f mm, slice sigma %.3f mm, "
              "%.0f MB): coverage %.3f NCC raw %.4f, NCC smoothed (sigma 4 px) %.3f\n",
              1e3 * fs, 1e3 * voxel_m, 1e3 * voxel_m, 1e3 * vol.grid().spacing().z(), 1e3 * vcfg.slice_sigma_m,
              13e-6 * double(vol.grid().voxelCount()), res.coverage, ncc_raw, ncc_smooth);
  EXPECT_GT(res.coverage, 0.9);
  EXPECT_GT(ncc_raw, 0.74);
  EXPECT_GE(ncc_smooth, 0.8);

  // the paper's metric on both images: the preview must show the vessel where the real frame
  // does, with the same shape (a 20-degree oblique cut through a round vessel: e ~ 0.34)
  const VesselEllipse et = segmentVessel(truth.image, g.spacing_lateral_m, g.spacing_axial_m);
  const VesselEllipse ep = segmentVessel(res.image, g.spacing_lateral_m, g.spacing_axial_m);
  std::printf("vessel truth: offset %.2f mm e %.3f b %.2f mm | preview: offset %.2f mm e %.3f b %.2f mm\n",
              1e3 * et.lateral_offset_m, et.eccentricity, 1e3 * et.semi_major_m,
              1e3 * ep.lateral_offset_m, ep.eccentricity, 1e3 * ep.semi_major_m);
  ASSERT_TRUE(et.found);
  ASSERT_TRUE(ep.found);
  EXPECT_NEAR(ep.lateral_offset_m, et.lateral_offset_m, 0.0005);
  EXPECT_NEAR(ep.centroid_px.y * g.spacing_axial_m, et.centroid_px.y * g.spacing_axial_m, 0.0005);
  EXPECT_NEAR(ep.eccentricity, et.eccentricity, 0.1);
  // major semi-axis ~ r / cos(20 deg) (lateral stretch of the oblique cut); the simulator also
  // flattens the vein a little under the 0.5 N contact force, so e exceeds sin(20 deg)
  EXPECT_NEAR(et.semi_major_m, 0.004 / std::cos(20 * kDeg), 0.0004);
  EXPECT_GT(et.eccentricity, 0.25);

  if (std::getenv("VHMMT_WRITE_DOC_IMAGES")) {
    const std::string dir = std::string(VHMMT_SOURCE_DIR) + "/docs/images/";
    ExpertConsole console;
    ConsoleInput in;
    in.time_s = 42.0;
    in.delay_e2f_s = in.delay_f2e_s = 0.5;
    in.force_n = 0.5;
    in.state = "TELEOP";
    in.preview = &res.image;
    in.preview_mask = &res.mask;
    in.preview_coverage = res.coverage;
    const auto delayed = render(us, ph, probeOnSurface(ph, -0.004, 0.010, 5 * kDeg, 0.0), 77);
    in.live_us = &delayed.image;
    in.live_us_age_s = 0.5;
    in.us_spacing_lateral_m = g.spacing_lateral_m;
    std::vector<Eigen::Vector3d> cloud;
    for (double x = -0.075; x <= 0.075; x += 0.002)
      for (double y = -0.05; y <= 0.05; y += 0.002) cloud.push_back(ph.wTp * Eigen::Vector3d(x, y, 0.0));
    in.points_s = &cloud;
    in.robot_commanded_s = {{0, 0, 0}, {0, 0, 0.333}, {0.1, 0, 0.62}, {0.3, 0.0, 0.55}, {0.45, 0.01, 0.35},
                            wTu.translation() + Eigen::Vector3d(0, 0, 0.12)};
    in.has_probe = true;
    in.probe_sTu = wTu;
    in.probe_geometry = g;
    in.sweep_box = &vol.grid();
    ConsoleConfig cc;
    cc.camera.target_s = ph.wTp.translation();
    cc.camera.eye_s = ph.wTp.translation() + Eigen::Vector3d(0.55, -0.55, 0.45);
    ExpertConsole c2(cc);
    writeImageAtomic(dir + "console_vhmmt.png", c2.compose(in));
    in.mode = ConsoleMode::kMMT;
    writeImageAtomic(dir + "console_mmt.png", c2.compose(in));
    cv::Mat side;
    cv::hconcat(std::vector<cv::Mat>{truth.image, res.image, res.mask}, side);
    writeImageAtomic(dir + "console_reslice_vs_truth.png", side);
    vol.saveNrrd("/tmp/vhmmt_sim_sweep.nrrd");
  }
}
