// The phantom's published layout as a trained sonographer knows it before the scan, and the
// phantom pose estimated from the console's 3D panel (the patient point cloud).
//
// The layout is read from the phantom file (models/phantom/*.yaml) with comm::Config: block size,
// vessel centrelines and radii (frame p: top-surface centre, x along the long axis, z up) and the
// task landmarks (the board line bounding the sweeps, the marker edge left of which longitudinal
// views are taken). Nothing else of the file is used; the simulator's loader validates the rest.
#pragma once

#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace vhmmt::op {

struct VesselLayout {
  std::string name;
  std::vector<Eigen::Vector3d> centerline;  ///< polyline in p (m), x increasing
  double radius_m = 0.0;
};

struct PhantomLayout {
  std::string source;
  Eigen::Vector3d size_m = Eigen::Vector3d::Zero();
  std::vector<VesselLayout> vessels;
  double sweep_min_x_m[2] = {0.0, 0.0};  ///< the board line: sweeps span at least this x range (p)
  double view_switch_x_m = 0.0;          ///< longitudinal views left of this x (p)

  /// @throws vhmmt::ConfigError naming file and key.
  static PhantomLayout load(const std::string& path);
  /// @throws std::out_of_range naming the vessel.
  const VesselLayout& vessel(const std::string& name) const;
  /// The vessel of that name, or nullptr.
  const VesselLayout* find(const std::string& name) const;
};

/// Point of the centreline at x (p, m), clamped to its x range, and the unit direction there
/// (in the p x-y plane).
Eigen::Vector3d centerlineAtX(const VesselLayout& v, double x_m, Eigen::Vector2d* dir = nullptr);

/// Estimates sTp from the patient point cloud (s): the block's top surface is the highest layer
/// of points (within top_layer_m of the highest); its outline's principal axes give the long
/// axis x (the sign nearest s +x: the phantom is assumed turned by less than 90 deg) and the
/// middle of its extents the origin. The block is assumed level (p z = s z). Returns false if
/// there are too few points.
struct PoseFitConfig {
  double top_layer_m = 0.004;  ///< thickness of the top-surface layer
  int min_points = 50;
};
bool estimatePhantomPose(const std::vector<Eigen::Vector3d>& points_s, Eigen::Isometry3d* sTp,
                         const PoseFitConfig& cfg = {});

}  // namespace vhmmt::op
