// libFuzzer target: the phantom-file parser (sim::PhantomSpec::parse, the reader of
// models/phantom/*.yaml). Any input may be rejected with vhmmt::ConfigError; nothing else may
// escape, crash or trip a sanitizer. An accepted phantom must describe a real block: finite
// positive extents, a finite rigid pose, and vessel distances that are >= 0 or +inf (no vessel).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "comm/config.hpp"
#include "sim/phantom.hpp"

using namespace vhmmt;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  sim::PhantomSpec ph;
  try {
    ph = sim::PhantomSpec::parse(text, "fuzz_phantom.yaml");
  } catch (const ConfigError& e) {
    static const bool verbose = std::getenv("VHMMT_FUZZ_VERBOSE") != nullptr;  // seed checking
    if (verbose) std::fprintf(stderr, "rejected: %s\n", e.what());
    return 0;
  }
  if (!ph.size_m.allFinite() || (ph.size_m.array() <= 0.0).any()) std::abort();
  if (!ph.wTp.matrix().allFinite()) std::abort();
  const Eigen::Matrix3d R = ph.wTp.linear();
  if (!(R.transpose() * R).isApprox(Eigen::Matrix3d::Identity(), 1e-9)) std::abort();
  // the top centre, a point inside and one far outside the block
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, -0.5 * ph.size_m.z()),
                                   Eigen::Vector3d(10, -10, 10)}) {
    int v = -2;
    const double d = ph.distanceToVessel(p, &v);
    if (!(d >= 0.0) || v < -1 || v >= int(ph.vessels.size())) std::abort();
    if (ph.vessels.empty() != (v == -1) && std::isfinite(d)) std::abort();
  }
  if (!ph.inside(Eigen::Vector3d(0, 0, -0.5 * ph.size_m.z()))) std::abort();
  return 0;
}
