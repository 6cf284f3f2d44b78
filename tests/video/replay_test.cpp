// vhmmt::video: a frame replayed from a run's LCM log (joint angles only, no simulation)
// matches the frame the run rendered live through the same camera; the MP4 is H.264 with the
// requested size and frame count (ffprobe); timeline interpolation; bad specs and times are
// refused, an end past the log clamped; equal labels made distinct; no mode badge for lockstep.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "comm/config.hpp"
#include "chain/lockstep.hpp"
#include "sim/phantom.hpp"
#include "video/compose.hpp"
#include "video/timeline.hpp"

namespace vhmmt::video {
namespace {
namespace fs = std::filesystem;

std::string shell(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[256];
  while (std::fgets(buf, sizeof(buf), p)) out += buf;
  pclose(p);
  return out;
}

class Replay : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("vhmmt_video_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    const fs::path scen = dir_ / "live.yaml";
    std::FILE* f = std::fopen(scen.c_str(), "w");
    std::fputs(
        "name: live\nduration_s: 2.0\nseed: 1\n"
        "rates: {state_log_hz: 100, ultrasound_hz: 10, rgbd_hz: 2, video_hz: 0}\n"
        "goal:\n  waypoints:\n"
        "    - {t: 0.0, xyz: [-0.045, 0.010, 0.060], rpy: [0, 0, 1.5708]}\n"
        "    - {t: 2.0, xyz: [0.020, 0.010, 0.005], rpy: [0, 0, 1.2]}\n"
        "output: {frames: true, video: false, lcm_log: true}\n",
        f);
    std::fclose(f);
    chain::runLockstep(chain::loadScenario(scen.string()), (dir_ / "run").string());
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static Source runSource() {
    Source s;
    s.log_path = (dir_ / "run" / "run.lcm").string();
    return s;
  }
  static fs::path dir_;
};
fs::path Replay::dir_;

TEST_F(Replay, ReplayedFrameMatchesTheLiveRenderedOne) {
  VideoSpec spec;
  spec.width = 320;
  spec.height = 240;
  spec.encoder.fps = 10;
  spec.camera = "rgbd";  // the scene's RGB-D camera, through which the run rendered frames/rgb_*.png
  spec.overlay = spec.progress_bar = false;
  spec.png_at_s = {1.0};
  spec.png_dir = dir_.string();
  const VideoStats st = renderVideo({runSource()}, spec, (dir_ / "replay.mp4").string());
  ASSERT_EQ(st.pngs.size(), 1u);
  // frames/rgb_K.png is the live render at (K + 1) * 0.5 s (rgbd_hz 2, first capture after one period)
  const cv::Mat replayed = cv::imread(st.pngs[0]), live = cv::imread((dir_ / "run/frames/rgb_000001.png").string());
  ASSERT_FALSE(replayed.empty());
  ASSERT_EQ(replayed.size(), live.size());
  cv::Mat diff;
  cv::absdiff(replayed, live, diff);
  const double mean = cv::mean(diff.reshape(1))[0];
  std::printf("replayed vs live frame at 1.0 s: mean |diff| %.3f grey levels\n", mean);
  EXPECT_LT(mean, 0.5);
  // and it is not trivially equal to any frame: the arm moved between 0.5 s and 1.0 s
  const cv::Mat earlier = cv::imread((dir_ / "run/frames/rgb_000000.png").string());
  cv::absdiff(replayed, earlier, diff);
  EXPECT_GT(cv::mean(diff.reshape(1))[0], 4 * mean + 0.05);

  const std::string probe = shell("ffprobe -v error -select_streams v:0 -count_frames -show_entries "
                                  "stream=codec_name,width,height,pix_fmt,nb_read_frames -of csv=p=0 '" +
                                  (dir_ / "replay.mp4").string() + "'");
  EXPECT_EQ(probe, "h264,320,240,yuv420p,21\n") << probe;  // 0.0 .. 2.0 s at 10 fps
  EXPECT_EQ(st.frames, 21);
}

TEST_F(Replay, TimelineInterpolatesLoggedJointAngles) {
  const Timeline tl = Timeline::load((dir_ / "run" / "run.lcm").string());
  ASSERT_GE(tl.states.size(), 150u);
  EXPECT_EQ(tl.us.size(), 20u);
  const auto& a = tl.states[50];
  const auto& b = tl.states[51];
  const ctrl::Vec7 mid = tl.qAt((a.t + b.t) / 2);
  EXPECT_LT((mid - 0.5 * (a.q + b.q)).norm(), 1e-12);
  EXPECT_EQ(tl.qAt(a.t), a.q);
  EXPECT_EQ(tl.qAt(-1000000), tl.states.front().q);  // clamped
  EXPECT_EQ(tl.stateSeen(a.at)->t, a.t);
  EXPECT_EQ(tl.stateSeen(tl.states.front().at - 1), nullptr);
}

TEST_F(Replay, BadSpecsAreRefused) {
  VideoSpec spec;
  spec.width = 2560;
  const std::vector<Source> one{runSource()};
  EXPECT_THROW(renderVideo(one, spec, (dir_ / "x.mp4").string()), ConfigError);
  spec.width = 640;
  spec.layout = Layout::kSideBySide;
  EXPECT_THROW(renderVideo(one, spec, (dir_ / "x.mp4").string()), ConfigError);
  EXPECT_THROW(parseLayout("mosaic"), ConfigError);
  const Eigen::Vector3d top(0.5, 0.0, 0.06);
  EXPECT_THROW(CameraPath::parse("0:overview,0:side", top), ConfigError);
  EXPECT_THROW(CameraPath::parse("0:overview,x", top), ConfigError);
  EXPECT_THROW(cameraPreset("fisheye", top), ConfigError);
  EXPECT_THROW(Timeline::load((dir_ / "live.yaml").string()), std::runtime_error);
  EXPECT_FALSE(fs::exists(dir_ / "x.mp4"));
}

// D12/D13: every frame lies inside the log (a --to past its end is clamped to it), bad times are
// refused before anything is written, a PNG is the frame nearest its time and named by that frame
VideoSpec smallSpec() {
  VideoSpec spec;
  spec.width = 320;
  spec.height = 180;
  spec.encoder.fps = 5;
  return spec;
}

TEST_F(Replay, AnEndPastTheLogIsClampedToItAndPngsAreNamedByTheFrameDrawn) {
  VideoSpec spec = smallSpec();
  spec.t_end_s = 100.0;  // the log ends at 2 s
  spec.png_at_s = {0.5};  // halfway between the frames at 0.4 and 0.6 s: the later one
  spec.png_dir = dir_.string();
  const VideoStats st = renderVideo({runSource()}, spec, (dir_ / "long.mp4").string());
  EXPECT_EQ(st.frames, 11);  // 0.0 .. 2.0 s at 5 fps, not 0 .. 100 s
  EXPECT_NEAR(st.t_end_s, 2.0, 1e-9);
  const std::string probe = shell("ffprobe -v error -select_streams v:0 -count_frames -show_entries "
                                  "stream=nb_read_frames -of csv=p=0 '" + (dir_ / "long.mp4").string() + "'");
  EXPECT_EQ(probe, "11\n") << probe;
  ASSERT_EQ(st.pngs.size(), 1u);
  EXPECT_EQ(fs::path(st.pngs[0]).filename(), "long_frame_0.600.png");
}

TEST_F(Replay, NegativeInvertedOrOutsideTimesAreRefusedNamingTheOption) {
  auto refusal = [](VideoSpec spec) {
    try {
      renderVideo({runSource()}, spec, (dir_ / "bad.mp4").string());
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  VideoSpec spec = smallSpec();
  spec.t_end_s = -1.0;
  EXPECT_NE(refusal(spec).find("option --to: -1.000 s is negative"), std::string::npos) << refusal(spec);
  spec = smallSpec();
  spec.t_start_s = -0.5;
  EXPECT_NE(refusal(spec).find("option --from"), std::string::npos) << refusal(spec);
  spec = smallSpec();
  spec.t_start_s = 1.5;
  spec.t_end_s = 1.0;
  EXPECT_NE(refusal(spec).find("options --from/--to: empty window"), std::string::npos) << refusal(spec);
  spec = smallSpec();
  spec.t_start_s = 3.0;
  EXPECT_NE(refusal(spec).find("option --from: 3.000 s is not before the end of the log"), std::string::npos);
  for (double t : {-1.0, 99.0}) {
    spec = smallSpec();
    spec.png_at_s = {t};
    EXPECT_NE(refusal(spec).find("option --png-at: " + std::string(t < 0 ? "-1.000" : "99.000") + " s"),
              std::string::npos) << refusal(spec);
  }
  EXPECT_NE(refusal(spec).find("(the log spans [0.0"), std::string::npos) << refusal(spec);
  EXPECT_NE(refusal(spec).find(", 2.000] s)"), std::string::npos) << refusal(spec);
  EXPECT_FALSE(fs::exists(dir_ / "bad.mp4"));
}

// D14: two runs with the same label (two scenario files of one name, or one log twice) are told apart
TEST(DistinctLabels, EqualLabelsGetTheRunFolderOrThePosition) {
  using V = std::vector<std::string>;
  EXPECT_EQ(distinctLabels({"a", "b"}, {"x/run.lcm", "x/run.lcm"}), (V{"a", "b"}));
  EXPECT_EQ(distinctLabels({"r", "r"}, {"o/run_x/run.lcm", "o/run_x_2/run.lcm"}), (V{"r (run_x)", "r (run_x_2)"}));
  EXPECT_EQ(distinctLabels({"r", "r"}, {"o/run_x/run.lcm", "o/run_x/run.lcm"}), (V{"r (#1)", "r (#2)"}));
  EXPECT_EQ(distinctLabels({"", ""}, {"a/run.lcm", "b/run.lcm"}), (V{"a", "b"}));
  EXPECT_EQ(distinctLabels({"solo"}, {"a/run.lcm"}), (V{"solo"}));
}

TEST_F(Replay, ASideBySideOfOneLogTwiceLabelsItsHalvesDistinctly) {
  VideoSpec spec = smallSpec();
  spec.width = 640;
  spec.layout = Layout::kSideBySide;
  spec.panel = "scene";
  spec.t_end_s = 0.4;
  const VideoStats st = renderVideo({runSource(), runSource()}, spec, (dir_ / "twice.mp4").string());
  ASSERT_EQ(st.labels.size(), 2u);
  EXPECT_EQ(st.labels[0], "live (#1)");
  EXPECT_EQ(st.labels[1], "live (#2)");
}

// D18: a lockstep run has no teleop mode, so its replayed console shows no MMT/VH-MMT badge
TEST_F(Replay, ALockstepConsoleShowsNoModeBadge) {
  VideoSpec spec = smallSpec();
  spec.layout = Layout::kConsole;
  spec.t_end_s = 1.0;
  spec.png_at_s = {1.0};
  spec.png_dir = dir_.string();
  spec.progress_bar = false;
  const VideoStats st = renderVideo({runSource()}, spec, (dir_ / "console.mp4").string());
  ASSERT_EQ(st.pngs.size(), 1u);
  const cv::Mat3b img = cv::imread(st.pngs[0]);
  ASSERT_FALSE(img.empty());
  int badge = 0;  // the VH-MMT badge's green (BGR 60, 140, 40) or the MMT blue (40, 90, 170)
  for (int y = 0; y < 24; ++y)
    for (int x = 0; x < 110; ++x) {
      const cv::Vec3b p = img(y, x);
      badge += (std::abs(p[0] - 60) < 8 && std::abs(p[1] - 140) < 8 && std::abs(p[2] - 40) < 8) ||
               (std::abs(p[0] - 40) < 8 && std::abs(p[1] - 90) < 8 && std::abs(p[2] - 170) < 8);
    }
  EXPECT_EQ(badge, 0);
}

// the probe preset looks at the phantom of the run's scene, wherever the phantom file puts it
TEST_F(Replay, TheProbeCameraLooksAtTheScenesPhantom) {
  const SceneView view((dir_ / "run" / "scene.xml").string(), 320, 240);
  const auto top = view.phantomTop();
  ASSERT_TRUE(top.has_value());
  const sim::PhantomSpec ph = sim::PhantomSpec::load("models/phantom/branched_vessel.yaml");
  EXPECT_LT((*top - ph.wTp.translation()).norm(), 1e-9);
  const Eigen::Vector3d elsewhere(0.3, -0.2, 0.1);
  EXPECT_EQ(cameraPreset("probe", elsewhere).lookat_w, elsewhere);
  EXPECT_EQ(CameraPath::parse("0:probe,1:side", elsewhere).at(0).lookat_w, elsewhere);
}

TEST(CameraPathTest, MovesBetweenKeyFrames) {
  const Eigen::Vector3d top(0.5, 0.0, 0.06);
  const CameraPath p = CameraPath::parse("0:overview,10:side", top);
  const CameraPose a = cameraPreset("overview", top), b = cameraPreset("side", top);
  EXPECT_DOUBLE_EQ(p.at(-1).azimuth_deg, a.azimuth_deg);
  EXPECT_DOUBLE_EQ(p.at(5).azimuth_deg, 0.5 * (a.azimuth_deg + b.azimuth_deg));
  EXPECT_DOUBLE_EQ(p.at(20).distance_m, b.distance_m);
}

}  // namespace
}  // namespace vhmmt::video
