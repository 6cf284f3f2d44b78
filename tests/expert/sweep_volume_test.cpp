// Sweep compounding: grid from poses, orientation (a marker voxel lands where the pose says,
// also through the NRRD header), NRRD round trip, hole filling, latest-wins live updates.
#include "expert/reslice.hpp"
#include "expert/sweep_volume.hpp"
#include "tests/expert/sweep_synthetic.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

using namespace vhmmt::expert;
using vhmmt::expert::testing::analyticField;
using vhmmt::expert::testing::downwardProbe;
using vhmmt::expert::testing::linearSweep;
using vhmmt::expert::testing::renderSlice;

namespace {
constexpr double kDeg = 3.141592653589793 / 180.0;

std::string tmpPath(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / "vhmmt_sweep_test";
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

/// Small frames (64 x 96 at 0.3 mm) with a uniform background and a bright 3x3 marker.
std::vector<PosedImage> markerSweep(const Eigen::Isometry3d& sTu0, int mc, int mr, int nframes,
                                    double step) {
  std::vector<PosedImage> frames;
  for (int k = 0; k < nframes; ++k) {
    PosedImage f;
    f.image = cv::Mat1b(96, 64, uchar(40));
    f.spacing_lateral_m = f.spacing_axial_m = 0.0003;
    Eigen::Isometry3d T = sTu0;
    T.translation() += sTu0.linear().col(1) * (k - nframes / 2) * step;
    f.sTu = T;
    if (k == nframes / 2) f.image(cv::Rect(mc - 1, mr - 1, 3, 3)).setTo(250);
    frames.push_back(f);
  }
  return frames;
}

/// The brightest voxel's value and index (the first one in memory order on ties).
int brightestVoxel(const SweepVolume& vol, int* bi, int* bj, int* bk) {
  const VolumeGrid& g = vol.grid();
  int best = -1;
  for (int k = 0; k < g.nz; ++k)
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i)
        if (vol.at(i, j, k) > best) best = vol.at(i, j, k), *bi = i, *bj = j, *bk = k;
  return best;
}

}  // namespace

TEST(SweepVolume, GridContainsAllPixelsOfTheSweep) {
  const ImageGeometry g = ImageGeometry::centred(32, 48, 0.001, 0.001);
  const auto frames = linearSweep(analyticField, -0.01, 0.01, 0.002, g, 10 * kDeg);
  const VolumeGrid grid = VolumeGrid::fromSweep(frames, 0.0005, 0.001);
  for (const auto& f : frames)
    for (int c : {0, g.width - 1})
      for (int r : {0, g.height - 1}) {
        const Eigen::Vector3d q = grid.sToIndex(f.sTu * g.pixelToProbe(c, r));
        EXPECT_GE(q.x(), 1.9);  // margin 1 mm = 2 voxels
        EXPECT_GE(q.y(), 1.9);
        EXPECT_GE(q.z(), 1.9);
        EXPECT_LE(q.x(), grid.nx - 1 - 1.9);
        EXPECT_LE(q.y(), grid.ny - 1 - 1.9);
        EXPECT_LE(q.z(), grid.nz - 1 - 1.9);
      }
  // x extent = 31 mm aperture + 2 mm margin at 0.5 mm
  EXPECT_NEAR(grid.nx, 33 / 0.5 + 1, 1.5);
  EXPECT_THROW(VolumeGrid::fromSweep({}, 0.0003, 0.001), std::invalid_argument);
  EXPECT_THROW(VolumeGrid::fromSweep(frames, 0.0, 0.001), std::invalid_argument);
  EXPECT_THROW(VolumeGrid::fromSweep(frames, 0.00001, 0.001), std::invalid_argument);  // too many voxels
}

