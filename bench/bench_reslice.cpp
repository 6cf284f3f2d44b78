// Visual-model hot paths: re-slicing the sweep volume at the predicted probe plane (budget
// <= 0.5 ms for 256 x 384 on one core) and compounding live frames into the volume.
#include "expert/console.hpp"
#include "expert/reslice.hpp"
#include "expert/sweep_volume.hpp"
#include "tests/expert/sweep_synthetic.hpp"

#include <benchmark/benchmark.h>

using namespace vhmmt::expert;
using vhmmt::expert::testing::analyticField;
using vhmmt::expert::testing::downwardProbe;
using vhmmt::expert::testing::linearSweep;

namespace {

constexpr double kDeg = 3.141592653589793 / 180.0;

const std::vector<PosedImage>& sweep() {
  // 76 frames 256 x 384 (38 x 50 mm), 0.4 mm apart over 30 mm, rocking +-4 deg
  static const auto frames =
      linearSweep(analyticField, -0.015, 0.015, 0.0004, ImageGeometry::defaultProbe(), 4 * kDeg);
  return frames;
}

const SweepVolume& volume() {
  static const SweepVolume vol = SweepVolume::fromSweep(sweep(), 0.0003, 0.002);
  return vol;
}

void BM_Reslice(benchmark::State& state, double yaw_deg, double tilt_deg, bool simd) {
  setResliceSimd(simd);
  const SweepVolume& vol = volume();
  const ImageGeometry g = ImageGeometry::defaultProbe();
  const Eigen::Isometry3d sTu = downwardProbe({0.002, 0.001, -0.001}, yaw_deg * kDeg, tilt_deg * kDeg);
  cv::Mat1b img, mask;
  double cov = 0;
  for (auto _ : state) {
    cov = reslice(vol, sTu, g, img, mask);
    benchmark::DoNotOptimize(img.data);
  }
  setResliceSimd(true);
  state.counters["coverage"] = cov;
  state.counters["simd"] = simd && resliceUsesSimd();
  state.counters["pixels/s"] = benchmark::Counter(double(g.width * g.height) * state.iterations(),
                                                  benchmark::Counter::kIsRate);
}
BENCHMARK_CAPTURE(BM_Reslice, aligned_256x384, 0.0, 0.0, true)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Reslice, oblique_256x384, 25.0, 12.0, true)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Reslice, transverse_256x384, 90.0, 20.0, true)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Reslice, oblique_256x384_scalar, 25.0, 12.0, false)->Unit(benchmark::kMicrosecond);

void BM_ResliceReference(benchmark::State& state) {
  const SweepVolume& vol = volume();
  const ImageGeometry g = ImageGeometry::defaultProbe();
  const Eigen::Isometry3d sTu = downwardProbe({0.002, 0.001, -0.001}, 25 * kDeg, 12 * kDeg);
  cv::Mat1b img, mask;
  for (auto _ : state) {
    resliceReference(vol, sTu, g, img, mask);
    benchmark::DoNotOptimize(img.data);
  }
}
BENCHMARK(BM_ResliceReference)->Unit(benchmark::kMicrosecond);

/// integrate() of one 256 x 384 frame; reports frames/s.
void BM_Compound(benchmark::State& state, Splatting sp, bool refresh) {
  SweepVolumeConfig cfg;
  cfg.splatting = sp;
  SweepVolume vol(VolumeGrid::fromSweep(sweep(), 0.0003, 0.002), cfg);
  size_t k = 0;
  for (auto _ : state) {
    const PosedImage& f = sweep()[k++ % sweep().size()];
    if (refresh) vol.integrateLive(f); else vol.integrate(f);
  }
  state.counters["frames/s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["voxels"] = double(vol.grid().voxelCount());
}
BENCHMARK_CAPTURE(BM_Compound, nearest, Splatting::kNearest, false)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Compound, trilinear, Splatting::kTrilinear, false)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Compound, trilinear_live_refresh, Splatting::kTrilinear, true)->Unit(benchmark::kMillisecond);

/// integrateLive() of 256 x 384 frames posed obliquely to the grid (yaw 25-45 deg, tilt 12 deg),
/// as a live stream reaches the expert's volume: the refresh walks the voxels each frame touched.
void BM_CompoundLiveOblique(benchmark::State& state) {
  SweepVolume vol = SweepVolume::fromSweep(sweep(), 0.0003, 0.002);
  std::vector<PosedImage> live;
  for (int k = 0; k < 8; ++k) {
    PosedImage f = sweep()[size_t(k) * 9 % sweep().size()];
    f.sTu = downwardProbe({0.0005 * k, 0.001 * (k - 4), -0.001}, (25 + 3 * k) * kDeg, 12 * kDeg);
    live.push_back(f);
  }
  size_t k = 0;
  for (auto _ : state) vol.integrateLive(live[k++ % live.size()]);
  state.counters["frames/s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_CompoundLiveOblique)->Unit(benchmark::kMillisecond);

/// Whole sweep: grid + integrate all frames + refresh (hole filling over the full volume).
void BM_CompoundWholeSweep(benchmark::State& state) {
  for (auto _ : state) {
    SweepVolume vol = SweepVolume::fromSweep(sweep(), 0.0003, 0.002);
    benchmark::DoNotOptimize(vol.data());
  }
  state.counters["frames"] = double(sweep().size());
}
BENCHMARK(BM_CompoundWholeSweep)->Unit(benchmark::kMillisecond)->Iterations(3);

/// One 1280 x 720 console frame: preview with mask, live US, RGB 640 x 480, 20k-point cloud,
/// robot ghost and probe plane.
void BM_ConsoleCompose(benchmark::State& state) {
  const SweepVolume& vol = volume();
  const Eigen::Isometry3d sTu = downwardProbe({0.002, 0.001, -0.001}, 25 * kDeg, 12 * kDeg);
  const ResliceResult pre = reslice(vol, sTu, ImageGeometry::defaultProbe());
  const cv::Mat live = sweep()[10].image;
  cv::Mat3b rgb(480, 640, cv::Vec3b(40, 90, 140));
  std::vector<Eigen::Vector3d> cloud;
  for (int i = 0; i < 20000; ++i) cloud.emplace_back(0.4 + 0.001 * (i % 200), -0.05 + 0.001 * (i / 200), 0.06);
  ExpertConsole console;
  ConsoleInput in;
  in.preview = &pre.image;
  in.preview_mask = &pre.mask;
  in.preview_coverage = pre.coverage;
  in.live_us = &live;
  in.rgb = &rgb;
  in.points_s = &cloud;
  in.robot_commanded_s = {{0, 0, 0}, {0, 0, 0.333}, {0.1, 0, 0.6}, {0.4, 0, 0.4}, {0.5, 0, 0.2}};
  in.has_probe = true;
  in.probe_sTu = sTu;
  in.sweep_box = &vol.grid();
  for (auto _ : state) {
    const cv::Mat3b& img = console.compose(in);
    benchmark::DoNotOptimize(img.data);
  }
}
BENCHMARK(BM_ConsoleCompose)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
