#include "expert/scan_task.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace vhmmt::expert {

namespace {

/// The lumen threshold (grey level): dark_fraction x the median of the filtered image f, or the
/// fixed threshold.
int lumenThreshold(const cv::Mat& f, const VesselSegmentationConfig& cfg) {
  if (cfg.fixed_threshold >= 0) return cfg.fixed_threshold;
  // median of the filtered image from its histogram
  int hist[256] = {0};
  for (int r = 0; r < f.rows; ++r) {
    const uchar* p = f.ptr<uchar>(r);
    for (int c = 0; c < f.cols; ++c) ++hist[p[c]];
  }
  const long half = long(f.total()) / 2;
  long acc = 0;
  int median = 0;
  for (; median < 255; ++median) {
    acc += hist[median];
    if (acc > half) break;
  }
  return int(std::lround(cfg.dark_fraction * median));
}

/// The dark (lumen candidate) mask of the filtered image f, cleaned by opening and closing.
cv::Mat darkMask(const cv::Mat& f, int thr, const VesselSegmentationConfig& cfg) {
  cv::Mat dark;
  cv::threshold(f, dark, thr, 255, cv::THRESH_BINARY_INV);  // lumen = dark
  if (cfg.morph_radius_px > 0) {
    const cv::Mat k = cv::getStructuringElement(
        cv::MORPH_ELLIPSE, cv::Size(2 * cfg.morph_radius_px + 1, 2 * cfg.morph_radius_px + 1));
    cv::morphologyEx(dark, dark, cv::MORPH_OPEN, k);
    cv::morphologyEx(dark, dark, cv::MORPH_CLOSE, k);
  }
  return dark;
}

/// The index of the largest acceptable dark blob (area, border, distance from the image centre
/// (cx, cy), px) and its area (px), -1 if none.
int pickVesselContour(const std::vector<std::vector<cv::Point>>& contours, const cv::Mat& bmode,
                      double cx, double cy, const VesselSegmentationConfig& cfg, double* area_px) {
  const double max_d = cfg.max_centre_distance_frac * bmode.cols;
  int best = -1;
  double best_area = 0;
  for (size_t i = 0; i < contours.size(); ++i) {
    const auto& ct = contours[i];
    if (ct.size() < 5) continue;
    const double area = cv::contourArea(ct);
    if (area < cfg.min_area_px) continue;
    if (cfg.reject_border_blobs) {
      const cv::Rect bb = cv::boundingRect(ct);
      if (bb.x <= 0 || bb.y <= 0 || bb.x + bb.width >= bmode.cols || bb.y + bb.height >= bmode.rows) continue;
    }
    const cv::Moments m = cv::moments(ct);
    if (m.m00 <= 0) continue;
    if (std::hypot(m.m10 / m.m00 - cx, m.m01 / m.m00 - cy) > max_d) continue;
    if (area > best_area) best_area = area, best = int(i);
  }
  *area_px = best_area;
  return best;
}

/// Fits v's ellipse to the chosen contour in pixels: centroid, semi-axes, eccentricity.
void fitPixelEllipse(const std::vector<cv::Point>& contour, VesselEllipse& v) {
  v.ellipse = cv::fitEllipse(contour);
  v.centroid_px = cv::Point2d(v.ellipse.center.x, v.ellipse.center.y);
  const double A = 0.5 * std::min(v.ellipse.size.width, v.ellipse.size.height);
  const double B = 0.5 * std::max(v.ellipse.size.width, v.ellipse.size.height);
  v.semi_minor_px = A;
  v.semi_major_px = B;
  v.eccentricity = B > 0 ? std::sqrt(std::max(0.0, 1.0 - (A * A) / (B * B))) : 0.0;
}

/// Refits v's semi-axes (m) and eccentricity to the contour in metric coordinates (pixel spacings,
/// m).
void fitMetricEllipse(const std::vector<cv::Point>& contour, double spacing_lateral_m,
                      double spacing_axial_m, VesselEllipse& v) {
  // metric fit (micrometres keep fitEllipse's float arithmetic well conditioned)
  std::vector<cv::Point2f> pts;
  pts.reserve(contour.size());
  for (const cv::Point& p : contour)
    pts.emplace_back(float(p.x * spacing_lateral_m * 1e6), float(p.y * spacing_axial_m * 1e6));
  const cv::RotatedRect e = cv::fitEllipse(pts);
  const double am = 0.5e-6 * std::min(e.size.width, e.size.height);
  const double bm = 0.5e-6 * std::max(e.size.width, e.size.height);
  v.semi_minor_m = am;
  v.semi_major_m = bm;
  v.eccentricity = bm > 0 ? std::sqrt(std::max(0.0, 1.0 - (am * am) / (bm * bm))) : 0.0;
}

}  // namespace

VesselEllipse segmentVessel(const cv::Mat& bmode, double spacing_lateral_m, double spacing_axial_m,
                            const VesselSegmentationConfig& cfg) {
  if (bmode.empty() || bmode.type() != CV_8UC1)
    throw std::invalid_argument("segmentVessel: need a non-empty CV_8UC1 image, got type " +
                                std::to_string(bmode.type()));
  cv::Mat f;
  if (cfg.blur_sigma_px > 0) cv::GaussianBlur(bmode, f, cv::Size(), cfg.blur_sigma_px);
  else f = bmode;
  cv::Mat dark = darkMask(f, lumenThreshold(f, cfg), cfg);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(dark, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  const double cx = 0.5 * (bmode.cols - 1), cy = 0.5 * (bmode.rows - 1);
  double best_area = 0;
  const int best = pickVesselContour(contours, bmode, cx, cy, cfg, &best_area);
  VesselEllipse v;
  if (best < 0) return v;
  v.found = true;
  v.area_px = best_area;
  fitPixelEllipse(contours[size_t(best)], v);
  if (spacing_lateral_m > 0 && spacing_axial_m > 0)
    fitMetricEllipse(contours[size_t(best)], spacing_lateral_m, spacing_axial_m, v);
  v.lateral_offset_px = v.centroid_px.x - cx;
  v.lateral_offset_m = v.lateral_offset_px * spacing_lateral_m;
  return v;
}

ScanTaskMetrics summarizeScan(const std::vector<VesselEllipse>& per_frame) {
  ScanTaskMetrics s;
  s.frames = int(per_frame.size());
  double so = 0, som = 0, se = 0, see = 0;
  for (const auto& v : per_frame) {
    if (!v.found) continue;
    ++s.found;
    so += v.lateral_offset_px * v.lateral_offset_px;
    som += v.lateral_offset_m * v.lateral_offset_m;
    se += v.eccentricity;
    see += v.eccentricity * v.eccentricity;
  }
  if (s.found == 0) return s;
  const double n = s.found;
  s.lateral_rmse_px = std::sqrt(so / n);
  s.lateral_rmse_m = std::sqrt(som / n);
  s.eccentricity_mean = se / n;
  s.eccentricity_std = n > 1 ? std::sqrt(std::max(0.0, (see - n * s.eccentricity_mean * s.eccentricity_mean) / (n - 1))) : 0.0;
  return s;
}

}  // namespace vhmmt::expert
