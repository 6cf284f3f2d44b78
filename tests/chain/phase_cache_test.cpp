// The phase cache: entries are validated on read (a truncated, corrupted or foreign file is a
// miss with a reason, never a crash), the sweep volume's key changes with every parameter the
// volume depends on, and a volume restored from its saved state continues exactly like the
// original when live frames are integrated.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>

#include "chain/phases.hpp"
#include "chain/spec.hpp"
#include "expert/sweep_volume.hpp"

using namespace vhmmt;
namespace fs = std::filesystem;

namespace {

fs::path freshDir(const char* name) {
  const fs::path d = fs::temp_directory_path() / name;
  fs::remove_all(d);
  return d;
}

std::string readAll(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

void writeAll(const fs::path& p, const std::string& s) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f << s;
}

std::string payload() {
  std::string s(100003, '\0');  // not a multiple of the checksum's 32-byte blocks
  std::mt19937 rng(7);
  for (char& c : s) c = static_cast<char>(rng());
  return s;
}

}  // namespace

TEST(PhaseCache, RoundTripsAnEntry) {
  const chain::PhaseCache cache(freshDir("vhmmt_phase_cache_rt").string());
  EXPECT_FALSE(cache.get("sweep-0000000000000001"));  // nothing stored yet: a quiet miss
  const std::string p = payload();
  cache.put("sweep-0000000000000001", p);
  const auto e = cache.get("sweep-0000000000000001");
  ASSERT_TRUE(e);
  EXPECT_EQ(e->bytes(), p);
  for (const auto& f : fs::directory_iterator(fs::path(cache.dir())))  // renamed into place
    EXPECT_EQ(f.path().extension(), ".bin") << f.path();
}

TEST(PhaseCache, ACorruptedTruncatedOrForeignEntryIsAMissWithAReason) {
  const chain::PhaseCache cache(freshDir("vhmmt_phase_cache_bad").string());
  const std::string key = "sweep_volume-00000000000000aa";
  const std::string p = payload();
  cache.put(key, p);
  const std::string good = readAll(cache.path(key));
  struct Case {
    const char* what;
    std::string bytes;
    const char* reason;
  };
  std::string flipped = good;
  flipped[good.size() - 5000] ^= 0x10;  // one bit in the payload
  std::string bad_magic = good;
  bad_magic[0] = 'X';
  std::vector<Case> cases = {
      {"one flipped bit", flipped, "checksum"},
      {"truncated payload", good.substr(0, good.size() - 1), "payload is"},
      {"truncated header", good.substr(0, 20), "header"},
      {"empty file", "", "shorter than a header"},
      {"bad magic", bad_magic, "bad magic"},
      {"appended bytes", good + "x", "payload is"},
  };
  for (const Case& c : cases) {
    writeAll(cache.path(key), c.bytes);
    std::string why;
    EXPECT_FALSE(cache.get(key, &why)) << c.what;
    EXPECT_NE(why.find(c.reason), std::string::npos) << c.what << ": " << why;
  }
  // an entry renamed to another key's file is not taken for it
  cache.put(key, p);
  fs::copy_file(cache.path(key), cache.path("sweep_volume-00000000000000bb"));
  std::string why;
  EXPECT_FALSE(cache.get("sweep_volume-00000000000000bb", &why));
  EXPECT_NE(why.find("another key"), std::string::npos) << why;
  // and a rewrite makes the entry good again
  EXPECT_TRUE(cache.get(key));
}

TEST(PhaseCache, ChecksumSeesEveryByte) {
  const std::string p = payload();
  const uint64_t h = chain::cacheChecksum(p);
  for (size_t i : {size_t(0), size_t(7), size_t(31), size_t(32), size_t(50000), p.size() - 1}) {
    std::string q = p;
    q[i] ^= 0x80;
    EXPECT_NE(chain::cacheChecksum(q), h) << "byte " << i;
  }
  EXPECT_NE(chain::cacheChecksum(p.substr(0, p.size() - 1)), h);
}

