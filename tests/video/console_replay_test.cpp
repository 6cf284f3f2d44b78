// A teleop run's LCM log is self-contained: it opens with what the expert holds (the sweep frames
// it received, the patient model), byte-identical whether the phases ran or came from the cache,
// and a console frame replayed from it (the preview re-sliced from the logged sweep with the live
// frames integrated as the station did, the logged cloud) matches the console the station
// composed live, panel by panel; without the logged sweep it does not.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>

#include "chain/teleop.hpp"
#include "comm/channels.hpp"
#include "comm/lcm_log.hpp"
#include "expert/console.hpp"
#include "video/compose.hpp"
#include "video/timeline.hpp"
#include "vhmmt_msgs/point_cloud_t.hpp"

namespace vhmmt::video {
namespace {
namespace fs = std::filesystem;

constexpr double kAt = 9.0;  ///< compared frame (s): teleoperation, the probe on the vessel

std::string bytesOf(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

class ConsoleReplay : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("vhmmt_console_replay_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    s_ = chain::loadScenario("scenarios/teleop_demo.yaml");
    s_.teleop.duration_s = 9.5;  // alignment, descent onto the vessel, the start of the sweep along it
    s_.teleop.sweep.lines_y_m = {0.0};
    s_.teleop.sweep.pass_duration_s = 4.0;
    // not the defaults: the replay must compound as the run did (grid, slice, compression model)
    s_.teleop.sweep.volume_spacing_m = 0.0006;
    s_.teleop.sweep.volume_spacing_z_m = 0.0003;
    s_.teleop.sweep.slice_sigma_m = 0.0004;
    s_.teleop.sweep.compression.enabled = true;
    s_.teleop.expert.console_width = 640;
    s_.teleop.expert.console_height = 360;
    s_.output.video = false;  // frames: console PNGs every 10th console frame (1 s)
    chain::TeleopOptions opt;
    opt.cache = chain::PhaseCache((dir_ / "cache").string());
    cold_ = chain::runTeleop(s_, (dir_ / "cold").string(), opt);
    warm_ = chain::runTeleop(s_, (dir_ / "warm").string(), opt);
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  /// The console at kAt replayed from `log` at the live console's size.
  static cv::Mat replay(const fs::path& log, const std::string& name) {
    VideoSpec spec;
    spec.layout = Layout::kConsole;
    spec.width = s_.teleop.expert.console_width;
    spec.height = s_.teleop.expert.console_height;
    spec.encoder.fps = s_.teleop.expert.console_hz;
    spec.t_start_s = kAt - 1.0;
    spec.t_end_s = kAt;
    spec.overlay = spec.progress_bar = false;
    spec.png_at_s = {kAt};
    spec.png_dir = (dir_ / name).string();
    fs::create_directories(spec.png_dir);
    Source src;
    src.log_path = log.string();
    const VideoStats st = renderVideo({src}, spec, (dir_ / (name + ".mp4")).string());
    return st.pngs.size() == 1 ? cv::imread(st.pngs[0]) : cv::Mat();
  }

  static fs::path dir_;
  static chain::Scenario s_;
  static chain::RunSummary cold_, warm_;
};
fs::path ConsoleReplay::dir_;
chain::Scenario ConsoleReplay::s_;
chain::RunSummary ConsoleReplay::cold_, ConsoleReplay::warm_;

/// Mean |difference| (grey levels over all channels) of two images inside r.
double meanDiff(const cv::Mat& a, const cv::Mat& b, const cv::Rect& r) {
  cv::Mat d;
  cv::absdiff(a(r), b(r), d);
  return cv::mean(d.reshape(1))[0];
}

TEST_F(ConsoleReplay, TheLogHoldsTheSweepAndTheCloudWhetherThePhasesRanOrCameFromTheCache) {
  EXPECT_FALSE(cold_.tele.phases_cached.at("sweep_volume"));
  EXPECT_TRUE(warm_.tele.phases_cached.at("sweep_volume"));  // its sweep frames read for the log only
  const fs::path log = dir_ / "cold" / "run.lcm";
  EXPECT_EQ(bytesOf(log), bytesOf(dir_ / "warm" / "run.lcm"));
  const Timeline tl = Timeline::load(log.string());
  EXPECT_EQ(tl.bad_messages, 0u);
  EXPECT_EQ(tl.sweep.size(), cold_.tele.sweep_frames);
  EXPECT_EQ(tl.cloud.size(), cold_.tele.cloud_points);
  ASSERT_GT(tl.cloud.size(), 1000u);
  // the messages are valid LCM, in the sweep's own form: frames 0..n-1, then the end marker
  const auto sweep = comm::LogReader::readAll(log.string(), comm::ch::kSweepFrame);
  ASSERT_EQ(sweep.size(), cold_.tele.sweep_frames + 1);
  vhmmt_msgs::sweep_frame_t last{};
  ASSERT_TRUE(sweep.back().decode(last));
  EXPECT_TRUE(last.last);
  EXPECT_EQ(last.count, static_cast<int32_t>(sweep.size()));
  EXPECT_EQ(sweep.front().utime, 0);
}

TEST_F(ConsoleReplay, AReplayedConsoleFrameMatchesTheLiveOnePanelByPanel) {
  // console PNG k is console frame k, composed at k / console_hz
  char name[64];
  std::snprintf(name, sizeof(name), "console/console_%06d.png", static_cast<int>(kAt * s_.teleop.expert.console_hz));
  const cv::Mat live = cv::imread((dir_ / "cold" / name).string());
  const cv::Mat replayed = replay(dir_ / "cold" / "run.lcm", "replay");
  ASSERT_FALSE(live.empty());
  ASSERT_EQ(replayed.size(), live.size());
  expert::ConsoleConfig cc;
  cc.width = live.cols;
  cc.height = live.rows;
  const expert::ExpertConsole layout(cc);
  // the status bar differs by design (the replay names its log); every panel must match
  const double preview = meanDiff(replayed, live, layout.previewRect());
  const double us = meanDiff(replayed, live, layout.liveRect());
  const double rgb = meanDiff(replayed, live, layout.rgbRect());
  const double view = meanDiff(replayed, live, layout.viewRect());
  std::printf("replayed vs live console at %.1f s, mean |diff| (grey levels): preview %.3f, live US %.3f, "
              "RGB %.3f, 3D view %.3f\n", kAt, preview, us, rgb, view);
  EXPECT_LT(preview, 0.5);  // measured 0.04 with the compression model on (the other panels: 0)
  EXPECT_LT(us, 0.5);
  EXPECT_LT(rgb, 0.5);
  EXPECT_LT(view, 0.5);
  // the station had integrated live frames (in contact) into the volume the preview comes from
  const Timeline tl = Timeline::load((dir_ / "cold" / "run.lcm").string());
  int live_in_contact = 0;
  for (const auto& u : tl.us) live_in_contact += u.at < fromSeconds(kAt) && u.force_n > 0.5;
  EXPECT_GE(live_in_contact, 3);
  // the preview shows tissue (not the empty colour), and without the logged sweep the replay has
  // no preview: the same comparison then fails by far
  cv::Scalar m, sd;
  cv::meanStdDev(live(layout.previewRect()), m, sd);
  EXPECT_GT(sd[0], 20.0);
  const fs::path stripped = dir_ / "no_sweep" / "run.lcm";
  fs::create_directories(stripped.parent_path());
  for (const char* f : {"summary.json", "scene.xml"}) fs::copy_file(dir_ / "cold" / f, stripped.parent_path() / f);
  {
    comm::LogWriter w(stripped.string());
    for (const auto& r : comm::LogReader::readAll((dir_ / "cold" / "run.lcm").string()))
      if (r.channel != comm::ch::kSweepFrame) w.write(r.utime, r.channel, r.data.data(), r.data.size());
  }
  const cv::Mat without = replay(stripped, "replay_no_sweep");
  ASSERT_EQ(without.size(), live.size());
  const double missing = meanDiff(without, live, layout.previewRect());
  std::printf("without SWEEP_FRAME: preview mean |diff| %.3f\n", missing);
  EXPECT_GT(missing, 10.0);
}

}  // namespace
}  // namespace vhmmt::video
