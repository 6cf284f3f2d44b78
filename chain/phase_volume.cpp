// Sweep-volume phase: the sweep's frames compounded into the expert's voxel volume (the paper's
// local visual model). Compounding ~17 M voxels takes seconds, so the volume itself is cached
// (sums, weights, display voxels: the live frames continue to integrate into it exactly as into
// a freshly compounded one); on a hit the sweep's frames are not read at all.
#include <cstdio>
#include <sstream>

#include "chain/phase_bytes.hpp"
#include "chain/phases.hpp"
#include "expert/point_cloud_model.hpp"

namespace vhmmt::chain {

namespace {

void putGrid(Bytes& b, const expert::VolumeGrid& g) {
  b.putIso(g.sTv);
  b.put(g.spacing_m);
  b.put(g.spacing_z_m);
  b.put(static_cast<int32_t>(g.nx));
  b.put(static_cast<int32_t>(g.ny));
  b.put(static_cast<int32_t>(g.nz));
}

expert::VolumeGrid getGrid(ByteReader& b) {
  expert::VolumeGrid g;
  g.sTv = b.getIso();
  g.spacing_m = b.get<double>();
  g.spacing_z_m = b.get<double>();
  g.nx = b.get<int32_t>();
  g.ny = b.get<int32_t>();
  g.nz = b.get<int32_t>();
  return g;
}

void putConfig(Bytes& b, const expert::SweepVolumeConfig& c) {
  b.put(static_cast<int32_t>(c.splatting));
  b.put(c.slice_sigma_m);
  b.put(c.live_slice_sigma_m);
  b.put(c.latest_weight);
  b.put(static_cast<int32_t>(c.fill_radius_vox));
  b.put(c.fill_min_fraction);
  b.put(static_cast<int32_t>(c.live_fill_radius_vox));
  b.put(static_cast<int32_t>(c.live_pixel_bin));
  b.put(static_cast<int32_t>(c.compression.enabled));
  b.put(c.compression.decay_length_m);
  b.put(c.compression.thickness_m);
  b.put(c.compression.max_indentation_m);
  b.put(c.compression.surface_radius_m);
}

expert::SweepVolumeConfig getConfig(ByteReader& b) {
  expert::SweepVolumeConfig c;
  c.splatting = static_cast<expert::Splatting>(b.get<int32_t>());
  c.slice_sigma_m = b.get<double>();
  c.live_slice_sigma_m = b.get<double>();
  c.latest_weight = b.get<double>();
  c.fill_radius_vox = b.get<int32_t>();
  c.fill_min_fraction = b.get<double>();
  c.live_fill_radius_vox = b.get<int32_t>();
  c.live_pixel_bin = b.get<int32_t>();
  c.compression.enabled = b.get<int32_t>() != 0;
  c.compression.decay_length_m = b.get<double>();
  c.compression.thickness_m = b.get<double>();
  c.compression.max_indentation_m = b.get<double>();
  c.compression.surface_radius_m = b.get<double>();
  return c;
}

std::string encode(const SweepResult& sw, const SweepVolumeResult& r) {
  const expert::SweepVolume& v = *r.volume;
  Bytes b;
  for (double q : sw.q_end) b.put(q);
  b.put(sw.frame_count);
  for (int k = 0; k < 3; ++k) b.put(r.scan_centre_s[k]);
  for (int k = 0; k < 3; ++k) b.put(r.scan_normal_s[k]);
  putGrid(b, v.grid());
  putConfig(b, v.config());
  b.put(v.frameId());
  const expert::SweepVolumeStats& st = v.stats();
  for (size_t x : {st.frames, st.pixels_in, st.pixels_out}) b.put(static_cast<uint64_t>(x));
  b.put(st.integrate_s);
  b.put(st.refresh_s);
  b.putArray(v.accumulators());
  b.putArray(v.display());
  b.putArray(v.stamps());
  return std::move(b.b);
}

SweepVolumeResult decode(std::string_view bytes, SweepResult* sw) {
  ByteReader b{bytes};
  SweepResult s;
  for (double& q : s.q_end) q = b.get<double>();
  s.frame_count = b.get<uint64_t>();
  s.cached = true;
  SweepVolumeResult r;
  for (int k = 0; k < 3; ++k) r.scan_centre_s[k] = b.get<double>();
  for (int k = 0; k < 3; ++k) r.scan_normal_s[k] = b.get<double>();
  expert::SweepVolumeState st;
  st.grid = getGrid(b);
  st.config = getConfig(b);
  st.frame_id = b.get<uint32_t>();
  st.stats.frames = b.get<uint64_t>();
  st.stats.pixels_in = b.get<uint64_t>();
  st.stats.pixels_out = b.get<uint64_t>();
  st.stats.integrate_s = b.get<double>();
  st.stats.refresh_s = b.get<double>();
  st.acc = b.getArray<expert::VoxelAccum>();
  st.display = b.getArray<uint8_t>();
  st.stamp = b.getArray<uint32_t>();
  if (!b.done()) throw std::runtime_error("trailing bytes after the volume");
  try {
    r.volume = std::make_shared<expert::SweepVolume>(expert::SweepVolume::fromState(std::move(st)));
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(e.what());
  }
  r.cached = true;
  *sw = std::move(s);
  return r;
}

/// The volume's compounding settings from the scenario (the console replay reads them back from
/// summary.json's "sweep_volume").
expert::SweepVolumeConfig sweepVolumeConfig(const SweepSpec& spec) {
  expert::SweepVolumeConfig cfg;
  cfg.slice_sigma_m = spec.slice_sigma_m;
  cfg.compression = spec.compression;
  return cfg;
}

}  // namespace

Eigen::Vector3d scanCentre(const std::vector<expert::PosedImage>& frames) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& f : frames) c += f.sTu.translation() / static_cast<double>(frames.size());
  return c;
}

