// Re-sliced preview vs the analytic field: an unseen oblique plane inside the sweep must be
// reproduced (NCC >= 0.8), pixels outside the swept region must be marked empty.
#include "expert/image_metrics.hpp"
#include "expert/reslice.hpp"
#include "tests/expert/sweep_synthetic.hpp"

#include <gtest/gtest.h>

#include <cstdio>

using namespace vhmmt::expert;
using vhmmt::expert::testing::analyticField;
using vhmmt::expert::testing::downwardProbe;
using vhmmt::expert::testing::linearSweep;
using vhmmt::expert::testing::renderSlice;

namespace {

constexpr double kDeg = 3.141592653589793 / 180.0;

const SweepVolume& sharedVolume() {
  // 38 mm x 50 mm frames every 0.4 mm over y in [-15, 15] mm, rocking +-4 degrees
  static const SweepVolume vol = [] {
    const auto frames = linearSweep(analyticField, -0.015, 0.015, 0.0004,
                                    ImageGeometry::defaultProbe(), 4 * kDeg);
    return SweepVolume::fromSweep(frames, 0.0003, 0.002);
  }();
  return vol;
}

}  // namespace

TEST(Reslice, ObliqueUnseenPlaneMatchesAnalyticSlice) {
  const SweepVolume& vol = sharedVolume();
  const ImageGeometry g = ImageGeometry::defaultProbe();
  // yawed 25 deg and tilted 12 deg: no sweep frame has this orientation
  const Eigen::Isometry3d sTu = downwardProbe({0.002, 0.001, -0.001}, 25 * kDeg, 12 * kDeg);
  const ResliceResult res = reslice(vol, sTu, g);
  const cv::Mat1b truth = renderSlice(analyticField, sTu, g);
  const double ncc = normalizedCrossCorrelation(res.image, truth, res.mask);
  const double mad = meanAbsoluteDifference(res.image, truth, res.mask);
  std::printf("oblique reslice: coverage %.3f NCC %.4f MAD %.2f grey levels\n", res.coverage, ncc,
              mad);
  EXPECT_GT(res.coverage, 0.8);
  EXPECT_GE(ncc, 0.8);
  EXPECT_GE(ncc, 0.97);  // what the method reaches on this smooth field
  EXPECT_LT(mad, 4.0);
}

TEST(Reslice, PlaneOutsideTheVolumeIsEmpty) {
  const SweepVolume& vol = sharedVolume();
  const ResliceResult res = reslice(vol, downwardProbe({0.0, 0.05, 0.0}), ImageGeometry::defaultProbe());
  EXPECT_EQ(res.coverage, 0.0);
  EXPECT_EQ(cv::countNonZero(res.mask), 0);
  EXPECT_EQ(cv::countNonZero(res.image), 0);
}

TEST(Reslice, PixelsBeyondTheSweptRegionAreMarkedEmpty) {
  const SweepVolume& vol = sharedVolume();
  const ImageGeometry g = ImageGeometry::defaultProbe();
  // plane along s.y (yaw 90 deg) centred at the end of the sweep: half of it is beyond y = 15 mm
  const Eigen::Isometry3d sTu = downwardProbe({0.0, 0.013, 0.0}, 90 * kDeg, 0.0);
  const ResliceResult res = reslice(vol, sTu, g);
  int inside_total = 0, inside_valid = 0, outside_valid = 0, outside_total = 0;
  for (int r = 0; r < g.height; ++r)
    for (int c = 0; c < g.width; ++c) {
      const Eigen::Vector3d p = sTu * g.pixelToProbe(c, r);
      // swept slab: |y| <= 15 mm, widened with depth by the +-4 deg rocking, + 1 mm for the
      // hole-fill radius and interpolation support, + the slice half-thickness of compounding
      const double edge = 0.015 + std::abs(p.z()) * std::tan(4 * kDeg) + 2.5 * SweepVolumeConfig{}.slice_sigma_m;
      if (std::abs(p.y()) > edge + 0.0010) {
        ++outside_total;
        outside_valid += res.mask(r, c) != 0;
      } else if (std::abs(p.y()) < 0.0140 && p.z() > -0.049) {
        ++inside_total;
        inside_valid += res.mask(r, c) != 0;
      }
    }
  ASSERT_GT(outside_total, 1000);
  ASSERT_GT(inside_total, 1000);
  EXPECT_EQ(outside_valid, 0);
  EXPECT_GT(double(inside_valid) / inside_total, 0.99);
  EXPECT_GT(res.coverage, 0.2);
  EXPECT_LT(res.coverage, 0.8);
  // empty pixels carry image value 0
  cv::Mat1b masked_out;
  res.image.copyTo(masked_out, 255 - res.mask);
  EXPECT_EQ(cv::countNonZero(masked_out), 0);
}

