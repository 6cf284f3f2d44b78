#include "expert/image_metrics.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace vhmmt::expert {
namespace {

void checkInputs(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask, const char* who) {
  auto sz = [](const cv::Mat& m) {
    return std::to_string(m.cols) + "x" + std::to_string(m.rows) + "x" +
           std::to_string(m.channels());
  };
  if (a.size() != b.size() || a.channels() != 1 || b.channels() != 1)
    throw std::invalid_argument(std::string(who) + ": images must be single-channel and equal size, got " +
                                sz(a) + " and " + sz(b));
  if (!mask.empty() && (mask.size() != a.size() || mask.channels() != 1))
    throw std::invalid_argument(std::string(who) + ": mask " + sz(mask) + " does not match image " + sz(a));
}

}  // namespace

double normalizedCrossCorrelation(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  checkInputs(a, b, mask, "normalizedCrossCorrelation");
  cv::Mat da, db, m;
  a.convertTo(da, CV_64F);
  b.convertTo(db, CV_64F);
  if (!mask.empty()) mask.convertTo(m, CV_8U);
  double n = 0, sa = 0, sb = 0;
  for (int r = 0; r < da.rows; ++r) {
    const double* pa = da.ptr<double>(r);
    const double* pb = db.ptr<double>(r);
    const uchar* pm = m.empty() ? nullptr : m.ptr<uchar>(r);
    for (int c = 0; c < da.cols; ++c) {
      if (pm && !pm[c]) continue;
      n += 1;
      sa += pa[c];
      sb += pb[c];
    }
  }
  if (n < 2) return 0.0;
  const double ma = sa / n, mb = sb / n;
  double sab = 0, saa = 0, sbb = 0;
  for (int r = 0; r < da.rows; ++r) {
    const double* pa = da.ptr<double>(r);
    const double* pb = db.ptr<double>(r);
    const uchar* pm = m.empty() ? nullptr : m.ptr<uchar>(r);
    for (int c = 0; c < da.cols; ++c) {
      if (pm && !pm[c]) continue;
      const double x = pa[c] - ma, y = pb[c] - mb;
      sab += x * y;
      saa += x * x;
      sbb += y * y;
    }
  }
  if (saa <= 0 || sbb <= 0) return 0.0;
  return sab / std::sqrt(saa * sbb);
}

double meanAbsoluteDifference(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  checkInputs(a, b, mask, "meanAbsoluteDifference");
  cv::Mat da, db, diff;
  a.convertTo(da, CV_64F);
  b.convertTo(db, CV_64F);
  cv::absdiff(da, db, diff);
  if (mask.empty()) return cv::mean(diff)[0];
  cv::Mat m;
  mask.convertTo(m, CV_8U);
  if (cv::countNonZero(m) == 0) return 0.0;
  return cv::mean(diff, m)[0];
}

}  // namespace vhmmt::expert
