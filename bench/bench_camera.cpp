// RGB-D capture cost on the real scene (llvmpipe software GL): render + readback + metric depth
// (+ noise), at 320 x 240 and 640 x 480.
#include <benchmark/benchmark.h>

#include "sim/rgbd_camera.hpp"
#include "sim/world.hpp"

namespace {

using namespace vhmmt::sim;

void BM_RgbdCapture(benchmark::State& state) {
  WorldConfig wc;
  wc.urdf_path = std::string(VHMMT_SOURCE_DIR) + "/models/panda/panda_probe.urdf";
  wc.phantom_path = std::string(VHMMT_SOURCE_DIR) + "/models/phantom/branched_vessel.yaml";
  World world(wc);
  world.forward();
  RgbdCameraConfig cfg;
  cfg.width = static_cast<int>(state.range(0));
  cfg.height = static_cast<int>(state.range(1));
  cfg.noise.enabled = state.range(2) != 0;
  RgbdCamera cam(world.model(), cfg);
  RgbdFrame f;
  vhmmt::utime_t t = 0;
  for (auto _ : state) {
    cam.capture(world.model(), world.data(), t += 66666, &f);
    benchmark::DoNotOptimize(f.depth.data);
  }
}

void BM_DepthNoiseOnly(benchmark::State& state) {
  const auto K = CameraIntrinsics::fromFovy(42.0, 320, 240);
  cv::Mat depth(240, 320, CV_32F, cv::Scalar(0.9f));
  DepthNoiseConfig cfg;
  uint64_t k = 0;
  for (auto _ : state) {
    cv::Mat d = depth.clone();
    applyDepthNoise(d, K, cfg, ++k);
    benchmark::DoNotOptimize(d.data);
  }
}

}  // namespace

// args: width, height, noise on
BENCHMARK(BM_RgbdCapture)->Args({320, 240, 0})->Args({320, 240, 1})->Args({640, 480, 1})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DepthNoiseOnly)->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
