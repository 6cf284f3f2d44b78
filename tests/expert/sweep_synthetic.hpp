// Synthetic sweeps for the sweep-volume / reslice tests: posed frames sampled from an analytic
// 3D intensity field, so the expected slice at any pose is known exactly.
#pragma once

#include "expert/sweep_volume.hpp"

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include <cmath>
#include <vector>

namespace vhmmt::expert::testing {

/// Smooth, non-separable analytic field (grey levels ~[20, 240]) of a point in s (m).
inline double analyticField(const Eigen::Vector3d& p) {
  constexpr double kTwoPi = 6.283185307179586;
  const double v = 128.0 + 45.0 * std::sin(kTwoPi * p.x() / 0.009) * std::cos(kTwoPi * p.y() / 0.012) +
                   35.0 * std::sin(kTwoPi * p.z() / 0.007 + 0.5) +
                   25.0 * std::cos(kTwoPi * (p.x() + 0.7 * p.y() - 0.5 * p.z()) / 0.015);
  return std::clamp(v, 1.0, 255.0);
}

/// Probe pointing straight down (-z of s) at `origin`, lateral axis along s.x rotated by `yaw`
/// about s.z, then tilted by `tilt` about its own lateral axis (rad).
inline Eigen::Isometry3d downwardProbe(const Eigen::Vector3d& origin, double yaw = 0.0,
                                       double tilt = 0.0) {
  Eigen::Matrix3d R0;
  R0.col(0) = Eigen::Vector3d::UnitX();
  R0.col(1) = -Eigen::Vector3d::UnitY();
  R0.col(2) = -Eigen::Vector3d::UnitZ();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * R0 *
               Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()).toRotationMatrix();
  T.translation() = origin;
  return T;
}

/// Image of the analytic field on the plane sTu.
template <class Field>
cv::Mat1b renderSlice(const Field& field, const Eigen::Isometry3d& sTu, const ImageGeometry& g) {
  cv::Mat1b img(g.height, g.width);
  for (int r = 0; r < g.height; ++r)
    for (int c = 0; c < g.width; ++c)
      img(r, c) = uint8_t(std::lround(std::clamp(field(sTu * g.pixelToProbe(c, r)), 0.0, 255.0)));
  return img;
}

/// Linear sweep along s.y from y0 to y1 (m) every `step` m, with a gentle +-rock (rad) of the
/// probe about its lateral axis, frames of geometry g.
template <class Field>
std::vector<PosedImage> linearSweep(const Field& field, double y0, double y1, double step,
                                    const ImageGeometry& g, double rock = 0.0) {
  std::vector<PosedImage> frames;
  int k = 0;
  for (double y = y0; y <= y1 + 1e-12; y += step, ++k) {
    PosedImage f;
    f.sTu = downwardProbe({0.0, y, 0.0}, 0.0, rock * std::sin(0.7 * k));
    f.spacing_lateral_m = g.spacing_lateral_m;
    f.spacing_axial_m = g.spacing_axial_m;
    f.utime = int64_t(k) * 33333;
    f.image = renderSlice(field, f.sTu, g);
    frames.push_back(f);
  }
  return frames;
}

}  // namespace vhmmt::expert::testing
