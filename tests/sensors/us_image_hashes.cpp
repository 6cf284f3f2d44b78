// Renders a fixed set of B-mode frames (planes aligned with and oblique to the scatterer lattice,
// tilted beams, free and pressed contact) and prints one FNV-1a hash of each frame's image and
// envelope bytes. Built twice (tests/CMakeLists.txt): against the library, whose per-scatterer
// loops run the best clone this CPU has, and with sim/ultrasound.cpp compiled without clones.
// tests/sensors/ultrasound_isa_test.sh compares the two outputs.
#include <cmath>
#include <cstdint>
#include <cstdio>

#include "sim/phantom.hpp"
#include "sim/ultrasound.hpp"
#include "tests/sensors/us_test_util.hpp"

namespace {

using namespace vhmmt::sim;

uint64_t fnv1a(const cv::Mat& m, uint64_t h) {
  const cv::Mat c = m.isContinuous() ? m : m.clone();
  const auto* b = c.ptr<uint8_t>();
  for (size_t i = 0; i < c.total() * c.elemSize(); ++i) h = (h ^ b[i]) * 1099511628211ull;
  return h;
}

}  // namespace

int main() {
  const PhantomSpec ph = PhantomSpec::load(test::phantomPath());
  UltrasoundConfig cfg;
  cfg.keep_envelope = true;
  UltrasoundSimulator us(ph, cfg);
  int n = 0;
  for (double yaw_deg : {90.0, 0.0, 45.0, 69.0})
    for (double tilt : {0.0, 0.3})
      for (double force : {0.0, 8.0}) {
        UltrasoundInput in;
        in.wTp = ph.wTp;
        in.contact = test::fullContact(force, ph.contact.stiffness_n_per_m);
        in.noise_seed = uint64_t(n);
        in.wTu = ph.wTp * test::probeTurned(-0.02 + 0.004 * n, 0.004, yaw_deg * M_PI / 180.0, tilt,
                                            in.contact.indentation_m);
        const UltrasoundFrame f = us.simulate(in);
        const uint64_t h = fnv1a(f.envelope, fnv1a(f.image, 1469598103934665603ull));
        std::printf("yaw %5.1f deg tilt %.1f rad force %4.1f N: %016llx\n", yaw_deg, tilt, force,
                    static_cast<unsigned long long>(h));
        ++n;
      }
  return 0;
}
