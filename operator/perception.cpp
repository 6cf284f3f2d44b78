#include "operator/perception.hpp"

#include <opencv2/imgproc.hpp>

#include <cmath>

namespace vhmmt::op {
namespace {

Lumen toLumen(const expert::VesselEllipse& e, const chain::ShownImage& img) {
  Lumen l;
  l.ellipse = e;
  l.lateral_m = e.lateral_offset_px * img.spacing_lateral_m;
  l.depth_m = e.centroid_px.y * img.spacing_axial_m;
  const double th = e.ellipse.angle * M_PI / 180.0;
  const double w = 0.5 * e.ellipse.size.width, h = 0.5 * e.ellipse.size.height;
  // half extents of a rotated ellipse along the image axes (px)
  const double hx = std::sqrt(std::pow(w * std::cos(th), 2) + std::pow(h * std::sin(th), 2));
  const double hy = std::sqrt(std::pow(w * std::sin(th), 2) + std::pow(h * std::cos(th), 2));
  l.half_width_m = hx * img.spacing_lateral_m;
  l.half_height_m = hy * img.spacing_axial_m;
  return l;
}

/// Median grey of the pixels where `mask` (same size, may be empty = all) is non-zero.
int medianGrey(const cv::Mat& m, const cv::Mat& mask = cv::Mat()) {
  int hist[256] = {0};
  long total = 0;
  for (int r = 0; r < m.rows; r += 2) {
    const uchar* p = m.ptr<uchar>(r);
    const uchar* k = mask.empty() ? nullptr : mask.ptr<uchar>(r);
    for (int c = 0; c < m.cols; c += 2)
      if (!k || k[c]) ++hist[p[c]], ++total;
  }
  if (total == 0) return 0;
  long acc = 0;
  for (int g = 0; g < 256; ++g)
    if ((acc += hist[g]) > total / 2) return g;
  return 255;
}

/// The image with lumen e painted over in grey g (to find the next one).
cv::Mat maskOut(const cv::Mat& img, const expert::VesselEllipse& e, int g) {
  cv::Mat m = img.clone();
  cv::RotatedRect r = e.ellipse;
  r.size.width += 6;
  r.size.height += 6;
  cv::ellipse(m, r, cv::Scalar(g), cv::FILLED);
  return m;
}

}  // namespace

ImageObservation observeImage(const chain::ShownImage& img, double shown_time_s,
                              double large_radius_m, const PerceptionConfig& cfg) {
  ImageObservation o;
  o.seq = img.seq;
  o.capture_time_s = shown_time_s - img.age_s;
  if (img.image.empty() || img.image.type() != CV_8UC1) return o;
  o.shown = true;
  o.width_m = img.image.cols * img.spacing_lateral_m;
  // a preview shows no data where the sweep did not pass: a person reads that as "nothing
  // recorded here", never as a dark lumen, so it is painted with the recorded tissue's grey
  const bool masked = !img.mask.empty() && img.mask.size() == img.image.size() && img.mask.type() == CV_8UC1;
  const int med = medianGrey(img.image, masked ? img.mask : cv::Mat());
  o.coupled = med >= cfg.min_median_grey;
  if (!o.coupled) return o;
  const double max_area = cfg.max_area_frac * double(img.image.total());
  cv::Mat work = img.image;
  if (masked && cv::countNonZero(img.mask) < static_cast<int>(img.mask.total())) {
    work = img.image.clone();
    work.setTo(cv::Scalar(med), img.mask == 0);
  }
  for (int k = 0; k < 2; ++k) {
    const expert::VesselEllipse e =
        expert::segmentVessel(work, img.spacing_lateral_m, img.spacing_axial_m, cfg.seg);
    if (!e.found || e.area_px > max_area || e.semi_minor_m < cfg.min_lumen_semi_minor_m) break;
    o.lumen[o.n_lumens++] = toLumen(e, img);
    if (k == 0) work = maskOut(work, e, med);
  }
  if (o.n_lumens == 0) return o;
  const Lumen& a = o.lumen[0];
  double ang = std::fmod(a.ellipse.ellipse.angle, 180.0) * M_PI / 180.0;  // width axis vs lateral
  if (a.ellipse.ellipse.size.width < a.ellipse.ellipse.size.height) ang -= M_PI / 2;
  ang = std::fabs(std::remainder(ang, M_PI));
  o.longitudinal = 2 * a.half_width_m >= cfg.band_min_width_frac * o.width_m &&
                   ang <= cfg.band_max_angle_rad;
  const bool merged = !o.longitudinal && a.half_width_m >= cfg.merged_width_factor * large_radius_m;
  o.bifurcation = !o.longitudinal && (o.n_lumens == 2 || merged);
  return o;
}

double lumenGap(const ImageObservation& o) {
  if (o.n_lumens < 2) return 0.0;
  return std::fabs(o.lumen[0].lateral_m - o.lumen[1].lateral_m) - o.lumen[0].half_width_m -
         o.lumen[1].half_width_m;
}

}  // namespace vhmmt::op
