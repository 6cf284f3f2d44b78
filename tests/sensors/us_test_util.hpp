// Helpers shared by the sensor tests: probe poses over the phantom and lumen segmentation.
#pragma once

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <vector>

#include "sim/phantom.hpp"
#include "sim/ultrasound.hpp"

namespace vhmmt::sim::test {

inline std::string phantomPath() { return std::string(VHMMT_SOURCE_DIR) + "/models/phantom/branched_vessel.yaml"; }

/// pTu for a probe whose face centre is at (x, y) on the phantom's top surface, pressed
/// `indentation_m` into it, beam straight down (-z_p). Transverse: lateral axis along +y_p
/// (image plane = p's y-z plane); longitudinal: lateral axis along +x_p.
inline Eigen::Isometry3d probeOnTop(double x, double y, double indentation_m, bool transverse) {
  Eigen::Matrix3d R;
  const Eigen::Vector3d ez(0, 0, -1);
  const Eigen::Vector3d ex = transverse ? Eigen::Vector3d(0, 1, 0) : Eigen::Vector3d(1, 0, 0);
  R.col(0) = ex;
  R.col(1) = ez.cross(ex);
  R.col(2) = ez;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = Eigen::Vector3d(x, y, -indentation_m);
  return T;
}

/// A longitudinal probeOnTop turned by `yaw` (rad) about z_p, its beam tilted by `tilt` (rad)
/// about its own lateral axis (the plane leans elevationally; the face's centre line stays put).
inline Eigen::Isometry3d probeTurned(double x, double y, double yaw, double tilt, double indentation_m = 0.0) {
  Eigen::Isometry3d T = probeOnTop(x, y, indentation_m, false);
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * T.linear() *
               Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()).toRotationMatrix();
  return T;
}

/// A full-face contact with force F and indentation F / stiffness.
inline ContactState fullContact(double force_n, double stiffness_n_per_m, int n_lateral = 9) {
  ContactState c;
  c.in_contact = true;
  c.normal_force_n = force_n;
  c.indentation_m = force_n / stiffness_n_per_m;
  c.coupled_fraction = 1.0;
  c.lateral_coupling.assign(n_lateral, 1.0);
  return c;
}

/// Segments the dark lumen around `seed_px` (col, row) and fits an ellipse to its contour, in
/// millimetres of the image plane (x lateral = col * dx, z axial = row * dz; pixel centres at
/// integers), so that the fit is metric although pixels are not square.
inline std::optional<cv::RotatedRect> fitLumen(const cv::Mat& img, cv::Point2f seed_px, double dx_m,
                                               double dz_m, double thresh = 70.0) {
  cv::Mat blur, mask;
  cv::GaussianBlur(img, blur, cv::Size(0, 0), 2.0);
  cv::threshold(blur, mask, thresh, 255, cv::THRESH_BINARY_INV);
  cv::morphologyEx(mask, mask, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_ELLIPSE, {3, 3}));
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  int best = -1;
  double best_d = 1e9;
  for (size_t k = 0; k < contours.size(); ++k) {
    if (contours[k].size() < 8) continue;
    const double d = cv::pointPolygonTest(contours[k], seed_px, true);
    // inside (d >= 0) wins; otherwise the nearest contour
    const double score = d >= 0 ? -cv::contourArea(contours[k]) : -d + 1e6;
    if (score < best_d) {
      best_d = score;
      best = static_cast<int>(k);
    }
  }
  if (best < 0 || best_d > 1e6 + 20) return std::nullopt;
  std::vector<cv::Point2f> mm;
  for (const auto& q : contours[best]) mm.emplace_back(float(q.x * dx_m * 1e3), float(q.y * dz_m * 1e3));
  return cv::fitEllipse(mm);
}

inline double eccentricity(const cv::RotatedRect& r) {
  const double a = std::min(r.size.width, r.size.height), b = std::max(r.size.width, r.size.height);
  return std::sqrt(1.0 - (a * a) / (b * b));
}

}  // namespace vhmmt::sim::test
