#include "expert/compression.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace vhmmt::expert {

void TissueCompression::validate() const {
  if (!enabled) return;
  auto bad = [](const char* field, double v, const char* want) {
    throw std::invalid_argument(std::string("TissueCompression: ") + field + " must be " + want + ", got " +
                                std::to_string(v));
  };
  if (!(decay_length_m > 0)) bad("decay_length_m", decay_length_m, "> 0");
  if (!(thickness_m > 0)) bad("thickness_m", thickness_m, "> 0");
  if (!(max_indentation_m > 0) || max_indentation_m >= thickness_m) bad("max_indentation_m", max_indentation_m, "in (0, thickness_m)");
  // beyond L tanh(H/L) the layer would fold over (image depth no longer grows with tissue depth)
  if (max_indentation_m >= decay_length_m * std::tanh(thickness_m / decay_length_m))
    bad("max_indentation_m", max_indentation_m, "below decay_length_m * tanh(thickness_m / decay_length_m)");
  if (!(surface_radius_m > 0)) bad("surface_radius_m", surface_radius_m, "> 0");
}

double TissueCompression::displacement(double d, double delta) const {
  if (delta <= 0.0 || d >= thickness_m) return 0.0;
  delta = std::min(delta, max_indentation_m);
  const double L = decay_length_m;
  return delta * std::sinh((thickness_m - std::max(d, 0.0)) / L) / std::sinh(thickness_m / L);
}

void TissueCompression::rowShifts(int rows, double z0, double dz, double delta, std::vector<float>& shift) const {
  shift.assign(size_t(std::max(rows, 0)), 0.0f);
  if (!enabled || !(delta > 0.0)) return;
  delta = std::min(delta, max_indentation_m);
  const double L = decay_length_m, H = thickness_m, sh = std::sinh(H / L);
  double d = z0 + delta;  // warm start, carried from row to row (d grows with z)
  for (int r = 0; r < rows; ++r) {
    const double z = z0 + r * dz;
    // solve z = d - delta + u(d): f' = 1 + du/dd = 1 - delta cosh((H - d)/L) / (L sinh(H/L)) > 0
    // for delta < L tanh(H/L), so Newton converges from the previous row's root
    for (int it = 0; it < 20; ++it) {
      const double f = d - delta + displacement(d, delta) - z;
      const double fp = d < H ? 1.0 - delta * std::cosh((H - std::max(d, 0.0)) / L) / (L * sh) : 1.0;
      const double step = f / std::max(fp, 1e-3);
      d -= step;
      if (std::abs(step) < 1e-10) break;
    }
    shift[size_t(r)] = float(-displacement(d, delta));
  }
}

}  // namespace vhmmt::expert