TEST(SweepVolume, MarkerVoxelAppearsWhereThePoseSays) {
  // an oblique probe pose and a rotated volume grid: the marker must land at sTu * pixel
  const Eigen::Isometry3d sTu = downwardProbe({0.41, -0.12, 0.23}, 33 * kDeg, -21 * kDeg);
  const int mc = 20, mr = 70;
  const auto frames = markerSweep(sTu, mc, mr, 9, 0.0003);
  const Eigen::Matrix3d sRv = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  for (Splatting sp : {Splatting::kNearest, Splatting::kTrilinear}) {
    SweepVolumeConfig cfg;
    cfg.splatting = sp;
    cfg.slice_sigma_m = 0.0;  // a thin plane: the marker stays one voxel
    SweepVolume vol(VolumeGrid::fromSweep(frames, 0.0003, 0.002, sRv), cfg);
    for (const auto& f : frames) vol.integrate(f);
    vol.refresh();
    const VolumeGrid& g = vol.grid();
    int bi = 0, bj = 0, bk = 0;
    const int best = brightestVoxel(vol, &bi, &bj, &bk);
    const Eigen::Vector3d expected = sTu * frames[0].geometry().pixelToProbe(mc, mr);
    const Eigen::Vector3d found = g.indexToS(Eigen::Vector3d(bi, bj, bk));
    EXPECT_GT(best, 150);
    EXPECT_LT((found - expected).norm(), 0.0006) << "splatting " << int(sp);

    // the same through the NRRD header, as 3D Slicer would compute it (mm)
    const std::string path = tmpPath("marker.nrrd");
    vol.saveNrrd(path);
    const NrrdVolume n = readNrrd(path);
    EXPECT_EQ(n.at(bi, bj, bk), best);
    const Eigen::Vector3d found_mm = n.indexToSpaceMm(Eigen::Vector3d(bi, bj, bk));
    EXPECT_LT((found_mm - expected * 1000.0).norm(), 0.6);
  }
}

TEST(SweepVolume, AxiallyFinerVoxelsKeepTheGeometry) {
  // voxels 0.3 x 0.3 x 0.1 mm in a rotated grid: the marker still lands at sTu * pixel, in the
  // volume and through the NRRD header, whose space directions carry the per-axis spacing
  const Eigen::Isometry3d sTu = downwardProbe({0.41, -0.12, 0.23}, 33 * kDeg, -21 * kDeg);
  const int mc = 20, mr = 70;
  const auto frames = markerSweep(sTu, mc, mr, 9, 0.0003);
  const Eigen::Matrix3d sRv = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  SweepVolumeConfig cfg;
  cfg.slice_sigma_m = 0.0;
  const VolumeGrid cubic = VolumeGrid::fromSweep(frames, 0.0003, 0.002, sRv);
  SweepVolume vol(VolumeGrid::fromSweep(frames, 0.0003, 0.002, sRv, size_t(1) << 27, 0.0001), cfg);
  const VolumeGrid& g = vol.grid();
  EXPECT_EQ(g.nx, cubic.nx);
  EXPECT_EQ(g.ny, cubic.ny);
  EXPECT_NEAR(g.nz - 1, 3 * (cubic.nz - 1), 3);
  const Eigen::Vector3d p(0.40, -0.11, 0.21);
  EXPECT_LT((g.indexToS(g.sToIndex(p)) - p).norm(), 1e-12);
  for (const auto& f : frames) vol.integrate(f);
  vol.refresh();
  int bi = 0, bj = 0, bk = 0;
  const int best = brightestVoxel(vol, &bi, &bj, &bk);
  const Eigen::Vector3d expected = sTu * frames[0].geometry().pixelToProbe(mc, mr);
  EXPECT_GT(best, 150);
  EXPECT_LT((g.indexToS(Eigen::Vector3d(bi, bj, bk)) - expected).norm(), 0.0006);
  const std::string path = tmpPath("marker_aniso.nrrd");
  vol.saveNrrd(path);
  const NrrdVolume n = readNrrd(path);
  EXPECT_TRUE(n.space_directions_mm.isApprox(sRv * Eigen::Vector3d(0.3, 0.3, 0.1).asDiagonal().toDenseMatrix(), 1e-9));
  EXPECT_LT((n.indexToSpaceMm(Eigen::Vector3d(bi, bj, bk)) - expected * 1000.0).norm(), 0.6);
  // the re-sliced marker frame shows the marker where it was drawn
  const ResliceResult r = reslice(vol, frames[4].sTu, frames[4].geometry());
  EXPECT_GT(r.image(mr, mc), 150);
  EXPECT_NEAR(r.image(mr, mc + 8), 40, 3);
  EXPECT_THROW(VolumeGrid::fromSweep(frames, 0.0003, 0.002, sRv, size_t(1) << 27, -0.0001), std::invalid_argument);
}

