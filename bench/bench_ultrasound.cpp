// Ultrasound B-mode frame cost (budget: <= 1 ms per 256 x 384 frame on one core, docs/design.md).
#include <benchmark/benchmark.h>

#include <cmath>

#include "sim/phantom.hpp"
#include "sim/ultrasound.hpp"

namespace {

using namespace vhmmt::sim;

/// Probe pointing down at (x, y); its lateral axis at `yaw_rad` from the phantom's x axis.
Eigen::Isometry3d probeAt(double x, double y, double indentation_m, double yaw_rad) {
  const Eigen::Vector3d ez(0, 0, -1);
  const Eigen::Vector3d ex(std::cos(yaw_rad), std::sin(yaw_rad), 0);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = ex;
  T.linear().col(1) = ez.cross(ex);
  T.linear().col(2) = ez;
  T.translation() = Eigen::Vector3d(x, y, -indentation_m);
  return T;
}

/// Model parts, switched off one at a time (state.range(2)) to give the cost of each.
enum Off { kNone, kElevation, kFocalGain, kNoise, kReverb, kShadow, kOversample, kAllEffects };

void run(benchmark::State& state, double yaw_rad, bool keep_envelope, double lattice_m = 0.0) {
  const PhantomSpec ph = PhantomSpec::load(std::string(VHMMT_SOURCE_DIR) + "/models/phantom/branched_vessel.yaml");
  UltrasoundConfig cfg;
  if (lattice_m > 0.0) cfg.lattice_spacing_m = lattice_m;
  const int off = lattice_m > 0.0 ? kNone : int(state.range(2));
  if (off == kElevation || off == kAllEffects) cfg.elevation_profile = false;
  if (off == kFocalGain || off == kAllEffects) cfg.focal_gain = false;
  if (off == kNoise || off == kAllEffects) cfg.electronic_noise = false;
  if (off == kReverb || off == kAllEffects) cfg.reverberation = false;
  if (off == kShadow || off == kAllEffects) cfg.edge_shadow = false;
  if (off == kOversample || off == kAllEffects) cfg.axial_oversample = 1;
  cfg.lateral_px = static_cast<int>(state.range(0));
  cfg.axial_px = static_cast<int>(state.range(1));
  cfg.keep_envelope = keep_envelope;
  UltrasoundSimulator us(ph, cfg);
  UltrasoundInput in;
  in.wTp = ph.wTp;
  in.contact.in_contact = true;
  in.contact.normal_force_n = 8.0;
  in.contact.lateral_coupling.assign(9, 1.0);
  UltrasoundFrame f;
  uint64_t k = 0;
  for (auto _ : state) {
    // sweep along the large vessel (transverse), over the bifurcation (longitudinal) or across
    // both at an angle to the scatterer lattice (oblique)
    const double x = -0.05 + 1e-4 * static_cast<double>(k % 500);
    const bool transverse = std::abs(std::sin(yaw_rad)) > 0.99;
    in.wTu = ph.wTp * probeAt(x, transverse ? 0.01 : 0.006, 8.0 / 6000.0, yaw_rad);
    in.noise_seed = k++;
    us.simulate(in, &f);
    benchmark::DoNotOptimize(f.image.data);
  }
  state.counters["frames_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()),
                                                      benchmark::Counter::kIsRate);
}

void BM_UltrasoundTransverse(benchmark::State& s) { run(s, M_PI / 2, false); }
void BM_UltrasoundLongitudinal(benchmark::State& s) { run(s, 0.0, false); }
/// The probe turned about its beam, as the paper's task holds it along the branch (~69 deg in the
/// study's traces) or halfway between the lattice axes (45 deg).
void BM_UltrasoundOblique(benchmark::State& s) { run(s, double(s.range(2)) * M_PI / 180.0, false); }
void BM_UltrasoundWithEnvelope(benchmark::State& s) { run(s, M_PI / 2, true); }
/// Everything on with another scatterer lattice (third argument: its spacing in um; the default is
/// 250): the frame's cost is the number of scatterers in the slab, ~ spacing^-3.
void BM_UltrasoundLattice(benchmark::State& s) { run(s, M_PI / 2, false, 1e-6 * double(s.range(2))); }

}  // namespace

// third argument: the part switched off (0 none = everything on, 1 elevational profile, 2 focal
// gain, 3 electronic noise, 4 reverberation, 5 edge shadows, 6 axial oversampling, 7 all of them)
BENCHMARK(BM_UltrasoundTransverse)
    ->Args({256, 384, kNone})
    ->Args({256, 384, kElevation})
    ->Args({256, 384, kFocalGain})
    ->Args({256, 384, kNoise})
    ->Args({256, 384, kReverb})
    ->Args({256, 384, kShadow})
    ->Args({256, 384, kOversample})
    ->Args({256, 384, kAllEffects})
    ->Args({512, 768, kNone})
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_UltrasoundLongitudinal)->Args({256, 384, kNone})->Unit(benchmark::kMicrosecond);
// third argument: yaw of the lateral axis from the lattice's x axis (deg)
BENCHMARK(BM_UltrasoundOblique)->Args({256, 384, 45})->Args({256, 384, 69})->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_UltrasoundWithEnvelope)->Args({256, 384, kNone})->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_UltrasoundLattice)->Args({256, 384, 200})->Args({256, 384, 300})->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
