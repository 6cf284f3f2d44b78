// Expert console composition (panels, MMT cover, empty-region marking, guides, 3D projection)
// and the recorder (PNG every k-th frame, MP4 verified with ffprobe, atomic writes).
#include "expert/console.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include <cstdio>
#include <filesystem>
#include <memory>

using namespace vhmmt::expert;

namespace {

int countColour(const cv::Mat3b& img, const cv::Rect& r, const cv::Vec3b& c, int tol = 0) {
  int n = 0;
  for (int y = r.y; y < r.y + r.height; ++y)
    for (int x = r.x; x < r.x + r.width; ++x) {
      const cv::Vec3b p = img(y, x);
      if (std::abs(p[0] - c[0]) <= tol && std::abs(p[1] - c[1]) <= tol && std::abs(p[2] - c[2]) <= tol) ++n;
    }
  return n;
}

std::string run(const std::string& cmd) {
  std::string out;
  std::unique_ptr<FILE, int (*)(FILE*)> p(popen(cmd.c_str(), "r"), pclose);
  if (!p) return out;
  char buf[256];
  while (fgets(buf, sizeof(buf), p.get())) out += buf;
  return out;
}

struct Scene {
  cv::Mat1b preview = cv::Mat1b(384, 256, uchar(255));
  cv::Mat1b mask = cv::Mat1b(384, 256, uchar(255));
  cv::Mat1b live = cv::Mat1b(384, 256, uchar(128));
  cv::Mat3b rgb = cv::Mat3b(240, 320, cv::Vec3b(0, 200, 0));
  std::vector<Eigen::Vector3d> cloud;
  Scene() {
    mask(cv::Rect(0, 0, 128, 384)).setTo(0);  // left half not swept
    preview.setTo(0, mask == 0);
    for (int i = 0; i < 2000; ++i) cloud.emplace_back(0.45 + 0.0001 * (i % 100), -0.05 + 0.001 * (i / 100), 0.1);
  }
  ConsoleInput input(ConsoleMode mode) const {
    ConsoleInput in;
    in.mode = mode;
    in.time_s = 12.5;
    in.delay_e2f_s = in.delay_f2e_s = 0.5;
    in.force_n = 4.2;
    in.state = "TELEOP";
    in.preview = &preview;
    in.preview_mask = &mask;
    in.preview_coverage = 0.5;
    in.live_us = &live;
    in.rgb = &rgb;
    in.points_s = &cloud;
    in.robot_commanded_s = {{0, 0, 0}, {0, 0, 0.333}, {0.3, 0, 0.6}, {0.5, 0, 0.3}};
    in.has_probe = true;
    Eigen::Isometry3d sTu = Eigen::Isometry3d::Identity();
    sTu.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();
    sTu.translation() = Eigen::Vector3d(0.5, 0, 0.15);
    in.probe_sTu = sTu;
    return in;
  }
};

}  // namespace

TEST(Console, ComposesAllPanelsAtTheConfiguredSize) {
  ConsoleConfig cfg;
  cfg.width = 960;
  cfg.height = 540;
  ExpertConsole console(cfg);
  Scene s;
  const cv::Mat3b& img = console.compose(s.input(ConsoleMode::kVHMMT));
  EXPECT_EQ(img.cols, 960);
  EXPECT_EQ(img.rows, 540);
  const cv::Rect all(0, 0, 960, 540);
  for (const cv::Rect& r : {console.previewRect(), console.liveRect(), console.rgbRect(), console.viewRect()}) {
    EXPECT_EQ((r & all), r);
    EXPECT_GT(r.area(), 0);
  }
  // RGB stream appears in its panel
  EXPECT_GT(countColour(img, console.rgbRect(), cv::Vec3b(0, 200, 0)), console.rgbRect().area() / 3);
  ConsoleConfig tiny;
  tiny.width = tiny.height = 100;
  EXPECT_THROW(ExpertConsole{tiny}, std::invalid_argument);
}