TEST(PhaseCache, SweepVolumeKeyChangesWithEveryInput) {
  const chain::Scenario s = chain::loadScenario("scenarios/teleop_demo.yaml");
  chain::CalibrationResult cal;
  cal.sTr_estimate.translation() << 0.5, 0.1, 0.9;
  cal.markers_used = 20;
  const Eigen::Isometry3d sTr = cal.sTr_estimate;  // the station's (no injected error)
  const std::string k0 = chain::sweepVolumeKey(s, cal, sTr);
  EXPECT_EQ(chain::sweepVolumeKey(s, cal, sTr), k0);  // deterministic
  EXPECT_EQ(chain::sweepVolumeKey(chain::loadScenario("scenarios/teleop_demo.yaml"), cal, sTr), k0);
  EXPECT_EQ(k0.rfind("sweep_volume-", 0), 0u);
  // without the compression model the volume does not depend on the patient model
  Eigen::Isometry3d moved = sTr;
  moved.translation().x() += 1e-3;
  EXPECT_EQ(chain::sweepVolumeKey(s, cal, moved), k0);
  chain::Scenario sc = s;
  sc.teleop.sweep.compression.enabled = true;
  const std::string kc = chain::sweepVolumeKey(sc, cal, sTr);
  EXPECT_NE(kc, k0);
  EXPECT_NE(chain::sweepVolumeKey(sc, cal, moved), kc) << "the surface moves with the station's sTr";
  chain::Scenario sd = sc;
  sd.teleop.sweep.compression.decay_length_m *= 2;
  EXPECT_NE(chain::sweepVolumeKey(sd, cal, sTr), kc);
  sd = sc;
  sd.teleop.patient.cloud_frames += 1;
  EXPECT_NE(chain::sweepVolumeKey(sd, cal, sTr), kc) << "the patient model's inputs";
  std::vector<std::pair<const char*, std::function<void(chain::Scenario&, chain::CalibrationResult&)>>> changes = {
      {"volume spacing", [](auto& x, auto&) { x.teleop.sweep.volume_spacing_m *= 1.5; }},
      {"volume spacing z", [](auto& x, auto&) { x.teleop.sweep.volume_spacing_z_m = 1e-4; }},
      {"slice sigma", [](auto& x, auto&) { x.teleop.sweep.slice_sigma_m *= 0.5; }},
      {"volume margin", [](auto& x, auto&) { x.teleop.sweep.volume_margin_m += 1e-3; }},
      {"sweep lines", [](auto& x, auto&) { x.teleop.sweep.lines_y_m.push_back(0.0); }},
      {"sweep force", [](auto& x, auto&) { x.teleop.sweep.force_n += 0.5; }},
      {"sweep frame rate", [](auto& x, auto&) { x.teleop.sweep.frame_hz = 20; }},
      {"link delay", [](auto& x, auto&) { x.teleop.link.delay_e2f_s = 0.25; }},
      {"link return delay", [](auto& x, auto&) { x.teleop.link.delay_f2e_s = 0.25; }},
      {"link outages", [](auto& x, auto&) { x.teleop.link.outage_rate_hz = 0.1; }},
      {"link outage length", [](auto& x, auto&) { x.teleop.link.outage_max_s += 1.0; }},
      {"link delay spikes", [](auto& x, auto&) { x.teleop.link.spike_rate_hz = 0.5; }},
      {"link spike delay", [](auto& x, auto&) { x.teleop.link.spike_delay_s += 0.1; }},
      {"link reordering", [](auto& x, auto&) { x.teleop.link.reorder = !x.teleop.link.reorder; }},
      {"link jitter", [](auto& x, auto&) { x.teleop.link.jitter_s += 0.01; }},
      {"reflex recoveries", [](auto& x, auto&) { x.safety.max_reflex_recoveries += 1; }},
      {"IK step guard", [](auto& x, auto&) { x.safety.max_ik_step_rad *= 0.5; }},
      {"seed", [](auto& x, auto&) { x.seed += 1; }},
      {"phantom stiffness", [](auto& x, auto&) { x.contact_stiffness_n_per_m += 500.0; }},
      {"phantom file", [](auto& x, auto&) { x.phantom_path = "models/phantom/no_such_phantom.yaml"; }},
      {"controller", [](auto& x, auto&) { x.controller = x.controller == "algorithm1" ? "cartesian_impedance" : "algorithm1"; }},
      {"calibration sTr", [](auto&, auto& c) { c.sTr_estimate.translation().x() += 1e-6; }},
      {"calibration markers", [](auto&, auto& c) { c.markers_used += 1; }},
  };
  for (auto& [what, change] : changes) {
    chain::Scenario x = s;
    chain::CalibrationResult c = cal;
    change(x, c);
    EXPECT_NE(chain::sweepVolumeKey(x, c, sTr), k0) << what;
  }
  // the sweep itself does not depend on how it is compounded
  chain::Scenario x = s;
  x.teleop.sweep.volume_spacing_m *= 2;
  EXPECT_EQ(chain::sweepKey(x), chain::sweepKey(s));
}

namespace {

expert::PosedImage frame(double x, double tilt, uint32_t seed) {
  expert::PosedImage f;
  f.image = cv::Mat1b(96, 64);
  std::mt19937 rng(seed);
  for (int r = 0; r < f.image.rows; ++r)
    for (int c = 0; c < f.image.cols; ++c) f.image(r, c) = static_cast<uint8_t>(rng() % 250 + 1);
  f.spacing_lateral_m = f.spacing_axial_m = 0.0004;
  f.sTu = Eigen::Translation3d(x, 0.0, 0.0) * Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitZ());
  return f;
}

}  // namespace

TEST(SweepVolumeState, ARestoredVolumeContinuesBitForBit) {
  std::vector<expert::PosedImage> sweep;
  for (int i = 0; i < 12; ++i) sweep.push_back(frame(0.001 * i, 0.02 * i, 10 + i));
  const expert::SweepVolume a = expert::SweepVolume::fromSweep(sweep, 0.0005, 0.002);
  expert::SweepVolume b = expert::SweepVolume::fromState(a.state());
  expert::SweepVolume a2 = a;
  const size_t nq = b.quadLayerStride() * size_t(b.grid().nz);
  ASSERT_EQ(0, std::memcmp(a.quads(), b.quads(), nq * 4));  // quads rebuilt from the display volume
  for (int i = 0; i < 3; ++i) {  // live frames, off the sweep's planes
    const expert::PosedImage live = frame(0.0035 + 0.002 * i, -0.1, 99 + i);
    a2.integrateLive(live);
    b.integrateLive(live);
  }
  ASSERT_EQ(a2.accumulators().size(), b.accumulators().size());
  for (size_t v = 0; v < b.accumulators().size(); ++v) {
    ASSERT_EQ(a2.accumulators()[v].sum, b.accumulators()[v].sum) << "voxel " << v;
    ASSERT_EQ(a2.accumulators()[v].weight, b.accumulators()[v].weight) << "voxel " << v;
  }
  EXPECT_EQ(a2.display(), b.display());
  EXPECT_EQ(0, std::memcmp(a2.quads(), b.quads(), nq * 4));
  EXPECT_NE(a2.display(), a.display());  // the live frames did change something
  // arrays that do not fit the grid are refused
  expert::SweepVolumeState bad;
  bad.grid = a.grid();
  bad.acc.resize(3);
  EXPECT_THROW(expert::SweepVolume::fromState(std::move(bad)), std::invalid_argument);
}
