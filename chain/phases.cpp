#include "chain/phases.hpp"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <sys/stat.h>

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

std::optional<std::string> PhaseCache::get(const std::string& key) const {
  if (!enabled()) return std::nullopt;
  std::ifstream f(fs::path(dir_) / (key + ".bin"), std::ios::binary);
  if (!f) return std::nullopt;
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

void PhaseCache::put(const std::string& key, const std::string& bytes) const {
  if (!enabled()) return;
  fs::create_directories(dir_);
  writeFileAtomic((fs::path(dir_) / (key + ".bin")).string(), bytes);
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

}  // namespace

std::string phaseKey(const std::string& phase, const Scenario& s, const std::string& inputs) {
  std::ostringstream o;
  o << phase << "|" << exeIdentity() << "|" << fileText(s.urdf_path) << "|" << fileText(s.phantom_path) << "|"
    << s.contact_stiffness_n_per_m << "|" << s.seed << "|" << inputs;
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