Eigen::Vector3d scanNormal(const std::vector<expert::PosedImage>& frames) {
  Eigen::Vector3d beam = Eigen::Vector3d::Zero();
  for (const auto& f : frames) beam += f.sTu.linear().col(2);
  return beam.norm() > 1e-9 ? Eigen::Vector3d(-beam.normalized()) : Eigen::Vector3d::UnitZ();
}

std::string sweepVolumeKey(const Scenario& s, const CalibrationResult& calib, const Eigen::Isometry3d& expert_sTr) {
  std::ostringstream in;
  in.precision(17);
  const SweepSpec& spec = s.teleop.sweep;
  in << sweepKey(s) << "|" << spec.volume_spacing_m << " " << spec.volume_spacing_z_m << " " << spec.slice_sigma_m
     << " " << spec.volume_margin_m << "|" << calib.sTr_estimate.matrix() << " " << calib.markers_used;
  const expert::TissueCompression& c = spec.compression;
  if (c.enabled)
    in << "|compression " << c.decay_length_m << " " << c.thickness_m << " " << c.max_indentation_m << " "
       << c.surface_radius_m << "|"
       << patientModelInputs(s, expert_sTr);
  return phaseKey("sweep_volume", s, in.str());
}

SweepVolumeResult cachedSweepVolume(const std::string& key, const PhaseCache& cache, SweepResult* sweep) {
  if (auto hit = cache.get(key)) {
    try {
      return decode(hit->bytes(), sweep);
    } catch (const std::runtime_error& e) {
      std::fprintf(stderr, "phase cache: %s: %s; running the phase again\n", cache.path(key).c_str(), e.what());
    }
  }
  return {};
}

SweepVolumeResult compoundSweepVolume(const Scenario& s, const SweepResult& sw, const expert::PointCloudModel* surface,
                                      const std::string& key, const PhaseCache& cache) {
  const SweepSpec& spec = s.teleop.sweep;
  const expert::SweepVolumeConfig cfg = sweepVolumeConfig(spec);
  std::vector<expert::PosedImage> frames = sw.frames;
  if (cfg.compression.enabled) {
    if (!surface) throw std::runtime_error("sweep volume: the compression model needs the patient model's surface");
    for (auto& f : frames)
      f.indentation_m = expert::indentationAlongBeam(*surface, f.sTu, cfg.compression.surface_radius_m).value_or(0.0);
  }
  SweepVolumeResult r;
  r.volume = std::make_shared<expert::SweepVolume>(
      expert::SweepVolume::fromSweep(frames, spec.volume_spacing_m, spec.volume_margin_m, cfg, spec.volume_spacing_z_m));
  r.scan_centre_s = scanCentre(sw.frames);
  r.scan_normal_s = scanNormal(sw.frames);
  if (cache.enabled()) cache.put(key, encode(sw, r));
  return r;
}

}  // namespace vhmmt::chain
