#include "chain/phases.hpp"

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include "chain/messages.hpp"
#include "chain/output.hpp"
#include "chain/phase_bytes.hpp"
#include "comm/channels.hpp"
#include "comm/link.hpp"
#include "expert/calibration.hpp"
#include "expert/point_cloud_model.hpp"
#include "sim/markers.hpp"
#include "sim/rgbd_camera.hpp"
#include "sim/ultrasound.hpp"
#include "vhmmt_msgs/sweep_frame_t.hpp"

namespace vhmmt::chain {
namespace fs = std::filesystem;
using Iso = Eigen::Isometry3d;

// ---- cache ----

namespace {

constexpr char kMagic[8] = {'V', 'H', 'M', 'M', 'T', 'P', 'C', '1'};
constexpr uint32_t kFormatVersion = 2;

/// Header size for a key of `key_len` bytes: magic, version, key length, key, payload size,
/// checksum, zero padding to 64 bytes (the payload starts aligned).
size_t headerSize(size_t key_len) { return (sizeof(kMagic) + 4 + 4 + key_len + 8 + 8 + 63) / 64 * 64; }

/// Why the mapped file `f` (n bytes) is not a valid entry for `key`, or "" if it is; sets
/// `payload` on success.
std::string validateEntry(const char* f, size_t n, const std::string& key, std::string_view* payload) {
  if (n < headerSize(0)) return "shorter than a header (" + std::to_string(n) + " bytes)";
  if (std::memcmp(f, kMagic, sizeof(kMagic)) != 0) return "not a phase cache file (bad magic)";
  uint32_t version = 0, key_len = 0;
  std::memcpy(&version, f + 8, 4);
  std::memcpy(&key_len, f + 12, 4);
  if (version != kFormatVersion) return "format version " + std::to_string(version) + ", expected " + std::to_string(kFormatVersion);
  if (n < headerSize(key_len)) return "header truncated";
  if (std::string_view(f + 16, key_len) != key) return "holds another key";
  uint64_t size = 0, sum = 0;
  std::memcpy(&size, f + 16 + key_len, 8);
  std::memcpy(&sum, f + 24 + key_len, 8);
  const size_t body = n - headerSize(key_len);
  if (size != body) return "payload is " + std::to_string(body) + " bytes, header says " + std::to_string(size);
  const std::string_view p(f + headerSize(key_len), body);
  if (cacheChecksum(p) != sum) return "checksum mismatch (corrupted)";
  *payload = p;
  return "";
}

}  // namespace

uint64_t cacheChecksum(std::string_view b) {
  constexpr uint64_t kPrime = 1099511628211ull;
  uint64_t h[4] = {1469598103934665603ull, 0x9e3779b97f4a7c15ull, 0xc2b2ae3d27d4eb4full, 0x165667b19e3779f9ull};
  const size_t n32 = b.size() / 32 * 32;
  for (size_t i = 0; i < n32; i += 32)
    for (int l = 0; l < 4; ++l) {
      uint64_t w;
      std::memcpy(&w, b.data() + i + 8 * l, 8);
      h[l] = (h[l] ^ w) * kPrime;
      h[l] ^= h[l] >> 32;
    }
  for (size_t i = n32; i < b.size(); ++i) h[0] = (h[0] ^ static_cast<unsigned char>(b[i])) * kPrime;
  uint64_t r = b.size();
  for (uint64_t x : h) {
    r = (r ^ x) * kPrime;
    r ^= r >> 29;
  }
  return r;
}

PhaseCache::Entry::~Entry() {
  if (map_) ::munmap(map_, map_size_);
}

std::string PhaseCache::path(const std::string& key) const { return (fs::path(dir_) / (key + ".bin")).string(); }

std::optional<PhaseCache::Entry> PhaseCache::get(const std::string& key, std::string* why) const {
  if (!enabled()) return std::nullopt;
  const std::string file = path(key);
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return std::nullopt;  // not cached yet
  struct stat st {};
  std::string reason;
  void* map = nullptr;
  const size_t n = ::fstat(fd, &st) == 0 ? static_cast<size_t>(st.st_size) : 0;
  if (n >= headerSize(0)) {
    map = ::mmap(nullptr, n, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);  // one call, not a fault per page
    if (map == MAP_FAILED) map = nullptr;
  }
  ::close(fd);
  std::string_view payload;
  reason = map ? validateEntry(static_cast<const char*>(map), n, key, &payload)
               : "shorter than a header (" + std::to_string(n) + " bytes)";
  if (reason.empty()) return Entry(map, n, payload);
  if (map) ::munmap(map, n);
  std::fprintf(stderr, "phase cache: %s: %s; running the phase again\n", file.c_str(), reason.c_str());
  if (why) *why = reason;
  return std::nullopt;
}

void PhaseCache::put(const std::string& key, const std::string& bytes) const {
  if (!enabled()) return;
  fs::create_directories(dir_);
  // a temporary of this process's own: two processes preparing the same phase at once (the
  // real-time follower and expert) must not write into one file
  AtomicFile f(path(key), "." + std::to_string(::getpid()));
  const uint32_t key_len = static_cast<uint32_t>(key.size());
  const uint64_t size = bytes.size(), sum = cacheChecksum(bytes);
  std::ofstream& o = f.stream();
  o.write(kMagic, sizeof(kMagic));
  o.write(reinterpret_cast<const char*>(&kFormatVersion), 4);
  o.write(reinterpret_cast<const char*>(&key_len), 4);
  o.write(key.data(), key_len);
  o.write(reinterpret_cast<const char*>(&size), 8);
  o.write(reinterpret_cast<const char*>(&sum), 8);
  const std::string pad(headerSize(key_len) - (sizeof(kMagic) + 4 + 4 + key_len + 8 + 8), '\0');
  o.write(pad.data(), static_cast<std::streamsize>(pad.size()));
  o.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  f.commit();
}

namespace {

uint64_t fnv1a(const std::string& s, uint64_t h = 1469598103934665603ull) {
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

std::string fileText(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string exeIdentity() {
  struct stat st {};
  if (::stat("/proc/self/exe", &st) != 0) return "unknown-exe";
  std::ostringstream o;
  o << st.st_size << ":" << st.st_mtim.tv_sec << "." << st.st_mtim.tv_nsec;
  return o.str();
}

// the B-mode model settings a scenario can change (chain/spec.cpp, readUltrasound): every phase
// that images depends on them
std::string ultrasoundInputs(const sim::UltrasoundConfig& u) {
  std::ostringstream o;
  o.precision(17);
  o << "us " << u.lateral_px << " " << u.axial_px << " " << u.depth_m << " " << u.center_frequency_hz << " "
    << u.gain_db << " " << u.dynamic_range_db << " " << u.tgc_compensation << " " << u.electronic_noise << " "
    << u.noise_floor_db << " " << u.elevation_profile << " " << u.focal_gain << " " << u.reverberation << " "
    << u.edge_shadow << " " << u.lattice_spacing_m << " " << u.speckle_seed << " " << u.tgc_max_db << " tgc";
  for (double v : u.tgc_slider_db) o << " " << v;
  return o.str();
}

}  // namespace

std::string phaseKey(const std::string& phase, const Scenario& s, const std::string& inputs) {
  std::ostringstream o;
  o << phase << "|" << exeIdentity() << "|" << fileText(s.urdf_path) << "|" << fileText(s.phantom_path) << "|"
    << s.contact_stiffness_n_per_m << "|" << s.seed << "|" << ultrasoundInputs(s.ultrasound) << "|" << inputs;
  char hex[17];
  std::snprintf(hex, sizeof(hex), "%016llx", static_cast<unsigned long long>(fnv1a(o.str())));
  return phase + "-" + hex;
}

RigOptions markerRig(const std::string& out_dir, const std::string& scene_name) {
  RigOptions o;
  o.mjcf_out_path = scene_name.empty() ? "" : (fs::path(out_dir) / scene_name).string();
  const std::string marker_dir = (fs::path(out_dir) / "markers").string();
  o.customize = [marker_dir](sim::WorldConfig& wc) {
    sim::addMarkersTo(wc, sim::buildMarkerAssets(sim::defaultRobotMarkers(), marker_dir));
  };
  return o;
}

}  // namespace vhmmt::chain
