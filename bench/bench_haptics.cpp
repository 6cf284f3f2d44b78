// Haptic proxy update on a 1e5-point cloud (budget: <= 20 us per update, docs/design.md).
// The HIP slides 3 mm below a wavy surface at 0.25 m/s, one update per simulated ms; plus the
// free-space case and the raw octree k-NN query.
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>

#include "expert/point_cloud_model.hpp"
#include "expert/virtual_fixture.hpp"

using namespace vhmmt::expert;
using Eigen::Vector3d;

namespace {

double surfaceZ(double x, double y) { return 0.01 * std::sin(x / 0.03) * std::cos(y / 0.04); }

std::shared_ptr<PointCloudModel> cloud(int n_side, double spacing) {
  std::vector<Vector3d> pts;
  pts.reserve(static_cast<std::size_t>(n_side) * n_side);
  const double h = 0.5 * spacing * (n_side - 1);
  for (int i = 0; i < n_side; ++i)
    for (int j = 0; j < n_side; ++j) {
      const double x = -h + i * spacing, y = -h + j * spacing;
      pts.emplace_back(x, y, surfaceZ(x, y));
    }
  auto m = std::make_shared<PointCloudModel>();
  m->build(pts);
  return m;
}

const std::shared_ptr<PointCloudModel>& model1e5() {
  static const auto m = cloud(317, 0.002);  // 100489 points, 0.63 m square
  return m;
}

void BM_ProxyUpdateContact(benchmark::State& st) {
  const auto& model = model1e5();
  VirtualFixtureConfig cfg;
  if (st.range(0) == 1) {  // the wider neighbourhood used for real (noisy, ~3 mm footprint) camera clouds
    cfg.n_neighbors = 32;
    cfg.search_radius_m = 0.012;
  }
  VirtualFixture vf(model, cfg);
  const double r = 0.1, w = 0.25 / r;  // 0.25 m/s on a 0.1 m circle
  double t = 0.0;
  auto hip = [&](double tt) {
    const double x = r * std::cos(w * tt), y = r * std::sin(w * tt);
    return Vector3d(x, y, surfaceZ(x, y) - 0.003);
  };
  vf.reset(hip(0) + Vector3d(0, 0, 0.01));
  for (int i = 0; i < 50; ++i) vf.update(hip(0), Vector3d::Zero());
  long contacts = 0;
  for (auto _ : st) {
    t += 0.001;
    const auto o = vf.update(hip(t), Vector3d(-r * w * std::sin(w * t), r * w * std::cos(w * t), 0));
    contacts += o.in_contact;
    benchmark::DoNotOptimize(o.force_n);
  }
  st.counters["points"] = static_cast<double>(model->size());
  st.counters["contact_fraction"] = static_cast<double>(contacts) / static_cast<double>(st.iterations());
}
BENCHMARK(BM_ProxyUpdateContact)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);  // 0: n 12 / 6 mm, 1: n 32 / 12 mm

void BM_ProxyUpdateFreeSpace(benchmark::State& st) {
  const auto& model = model1e5();
  VirtualFixture vf(model);
  double t = 0.0;
  vf.reset(Vector3d(0, 0, 0.05));
  for (auto _ : st) {
    t += 0.001;
    const auto o = vf.update(Vector3d(0.1 * std::cos(t), 0.1 * std::sin(t), 0.05), Vector3d::Zero());
    benchmark::DoNotOptimize(o.force_n);
  }
}
BENCHMARK(BM_ProxyUpdateFreeSpace)->Unit(benchmark::kMicrosecond);

void BM_OctreeNearest12(benchmark::State& st) {
  const auto& model = model1e5();
  PointCloudModel::Scratch s;
  std::vector<std::uint32_t> idx;
  double t = 0.0;
  for (auto _ : st) {
    t += 0.001;
    const double x = 0.1 * std::cos(t), y = 0.1 * std::sin(t);
    benchmark::DoNotOptimize(model->nearest(Vector3d(x, y, surfaceZ(x, y)), 12, 0.006, s, idx));
  }
}
BENCHMARK(BM_OctreeNearest12)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
