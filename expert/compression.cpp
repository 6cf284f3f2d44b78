#include "expert/compression.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "expert/point_cloud_model.hpp"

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
  double d = z0 + delta;  // warm start, carried from row to row (d grows with z)
  for (int r = 0; r < rows; ++r) {
    const double z = z0 + r * dz;
    // solve z = d - delta + u(d): f is increasing (|du/dd| < 1 for L > delta), Newton converges
    for (int it = 0; it < 20; ++it) {
      const double f = d - delta + displacement(d, delta) - z;
      const double h = 1e-7;
      const double fp = 1.0 + (displacement(d + h, delta) - displacement(d - h, delta)) / (2 * h);
      const double step = f / std::max(fp, 1e-3);
      d -= step;
      if (std::abs(step) < 1e-10) break;
    }
    shift[size_t(r)] = float(-displacement(d, delta));
  }
}

std::optional<double> indentationAlongBeam(const PointCloudModel& model, const Eigen::Isometry3d& sTu,
                                           double radius_m) {
  thread_local PointCloudModel::Scratch scratch;
  thread_local std::vector<std::uint32_t> idx;
  const Eigen::Vector3d o = sTu.translation(), ez = sTu.linear().col(2);
  if (model.nearest(o, 1024, radius_m, scratch, idx) < 8) return std::nullopt;
  const PlaneFit fit = fitPlane(model.points(), idx);
  if (fit.n_points < 8) return std::nullopt;
  const double c = fit.normal.dot(ez);
  if (std::abs(c) < 0.2) return std::nullopt;  // beam within ~80 deg of the surface normal only
  // o + t ez lies on the plane; the face is below the surface (indented) when t < 0
  const double t = (fit.centroid - o).dot(fit.normal) / c;
  return -t;
}

}  // namespace vhmmt::expert
