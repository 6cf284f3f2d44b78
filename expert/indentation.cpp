// The probe face's depth below the patient model (compression.hpp), kept apart from the
// compression model itself so that the scenario loader (and its fuzz target) needs no octree.
#include <cmath>
#include <vector>

#include "expert/compression.hpp"
#include "expert/point_cloud_model.hpp"

namespace vhmmt::expert {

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