/// Bounding box of the largest bright blob (the vessel; not the panel's title text).
cv::Rect largestBright(const cv::Mat3b& panel) {
  cv::Mat1b grey, bright;
  cv::cvtColor(panel, grey, cv::COLOR_BGR2GRAY);
  cv::threshold(grey, bright, 200, 255, cv::THRESH_BINARY);
  std::vector<std::vector<cv::Point>> cs;
  cv::findContours(bright, cs, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  cv::Rect best;
  for (const auto& c : cs)
    if (cv::boundingRect(c).area() > best.area()) best = cv::boundingRect(c);
  return best;
}

TEST(Console, UltrasoundIsDrawnAtItsTrueAspect) {
  // a circular vessel of radius 4 mm in a 256 x 384 image of 0.148 x 0.130 mm pixels: an
  // ellipse in pixels, a circle on the screen (within 2 %)
  Scene sc;
  const double dx = 0.038 / 256, dz = 0.050 / 384, r = 0.004;
  sc.live.setTo(40);
  cv::ellipse(sc.live, cv::Point(128, 192), cv::Size(int(std::lround(r / dx)), int(std::lround(r / dz))), 0, 0, 360,
              cv::Scalar(250), cv::FILLED);
  ConsoleInput in = sc.input(ConsoleMode::kVHMMT);
  in.us_spacing_lateral_m = dx;
  in.us_spacing_axial_m = dz;
  ConsoleConfig cfg;
  cfg.draw_centre_guides = false;
  ExpertConsole con(cfg);
  const cv::Rect bb = largestBright(con.compose(in)(con.liveRect()));
  ASSERT_GT(bb.width, 20);
  const double aspect = double(bb.height) / bb.width;
  std::printf("vessel on screen: %d x %d px, aspect %.3f\n", bb.width, bb.height, aspect);
  EXPECT_NEAR(aspect, 1.0, 0.02);
  // square pixels (the old drawing) would make it 14 % too tall
  in.us_spacing_axial_m = 0.0;
  const cv::Rect sq = largestBright(con.compose(in)(con.liveRect()));
  EXPECT_GT(double(sq.height) / sq.width, 1.1);
}

TEST(Console, PreviewIsCoveredInConventionalMmt) {
  ExpertConsole console;
  Scene s;
  const cv::Vec3b white(255, 255, 255);
  const int shown = countColour(console.compose(s.input(ConsoleMode::kVHMMT)), console.previewRect(), white);
  const int hidden = countColour(console.compose(s.input(ConsoleMode::kMMT)), console.previewRect(), white);
  EXPECT_GT(shown, 20000);  // the white preview's covered half, scaled up
  EXPECT_EQ(hidden, 0);
}

TEST(Console, EmptyPreviewPixelsAreMarkedDistinctly) {
  ConsoleConfig cfg;
  ExpertConsole console(cfg);
  Scene s;
  const cv::Mat3b& img = console.compose(s.input(ConsoleMode::kVHMMT));
  const cv::Rect p = console.previewRect();
  const cv::Rect left(p.x, p.y + 40, p.width / 2 - 20, p.height - 80);
  const cv::Rect right(p.x + p.width / 2 + 20, p.y + 40, p.width / 2 - 40, p.height - 80);
  auto colour = [](const cv::Scalar& c) { return cv::Vec3b(uchar(c[0]), uchar(c[1]), uchar(c[2])); };
  const int empty_left = countColour(img, left, colour(cfg.empty_colour)) + countColour(img, left, colour(cfg.hatch_colour));
  const int empty_right = countColour(img, right, colour(cfg.empty_colour)) + countColour(img, right, colour(cfg.hatch_colour));
  EXPECT_GT(empty_left, left.area() / 2);
  EXPECT_EQ(empty_right, 0);
  EXPECT_GT(countColour(img, left, colour(cfg.hatch_colour)), 100);  // hatched
}

TEST(Console, RedCentringGuidesOnBothUltrasoundPanels) {
  ExpertConsole console;
  Scene s;
  s.mask.setTo(255);
  const cv::Mat3b& img = console.compose(s.input(ConsoleMode::kVHMMT));
  const cv::Vec3b red(0, 0, 255);
  EXPECT_GT(countColour(img, console.liveRect(), red), 2 * 500);
  EXPECT_GT(countColour(img, console.previewRect(), red), 2 * 500);
  ConsoleConfig off;
  off.draw_centre_guides = false;
  ExpertConsole plain(off);
  EXPECT_EQ(countColour(plain.compose(s.input(ConsoleMode::kVHMMT)), plain.liveRect(), red), 0);
}

TEST(Console, ProjectsTheCameraTargetToThe3dPanelCentre) {
  ConsoleConfig cfg;
  ExpertConsole console(cfg);
  Scene s;
  console.compose(s.input(ConsoleMode::kVHMMT));
  cv::Point2f px;
  ASSERT_TRUE(console.project(cfg.camera.target_s, &px));
  const cv::Rect v = console.viewRect();
  EXPECT_NEAR(px.x, v.x + v.width / 2.0, 1.0);
  EXPECT_NEAR(px.y, v.y + 22 + (v.height - 22) / 2.0, 1.0);
  // higher points appear higher in the image (s.z is up)
  cv::Point2f up;
  ASSERT_TRUE(console.project(cfg.camera.target_s + Eigen::Vector3d(0, 0, 0.1), &up));
  EXPECT_LT(up.y, px.y - 5);
  // behind the camera
  EXPECT_FALSE(console.project(2 * cfg.camera.eye_s - cfg.camera.target_s, &px));
}

TEST(ConsoleRecorder, WritesPngsEveryKthFrameAndAValidMp4) {
  const std::string dir = (std::filesystem::temp_directory_path() / "vhmmt_console_rec").string();
  std::filesystem::remove_all(dir);
  RecorderConfig rc;
  rc.dir = dir;
  rc.png_every = 4;
  rc.fps = 30;
  ConsoleConfig cfg;
  cfg.width = 640;
  cfg.height = 360;
  ExpertConsole console(cfg);
  Scene s;
  {
    ConsoleRecorder rec(rc);
    for (int i = 0; i < 10; ++i) {
      ConsoleInput in = s.input(i % 2 ? ConsoleMode::kMMT : ConsoleMode::kVHMMT);
      in.time_s = i / 30.0;
      rec.write(console.compose(in));
    }
    EXPECT_EQ(rec.frames(), 10);
    EXPECT_FALSE(std::filesystem::exists(rec.videoPath()));  // appears only when finalised
    rec.close();
    EXPECT_TRUE(std::filesystem::exists(rec.videoPath()));
    EXPECT_FALSE(rec.fourccUsed().empty());
    EXPECT_THROW(rec.write(console.compose(s.input(ConsoleMode::kMMT))), std::runtime_error);
  }
  for (int k : {0, 4, 8}) {
    char name[64];
    std::snprintf(name, sizeof(name), "console_%06d.png", k);
    EXPECT_TRUE(std::filesystem::exists(std::filesystem::path(dir) / name)) << name;
  }
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    ++files;
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << e.path();
  }
  EXPECT_EQ(files, 4);  // 3 PNGs + the video
  if (run("command -v ffprobe").empty()) GTEST_SKIP() << "ffprobe not installed";
  const std::string probe = run("ffprobe -v error -count_frames -select_streams v:0 -show_entries "
                                "stream=codec_name,width,height,nb_read_frames -of csv=p=0 " +
                                dir + "/console.mp4");
  std::printf("ffprobe: %s", probe.c_str());
  EXPECT_NE(probe.find("640,360,10"), std::string::npos) << probe;
}

TEST(ConsoleRecorder, RejectsSizeChangesAndBadDirectories) {
  const std::string dir = (std::filesystem::temp_directory_path() / "vhmmt_console_rec2").string();
  RecorderConfig rc;
  rc.dir = dir;
  rc.video_name = "";
  rc.png_every = 0;
  ConsoleRecorder rec(rc);
  rec.write(cv::Mat3b(100, 200, cv::Vec3b(1, 2, 3)));
  EXPECT_THROW(rec.write(cv::Mat3b(101, 200)), std::runtime_error);
  EXPECT_THROW(rec.write(cv::Mat1b(100, 200)), std::runtime_error);
  RecorderConfig bad;
  bad.dir = "/proc/vhmmt_no_such_dir";
  EXPECT_THROW(ConsoleRecorder{bad}, std::runtime_error);
}