TEST(SweepVolume, NrrdRoundTrip) {
  const ImageGeometry g = ImageGeometry::centred(40, 60, 0.0005, 0.0005);
  const auto frames = linearSweep(analyticField, -0.004, 0.004, 0.0005, g);
  const SweepVolume vol = SweepVolume::fromSweep(frames, 0.0004, 0.001);
  const std::string path = tmpPath("roundtrip.nrrd");
  vol.saveNrrd(path);
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  const NrrdVolume n = readNrrd(path);
  const VolumeGrid& grid = vol.grid();
  EXPECT_EQ(n.sizes[0], grid.nx);
  EXPECT_EQ(n.sizes[1], grid.ny);
  EXPECT_EQ(n.sizes[2], grid.nz);
  EXPECT_EQ(n.type, "uint8");
  EXPECT_EQ(n.encoding, "raw");
  EXPECT_EQ(n.space, "right-anterior-superior");
  EXPECT_TRUE(n.space_directions_mm.isApprox(Eigen::Matrix3d::Identity() * 0.4, 1e-9));
  {  // the unit is a header field, not only a comment (3D Slicer reads 'space units')
    std::ifstream in(path, std::ios::binary);
    std::string line, header;
    while (std::getline(in, line) && !line.empty()) header += line + "\n";
    EXPECT_NE(header.find("space units: \"mm\" \"mm\" \"mm\"\n"), std::string::npos);
    EXPECT_NE(header.find("space directions: "), std::string::npos);
  }
  EXPECT_TRUE(n.space_origin_mm.isApprox(grid.sTv.translation() * 1000.0, 1e-9));
  EXPECT_EQ(n.data.size(), grid.voxelCount());
  for (int t = 0; t < 50; ++t) {
    const int i = (t * 7) % grid.nx, j = (t * 13) % grid.ny, k = (t * 29) % grid.nz;
    EXPECT_EQ(n.at(i, j, k), vol.at(i, j, k));
  }
  // a measured voxel holds the field value at its centre (within interpolation error)
  const Eigen::Vector3d c = grid.sToIndex(Eigen::Vector3d(0.001, 0.0005, -0.01));
  const int i = int(std::lround(c.x())), j = int(std::lround(c.y())), k = int(std::lround(c.z()));
  const double truth = analyticField(grid.indexToS(Eigen::Vector3d(i, j, k)));
  EXPECT_NEAR(n.at(i, j, k), truth, 12.0);
  // file size = header + nx*ny*nz
  EXPECT_GT(std::filesystem::file_size(path), grid.voxelCount());
  EXPECT_THROW(readNrrd(tmpPath("does_not_exist.nrrd")), std::runtime_error);
  { std::ofstream bad(tmpPath("bad.nrrd")); bad << "P5\n"; }
  EXPECT_THROW(readNrrd(tmpPath("bad.nrrd")), std::runtime_error);
  // a corrupt header: an error naming the file and the field, never a bare exception or a huge
  // allocation
  const std::string head = "NRRD0004\ntype: uint8\nencoding: raw\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n";
  for (const auto& [field, want] : std::vector<std::pair<std::string, std::string>>{
           {"dimension: three\nsizes: 2 2 2\n", "'dimension'"},
           {"dimension: 3\nsizes: 2 -2 2\n", "'sizes'"},
           {"dimension: 3\nsizes: 100000 100000 100000\n", "data bytes"}}) {
    { std::ofstream h(tmpPath("corrupt.nrrd"), std::ios::binary); h << head << field << "\n" << std::string(8, 'x'); }
    try {
      readNrrd(tmpPath("corrupt.nrrd"));
      ADD_FAILURE() << field;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(want), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("corrupt.nrrd"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(vol.saveNrrd("/nonexistent_dir_vhmmt/x.nrrd"), std::runtime_error);
}

TEST(SweepVolume, HoleFillingClosesGapsBetweenSparseFrames) {
  // frames 1 mm apart, voxels 0.3 mm, nearest-neighbour splatting leaves 2-voxel gaps
  const ImageGeometry g = ImageGeometry::centred(64, 96, 0.0004, 0.0004);
  const auto frames = linearSweep(analyticField, -0.006, 0.006, 0.001, g);
  auto coverageBetweenFrames = [&](int radius) {
    SweepVolumeConfig cfg;
    cfg.splatting = Splatting::kNearest;
    cfg.fill_radius_vox = radius;
    cfg.slice_sigma_m = 0.0;  // thin frames: the gaps hole filling has to close
    const SweepVolume vol = SweepVolume::fromSweep(frames, 0.0003, 0.001, cfg);
    // a plane half-way between two frames
    return reslice(vol, downwardProbe({0, 0.0005, 0}), g).coverage;
  };
  const double without = coverageBetweenFrames(0);
  const double with = coverageBetweenFrames(2);
  std::printf("coverage between frames: fill radius 0 -> %.3f, radius 2 -> %.3f\n", without, with);
  EXPECT_LT(without, 0.5);
  EXPECT_GT(with, 0.95);

  // a live frame (refreshed without hole filling) must not erase the filled voxels around it
  SweepVolumeConfig cfg;
  cfg.splatting = Splatting::kNearest;
  cfg.fill_radius_vox = 2;
  SweepVolume vol = SweepVolume::fromSweep(frames, 0.0003, 0.001, cfg);
  const Eigen::Isometry3d between = downwardProbe({0, 0.0005, 0});
  const ResliceResult before = reslice(vol, between, g);
  const ResliceResult at_before = reslice(vol, frames[6].sTu, g);
  PosedImage live = frames[6];  // y = 0
  live.image = frames[6].image.clone();
  live.image.setTo(90);
  vol.integrateLive(live);
  const ResliceResult after = reslice(vol, between, g);
  EXPECT_GT(after.coverage, 0.95);
  EXPECT_NEAR(after.coverage, before.coverage, 1e-9);
  // the live plane itself moved towards the new content (mean compounding with the old frame;
  // the trilinear reslice also reads the neighbouring hole-filled voxel planes)
  const ResliceResult at = reslice(vol, frames[6].sTu, g);
  const double m_before = cv::mean(at_before.image, at_before.mask)[0];
  const double m_after = cv::mean(at.image, at.mask)[0];
  EXPECT_LT(m_after, m_before - 5.0);
  EXPECT_GT(m_after, 90.0);
}

TEST(SweepVolume, LiveFramesUpdateTheVolume) {
  const ImageGeometry g = ImageGeometry::centred(64, 96, 0.0004, 0.0004);
  const auto frames = linearSweep(analyticField, -0.006, 0.006, 0.0003, g);
  const Eigen::Isometry3d live_pose = downwardProbe({0, 0.0012, 0});
  PosedImage live;
  live.image = cv::Mat1b(g.height, g.width, uchar(200));
  live.spacing_lateral_m = g.spacing_lateral_m;
  live.spacing_axial_m = g.spacing_axial_m;
  live.sTu = live_pose;
  for (double lw : {0.0, 1.0}) {
    SweepVolumeConfig cfg;
    cfg.latest_weight = lw;
    SweepVolume vol = SweepVolume::fromSweep(frames, 0.0003, 0.001, cfg);
    const ResliceResult far_before = reslice(vol, downwardProbe({0, -0.004, 0}), g);
    vol.integrateLive(live);
    const ResliceResult at = reslice(vol, live_pose, g);
    const ResliceResult far_after = reslice(vol, downwardProbe({0, -0.004, 0}), g);
    const double mean_at = cv::mean(at.image, at.mask)[0];
    if (lw == 1.0) {
      EXPECT_NEAR(mean_at, 200.0, 2.0);  // latest wins
    } else {
      EXPECT_GT(mean_at, 140.0);  // mixed with the sweep's content (mean ~128), thin live plane
      EXPECT_LT(mean_at, 190.0);
    }
    // far away from the live plane nothing changed
    EXPECT_EQ(cv::norm(far_before.image, far_after.image, cv::NORM_INF), 0.0);
    EXPECT_EQ(vol.stats().frames, frames.size() + 1);
  }
}

/// Oblique live frames (yawed and tilted) of the analytic field, pixels finer than the voxels.
std::vector<PosedImage> obliqueLiveFrames(const ImageGeometry& g) {
  std::vector<PosedImage> out;
  for (int i = 0; i < 5; ++i) {
    PosedImage f;
    f.sTu = downwardProbe({0.0004 * i, 0.001 * (i - 2), 0.0}, (15 + 20 * i) * kDeg, (i - 2) * 8 * kDeg);
    f.spacing_lateral_m = g.spacing_lateral_m;
    f.spacing_axial_m = g.spacing_axial_m;
    f.image = renderSlice(analyticField, f.sTu, g);
    out.push_back(f);
  }
  return out;
}

TEST(SweepVolume, LiveRefreshOfTheTouchedVoxelsEqualsARebuildOfTheWholeVolume) {
  // integrateLive refreshes only the voxels a frame touched (not its bounding box): every
  // measured voxel's display value and every reslicing quad must still be what a rebuild of the
  // whole volume from its sums and weights gives
  const ImageGeometry sweep_g = ImageGeometry::centred(64, 96, 0.0004, 0.0004);
  const ImageGeometry live_g = ImageGeometry::centred(128, 192, 0.0002, 0.0002);
  const auto frames = linearSweep(analyticField, -0.006, 0.006, 0.0009, sweep_g);
  for (int bin : {1, 2}) {
    SweepVolumeConfig cfg;
    cfg.live_pixel_bin = bin;
    SweepVolume vol = SweepVolume::fromSweep(frames, 0.0003, 0.001, cfg);
    const std::vector<uint8_t> before = vol.display();
    for (const PosedImage& f : obliqueLiveFrames(live_g)) vol.integrateLive(f);
    const SweepVolume rebuilt = SweepVolume::fromState(vol.state());
    const size_t nq = vol.quadLayerStride() * size_t(vol.grid().nz);
    size_t mismatched = 0;
    for (size_t q = 0; q < nq; ++q) mismatched += vol.quads()[q] != rebuilt.quads()[q];
    EXPECT_EQ(mismatched, 0u) << "bin " << bin;
    size_t changed = 0, wrong = 0;
    for (size_t v = 0; v < before.size(); ++v) {
      changed += vol.display()[v] != before[v];
      const VoxelAccum& a = vol.accumulators()[v];
      if (a.weight > 0) {
        const double mean = std::clamp(std::round(double(a.sum / a.weight)), 1.0, 255.0);
        wrong += vol.display()[v] != uint8_t(mean);
      }
    }
    EXPECT_EQ(wrong, 0u) << "bin " << bin;
    EXPECT_GT(changed, 1000u) << "bin " << bin;  // the live frames did reach the volume
  }
}

TEST(SweepVolume, BinnedLiveFramesLandWhereTheirPixelsAre) {
  // a bright 4 x 4 pixel marker in a live frame: binned 2 x 2 or not, the brightest voxel is the
  // same one (the binned image keeps the centred geometry: same u frame, double spacing)
  const ImageGeometry g = ImageGeometry::centred(128, 192, 0.00015, 0.00015);
  const auto frames = linearSweep([](const Eigen::Vector3d&) { return 30.0; }, -0.004, 0.004, 0.0009,
                                  ImageGeometry::centred(64, 96, 0.0003, 0.0003));
  PosedImage live;
  live.sTu = downwardProbe({0.0003, 0.0, 0.0}, 30 * kDeg, 10 * kDeg);
  live.spacing_lateral_m = live.spacing_axial_m = 0.00015;
  live.image = cv::Mat1b(g.height, g.width, uchar(30));
  live.image(cv::Rect(62, 100, 4, 4)).setTo(250);
  int ijk[2][3];
  for (int bin : {1, 2}) {
    SweepVolumeConfig cfg;
    cfg.live_pixel_bin = bin;
    cfg.latest_weight = 1.0;
    SweepVolume vol = SweepVolume::fromSweep(frames, 0.0003, 0.001, cfg);
    const size_t px0 = vol.stats().pixels_in + vol.stats().pixels_out;
    vol.integrateLive(live);
    EXPECT_EQ(vol.stats().pixels_in + vol.stats().pixels_out - px0, size_t(g.width * g.height / (bin * bin)));
    int* b = ijk[bin - 1];
    EXPECT_GT(brightestVoxel(vol, &b[0], &b[1], &b[2]), 100) << "bin " << bin;
  }
  for (int a = 0; a < 3; ++a) EXPECT_LE(std::abs(ijk[0][a] - ijk[1][a]), 1) << "axis " << a;
  // pixels that binning would make coarser than the voxels are not binned
  SweepVolumeConfig cfg;
  cfg.live_pixel_bin = 2;
  SweepVolume coarse = SweepVolume::fromSweep(frames, 0.0002, 0.001, cfg);
  coarse.integrateLive(live);
  EXPECT_EQ(coarse.stats().pixels_in + coarse.stats().pixels_out,
            frames.size() * 64 * 96 + size_t(g.width * g.height));
  SweepVolumeConfig bad;
  bad.live_pixel_bin = 0;
  EXPECT_THROW(SweepVolume(VolumeGrid::fromSweep(frames, 0.0003, 0.001), bad), std::invalid_argument);
}

TEST(SweepVolume, FramesOutsideTheGridAreDroppedAndCounted) {
  const ImageGeometry g = ImageGeometry::centred(16, 16, 0.0005, 0.0005);
  const auto frames = linearSweep(analyticField, 0.0, 0.002, 0.001, g);
  SweepVolume vol(VolumeGrid::fromSweep(frames, 0.0005, 0.001));
  PosedImage far = frames[0];
  far.sTu.translation() += Eigen::Vector3d(1.0, 0, 0);
  vol.integrate(far);
  vol.refresh();
  EXPECT_EQ(vol.stats().pixels_out, 256u);
  EXPECT_EQ(vol.stats().pixels_in, 0u);
  EXPECT_EQ(vol.nonEmptyVoxels(), 0u);
  PosedImage empty;
  EXPECT_THROW(vol.integrate(empty), std::invalid_argument);
  SweepVolumeConfig bad;
  bad.latest_weight = 2.0;
  EXPECT_THROW(SweepVolume(vol.grid(), bad), std::invalid_argument);
}

namespace {
/// Speckle-like, tissue-fixed field: 48 plane waves with wavelengths 0.5-2 mm in random
/// directions (fixed seed), so the tissue has structure finer than the frame spacing.
struct FineField {
  std::vector<Eigen::Vector3d> k;
  std::vector<double> ph;
  FineField() {
    uint32_t s = 12345u;
    auto u = [&] { return (s = s * 1664525u + 1013904223u) / 4294967296.0; };
    for (int i = 0; i < 48; ++i) {
      Eigen::Vector3d d(u() - 0.5, u() - 0.5, u() - 0.5);
      k.push_back(d.normalized() * (6.283185307179586 / (0.0005 + 0.0015 * u())));
      ph.push_back(6.283185307179586 * u());
    }
  }
  double operator()(const Eigen::Vector3d& p) const {
    double v = 0.0;
    for (size_t i = 0; i < k.size(); ++i) v += std::cos(k[i].dot(p) + ph[i]);
    return std::clamp(128.0 + 12.0 * v, 1.0, 255.0);
  }
};

/// What a probe with a slice sees: the field averaged over the elevational beam (Gaussian,
/// sigma 0.34 mm, the simulator's two-way beam at its elevation focus; u y = -s.y here).
struct SliceField {
  FineField f;
  double operator()(const Eigen::Vector3d& p) const {
    double v = 0.0, w = 0.0;
    for (int m = -4; m <= 4; ++m) {
      const double y = 0.00025 * m, g = std::exp(-0.5 * y * y / (0.00034 * 0.00034));
      v += g * f(p + Eigen::Vector3d(0, y, 0));
      w += g;
    }
    return v / w;
  }
};

/// Stripes: relative amplitude of the Fourier component at the frame spacing of the speckle
/// variance (per column) along a slice that crosses the frames: a periodic modulation
/// var(y) = v0 (1 + a cos(2 pi y / d)) gives a. The slice is 16 mm long (18 frame periods).
double stripeAmplitude(const SweepVolume& vol, double frame_step_m) {
  const ImageGeometry g = ImageGeometry::centred(160, 100, 0.0001, 0.0001);
  const ResliceResult r = reslice(vol, downwardProbe({0.0, 0.0, -0.001}, 90 * 3.14159265358979 / 180, 0.0), g);
  std::vector<double> prof(g.width);
  double mean = 0.0;
  for (int c = 0; c < g.width; ++c) {
    cv::Scalar m, sd;
    cv::meanStdDev(r.image.col(c), m, sd);
    mean += (prof[c] = sd[0] * sd[0]) / g.width;
  }
  double re = 0.0, im = 0.0;
  for (int c = 0; c < g.width; ++c) {
    const double ph = 2 * 3.14159265358979 * c * g.spacing_lateral_m / frame_step_m;
    re += (prof[c] - mean) * std::cos(ph);
    im += (prof[c] - mean) * std::sin(ph);
  }
  return 2.0 * std::hypot(re, im) / g.width / mean;
}
}  // namespace

TEST(SweepVolume, SliceThicknessRemovesStripesAtTheFrameSpacing) {
  // frames 0.87 mm apart into 0.3 mm voxels (what the teleop sweep does)
  const double step = 0.00087;
  const ImageGeometry g = ImageGeometry::centred(96, 64, 0.0002, 0.0002);
  const auto frames = linearSweep(SliceField(), -0.010, 0.010, step, g);
  SweepVolumeConfig thin;
  thin.slice_sigma_m = 0.0;
  const double with = stripeAmplitude(SweepVolume::fromSweep(frames, 0.0003, 0.002), step);
  const double without = stripeAmplitude(SweepVolume::fromSweep(frames, 0.0003, 0.002, thin), step);
  std::printf("speckle-variance modulation at the frame spacing: thin planes %.3f, slice thickness %.3f\n",
              without, with);
  EXPECT_GT(without, 0.2);  // the stripes the test must see when they are there
  EXPECT_LT(with, 0.1);     // stated threshold: < 10 % periodic modulation
}