TEST(Reslice, FixedPointMatchesDoubleReference) {
  const SweepVolume& vol = sharedVolume();
  const ImageGeometry g = ImageGeometry::defaultProbe();
  for (double yaw : {0.0, 37.0, 90.0, 143.0}) {
    const Eigen::Isometry3d sTu = downwardProbe({-0.003, 0.004, 0.0}, yaw * kDeg, -17 * kDeg);
    cv::Mat1b a, am, b, bm;
    const double ca = reslice(vol, sTu, g, a, am);
    const double cb = resliceReference(vol, sTu, g, b, bm);
    cv::Mat1b diff;
    cv::absdiff(a, b, diff);
    cv::Mat1b both = am & bm;
    double maxdiff = 0;
    cv::minMaxLoc(diff, nullptr, &maxdiff, nullptr, nullptr, both);
    EXPECT_LE(maxdiff, 2.0) << "yaw " << yaw;
    EXPECT_NEAR(ca, cb, 0.002) << "yaw " << yaw;
  }
}

TEST(Reslice, SimdAndScalarPathsAreBitIdentical) {
  const SweepVolume& vol = sharedVolume();
  const ImageGeometry g = ImageGeometry::defaultProbe();
  std::printf("SIMD path available: %s\n", resliceUsesSimd() ? "yes" : "no");
  // poses crossing the sweep edge exercise the partial-neighbourhood fallback inside SIMD groups
  for (double y : {0.0, 0.0125}) {
    const Eigen::Isometry3d sTu = downwardProbe({0.001, y, -0.002}, 61 * kDeg, 9 * kDeg);
    cv::Mat1b a, am, b, bm;
    setResliceSimd(true);
    const double ca = reslice(vol, sTu, g, a, am);
    setResliceSimd(false);
    const double cb = reslice(vol, sTu, g, b, bm);
    setResliceSimd(true);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(am, bm, cv::NORM_INF), 0.0);
    EXPECT_EQ(ca, cb);
  }
}

TEST(Reslice, ReusesOutputBuffers) {
  const SweepVolume& vol = sharedVolume();
  const ImageGeometry g = ImageGeometry::defaultProbe();
  cv::Mat1b img, mask;
  reslice(vol, downwardProbe({0, 0, 0}), g, img, mask);
  const uchar* p = img.data;
  reslice(vol, downwardProbe({0.001, 0, 0}, 0.3), g, img, mask);
  EXPECT_EQ(p, img.data);
  EXPECT_EQ(img.rows, 384);
  EXPECT_EQ(img.cols, 256);
}

TEST(Reslice, InvalidGeometryThrows) {
  ImageGeometry g = ImageGeometry::defaultProbe();
  g.spacing_axial_m = 0;
  EXPECT_THROW(reslice(sharedVolume(), Eigen::Isometry3d::Identity(), g), std::invalid_argument);
}

TEST(ImageMetrics, NccProperties) {
  cv::Mat1b a(50, 40), noise(50, 40);
  cv::randu(a, 0, 255);
  cv::randu(noise, 0, 255);
  EXPECT_NEAR(normalizedCrossCorrelation(a, a, cv::Mat()), 1.0, 1e-12);
  cv::Mat1b inv = 255 - a;
  EXPECT_NEAR(normalizedCrossCorrelation(a, inv, cv::Mat()), -1.0, 1e-12);
  cv::Mat b;
  a.convertTo(b, CV_32F, 0.5, 10.0);  // affine change: NCC invariant
  EXPECT_NEAR(normalizedCrossCorrelation(a, b, cv::Mat()), 1.0, 1e-9);
  EXPECT_LT(std::abs(normalizedCrossCorrelation(a, noise, cv::Mat())), 0.1);
  // the mask selects: identical in the left half, noise elsewhere
  cv::Mat1b mixed = noise.clone(), mask = cv::Mat1b::zeros(50, 40);
  a(cv::Rect(0, 0, 20, 50)).copyTo(mixed(cv::Rect(0, 0, 20, 50)));
  mask(cv::Rect(0, 0, 20, 50)).setTo(255);
  EXPECT_NEAR(normalizedCrossCorrelation(a, mixed, mask), 1.0, 1e-12);
  EXPECT_EQ(normalizedCrossCorrelation(a, mixed, cv::Mat1b::zeros(50, 40)), 0.0);
  EXPECT_EQ(normalizedCrossCorrelation(cv::Mat1b(5, 5, uchar(7)), a(cv::Rect(0, 0, 5, 5)), cv::Mat()), 0.0);
  EXPECT_THROW(normalizedCrossCorrelation(a, cv::Mat1b(10, 10), cv::Mat()), std::invalid_argument);
}
