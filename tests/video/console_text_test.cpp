// The console's text at the small video sizes (a 320x180 or 640x360 console, e.g. each half of a
// side-by-side video): the status bar still shows force and state, and no text runs past the
// right edge of the status bar or of a panel's title bar.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "expert/console.hpp"

namespace vhmmt::expert {
namespace {

ConsoleInput input(double force_n, const std::string& state) {
  ConsoleInput in;
  in.time_s = 12.34;
  in.delay_e2f_s = in.delay_f2e_s = 0.5;
  in.force_n = force_n;
  in.measured_force_n = force_n + 0.3;
  in.state = state;
  in.note = "a long label: sweeping along the large vessel (replayed from run.lcm)";
  return in;
}

/// Pixels that differ between two images inside r.
int changed(const cv::Mat3b& a, const cv::Mat3b& b, const cv::Rect& r) {
  cv::Mat d, grey;
  cv::absdiff(a(r), b(r), d);
  cv::cvtColor(d, grey, cv::COLOR_BGR2GRAY);
  return cv::countNonZero(grey);
}

/// Pixels of the columns [x, x + 3] in rows [y0, y1) that are not `bg`.
int inkAt(const cv::Mat3b& img, int x, int y0, int y1, const cv::Vec3b& bg) {
  int n = 0;
  for (int y = y0; y < y1; ++y)
    for (int c = x; c < x + 4; ++c) n += img(y, c) != bg;
  return n;
}

class ConsoleText : public ::testing::TestWithParam<cv::Size> {};

TEST_P(ConsoleText, ForceAndStateAreShownAndNoTextRunsOffAnEdge) {
  ConsoleConfig cfg;
  cfg.width = GetParam().width;
  cfg.height = GetParam().height;
  ExpertConsole console(cfg);
  const cv::Mat3b base = console.compose(input(14.9, "TELEOP")).clone();
  const cv::Mat3b force = console.compose(input(3.2, "TELEOP")).clone();
  const cv::Mat3b state = console.compose(input(14.9, "INDEXING")).clone();
  const cv::Rect bar = console.statusRect();
  EXPECT_GT(changed(base, force, bar), 20) << "the force is not in the status bar";
  EXPECT_GT(changed(base, state, bar), 20) << "the state is not in the status bar";
  EXPECT_EQ(inkAt(base, bar.width - 4, 0, bar.height, base(bar.height / 2, bar.width - 1)), 0)
      << "text runs off the status bar's right edge";
  for (const cv::Rect& r : {console.previewRect(), console.liveRect(), console.rgbRect(), console.viewRect()})
    EXPECT_EQ(inkAt(base, r.x + r.width - 5, r.y + 1, r.y + 21, base(r.y + 2, r.x + r.width - 2)), 0)
        << "a title runs off its panel at x " << r.x;
}

INSTANTIATE_TEST_SUITE_P(SmallSizes, ConsoleText,
                         ::testing::Values(cv::Size(320, 180), cv::Size(640, 360), cv::Size(1280, 720)));

}  // namespace
}  // namespace vhmmt::expert
