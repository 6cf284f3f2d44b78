// Vessel ellipse segmentation and the paper's metrics on synthetic B-mode-like images.
#include "expert/scan_task.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>

using namespace vhmmt::expert;

namespace {

/// Speckle-like background (mean 120, sd 30) with dark filled ellipses (lumen ~10).
cv::Mat1b synthetic(const std::vector<cv::RotatedRect>& vessels, uint64_t seed = 1) {
  cv::Mat1b img(384, 256);
  cv::RNG rng(seed);
  cv::Mat1f noise(384, 256);
  rng.fill(noise, cv::RNG::NORMAL, 120.0, 30.0);
  noise.convertTo(img, CV_8U);
  for (const auto& v : vessels) {
    cv::ellipse(img, v, cv::Scalar(200), 3);       // bright wall
    cv::ellipse(img, v, cv::Scalar(10), cv::FILLED);
  }
  return img;
}

}  // namespace

TEST(ScanTask, RecoversEllipseCentreAxesAndEccentricity) {
  // full axes 60 x 40 px -> semi-axes b = 30, a = 20, e = sqrt(1 - 4/9)
  const cv::RotatedRect truth(cv::Point2f(150.f, 180.f), cv::Size2f(60.f, 40.f), 0.f);
  const VesselEllipse v = segmentVessel(synthetic({truth}), 0.038 / 256);
  ASSERT_TRUE(v.found);
  EXPECT_NEAR(v.centroid_px.x, 150.0, 1.0);
  EXPECT_NEAR(v.centroid_px.y, 180.0, 1.0);
  EXPECT_NEAR(v.semi_major_px, 30.0, 1.5);
  EXPECT_NEAR(v.semi_minor_px, 20.0, 1.5);
  EXPECT_NEAR(v.eccentricity, std::sqrt(1.0 - 4.0 / 9.0), 0.03);
  EXPECT_NEAR(v.lateral_offset_px, 150.0 - 127.5, 1.0);
  EXPECT_NEAR(v.lateral_offset_m, (150.0 - 127.5) * 0.038 / 256, 1.5e-4);
}

TEST(ScanTask, EccentricityUsesMetricPixelsWhenSpacingsAreGiven) {
  // a round 4 mm-radius vessel imaged with non-square pixels (0.1484 x 0.1302 mm)
  const double sl = 0.038 / 256, sa = 0.050 / 384, r = 0.004;
  const cv::RotatedRect px(cv::Point2f(128.f, 190.f), cv::Size2f(float(2 * r / sl), float(2 * r / sa)), 0.f);
  const cv::Mat1b img = synthetic({px});
  const VesselEllipse pixel_only = segmentVessel(img);
  const VesselEllipse metric = segmentVessel(img, sl, sa);
  ASSERT_TRUE(metric.found);
  EXPECT_GT(pixel_only.eccentricity, 0.4);  // the pixel aspect alone looks like compression
  EXPECT_LT(metric.eccentricity, 0.2);
  EXPECT_NEAR(metric.semi_major_m, r, 0.0003);
  EXPECT_NEAR(metric.semi_minor_m, r, 0.0003);
}

TEST(ScanTask, RoundVesselHasLowEccentricityAndRotationDoesNotMatter) {
  const VesselEllipse round = segmentVessel(synthetic({{cv::Point2f(128.f, 150.f), cv::Size2f(50.f, 50.f), 0.f}}));
  ASSERT_TRUE(round.found);
  EXPECT_LT(round.eccentricity, 0.2);
  EXPECT_NEAR(round.lateral_offset_px, 0.5, 1.0);
  const VesselEllipse tilted = segmentVessel(synthetic({{cv::Point2f(110.f, 200.f), cv::Size2f(70.f, 35.f), 35.f}}));
  ASSERT_TRUE(tilted.found);
  EXPECT_NEAR(tilted.eccentricity, std::sqrt(1.0 - 0.25), 0.03);
}

TEST(ScanTask, PicksTheCentralVesselAndIgnoresBorderShadowsAndSpeckle) {
  cv::Mat1b img = synthetic({{cv::Point2f(120.f, 190.f), cv::Size2f(40.f, 30.f), 0.f},
                             {cv::Point2f(245.f, 40.f), cv::Size2f(30.f, 30.f), 0.f}});  // far corner
  img(cv::Rect(0, 250, 40, 134)).setTo(0);  // lost coupling at the left edge: black to the border
  const VesselEllipse v = segmentVessel(img);
  ASSERT_TRUE(v.found);
  EXPECT_NEAR(v.centroid_px.x, 120.0, 1.5);
  EXPECT_NEAR(v.centroid_px.y, 190.0, 1.5);
  EXPECT_FALSE(segmentVessel(synthetic({})).found);  // speckle only
  EXPECT_THROW(segmentVessel(cv::Mat()), std::invalid_argument);
  EXPECT_THROW(segmentVessel(cv::Mat3b(10, 10)), std::invalid_argument);
}

TEST(ScanTask, SummaryGivesRmseAndEccentricityStatistics) {
  std::vector<VesselEllipse> frames(4);
  const double off[4] = {3, -4, 0, 0};
  const double ecc[4] = {0.1, 0.3, 0.2, 0.0};
  for (int i = 0; i < 4; ++i) {
    frames[i].found = i < 3;
    frames[i].lateral_offset_px = off[i];
    frames[i].lateral_offset_m = off[i] * 1e-4;
    frames[i].eccentricity = ecc[i];
  }
  const ScanTaskMetrics m = summarizeScan(frames);
  EXPECT_EQ(m.frames, 4);
  EXPECT_EQ(m.found, 3);
  EXPECT_NEAR(m.lateral_rmse_px, std::sqrt(25.0 / 3.0), 1e-12);
  EXPECT_NEAR(m.lateral_rmse_m, std::sqrt(25.0 / 3.0) * 1e-4, 1e-12);
  EXPECT_NEAR(m.eccentricity_mean, 0.2, 1e-12);
  EXPECT_NEAR(m.eccentricity_std, 0.1, 1e-12);
  EXPECT_EQ(summarizeScan({}).found, 0);
}
