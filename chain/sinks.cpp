#include "chain/sinks.hpp"

#include <cstdio>
#include <filesystem>

#include <opencv2/imgproc.hpp>

#include "chain/lockstep.hpp"
#include "chain/messages.hpp"
#include "comm/channels.hpp"

namespace vhmmt::chain {
namespace fs = std::filesystem;

namespace {
std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}
}  // namespace

LogSink::LogSink(const std::string& path) : log_(path, ".*", &clock_) { log_.attach(bus_); }

ScriptedSinks::ScriptedSinks(const Scenario& s, const std::string& out_dir, const sim::World& world)
    : s_(s), frames_dir_((fs::path(out_dir) / "frames").string()) {
  const OutputSpec& o = s.output;
  const bool log_state = o.state_csv || o.lcm_log;
  // sinks see the state at the end of each period: their first instant is one period in
  auto timer = [](bool on, double hz) { return on && hz > 0 ? RateTimer(hz, fromSeconds(1.0 / hz)) : RateTimer(); };
  t_state_ = timer(log_state, s.rates.state_log_hz);
  t_us_ = timer(o.frames || o.lcm_log, s.rates.ultrasound_hz);
  t_rgbd_ = timer(o.frames, s.rates.rgbd_hz);
  t_video_ = timer(o.video, s.rates.video_hz);
  if (o.frames) fs::create_directories(frames_dir_);
  if (o.state_csv && s.rates.state_log_hz > 0) {
    csv_ = std::make_unique<AtomicFile>((fs::path(out_dir) / "state.csv").string());
    auto& os = csv_->stream();
    os << "time_s";
    for (const char* v : {"q", "dq", "tau"})
      for (int i = 1; i <= 7; ++i) os << "," << v << i;
    os << ",probe_x,probe_y,probe_z,probe_qw,probe_qx,probe_qy,probe_qz,goal_x,goal_y,goal_z,"
          "force_n,force_t,indentation_m,coupled\n";
  }
  if (o.lcm_log) log_ = std::make_unique<LogSink>((fs::path(out_dir) / "run.lcm").string());
  if (t_us_.hz() > 0 || t_video_.hz() > 0) us_ = std::make_unique<sim::UltrasoundSimulator>(world.phantom(), s.ultrasound);
  sim::RgbdCameraConfig cc;
  cc.width = o.camera_width;
  cc.height = o.camera_height;
  cc.noise.seed = s.seed;
  // RGB-D frames (camera opaque, as a depth camera sees the gel) and the scene video (gel
  // translucent so the vessels show)
  if (t_rgbd_.hz() > 0) rgbd_cam_ = std::make_unique<sim::RgbdCamera>(world.model(), cc);
  if (t_video_.hz() > 0) {
    sim::RgbdCameraConfig vc = cc;
    vc.opaque = false;
    video_cam_ = std::make_unique<sim::RgbdCamera>(world.model(), vc);
    expert::RecorderConfig rcfg;
    rcfg.dir = out_dir;
    rcfg.video_name = "video.mp4";
    rcfg.png_every = 0;
    rcfg.fps = s.rates.video_hz;
    video_ = std::make_unique<expert::ConsoleRecorder>(rcfg);
  }
}

void ScriptedSinks::afterControl(utime_t tn, Follower& f, const Eigen::Vector3d& goal_w) {
  if (t_state_.due(tn)) stateRow(tn, f, goal_w);
  const bool us_due = t_us_.due(tn);
  if (us_due) ultrasound(tn, f);
  if (t_rgbd_.due(tn)) rgbd(tn, f);
  if (t_video_.due(tn)) video(tn, f, us_due);
}

void ScriptedSinks::stateRow(utime_t tn, Follower& f, const Eigen::Vector3d& goal_w) {
  const auto& st = f.robot().lastState();
  ++state_rows_;
  if (log_) {
    fillRobotState(rsm_, st, tn, static_cast<int64_t>(state_rows_), 0);
    log_->publish(tn, comm::ch::kRobotState, rsm_);
  }
  if (!csv_) return;
  const sim::World& w = f.world();
  const sim::ContactState& c = w.contact();
  const Eigen::Isometry3d wTu = w.probePose();
  const Eigen::Quaterniond qu(wTu.linear());
  auto& os = csv_->stream();
  os << fmt(toSeconds(tn));
  double qv[7], dqv[7];
  w.q(qv);
  w.dq(dqv);
  for (double v : qv) os << "," << fmt(v);
  for (double v : dqv) os << "," << fmt(v);
  for (int i = 0; i < 7; ++i) os << "," << fmt(st.tau_J_d[i]);
  for (int i = 0; i < 3; ++i) os << "," << fmt(wTu.translation()[i]);
  os << "," << fmt(qu.w()) << "," << fmt(qu.x()) << "," << fmt(qu.y()) << "," << fmt(qu.z());
  for (int i = 0; i < 3; ++i) os << "," << fmt(goal_w[i]);
  os << "," << fmt(c.normal_force_n) << "," << fmt(c.tangential_force_n) << "," << fmt(c.indentation_m) << ","
     << fmt(c.coupled_fraction) << "\n";
}

void ScriptedSinks::ultrasound(utime_t tn, Follower& f) {
  sim::UltrasoundInput in = sim::ultrasoundInputFromWorld(f.world(), sim::frameNoiseSeed(s_.seed, us_frames_));
  in.time_us = tn;
  us_->simulate(in, &us_frame_);
  if (s_.output.frames) sim::saveUltrasoundFrame(framePath(frames_dir_, "us", us_frames_, "png"), us_frame_);
  if (log_) {
    fillUsFrame(usm_, us_frame_, f.sTw() * us_frame_.wTu, tn, static_cast<int64_t>(us_frames_ + 1));
    log_->publish(tn, comm::ch::kUsFrame, usm_);
  }
  ++us_frames_;
}

void ScriptedSinks::rgbd(utime_t tn, Follower& f) {
  rgbd_cam_->capture(f.world().model(), f.world().data(), tn, &rgbd_);
  cv::Mat bgr, depth_mm;
  cv::cvtColor(rgbd_.rgb, bgr, cv::COLOR_RGB2BGR);
  rgbd_.depth.convertTo(depth_mm, CV_16U, 1000.0);  // 16-bit PNG, millimetres, 0 = no return
  expert::writeImageAtomic(framePath(frames_dir_, "rgb", rgbd_frames_, "png"), bgr);
  expert::writeImageAtomic(framePath(frames_dir_, "depth_mm", rgbd_frames_, "png"), depth_mm);
  if (rgbd_frames_ == 0)
    sim::savePly(framePath(frames_dir_, "cloud_r", 0, "ply"), sim::depthToPointCloud(rgbd_.depth, rgbd_.intrinsics, 1), {}, true);
  ++rgbd_frames_;
}

void ScriptedSinks::video(utime_t tn, Follower& f, bool us_fresh) {
  // the follower scene beside the live B-mode image, with a status line
  sim::World& w = f.world();
  video_cam_->capture(w.model(), w.data(), tn, &vframe_, true, false);
  if (!us_fresh) us_->simulate(sim::ultrasoundInputFromWorld(w, sim::frameNoiseSeed(s_.seed, static_cast<uint64_t>(tn))), &us_frame_);
  const int H = 2 * s_.output.camera_height;
  cv::Mat scene, usimg, usbgr, canvas;
  cv::resize(vframe_.rgb, scene, cv::Size(2 * s_.output.camera_width, H));
  cv::cvtColor(scene, scene, cv::COLOR_RGB2BGR);
  cv::resize(us_frame_.image, usimg, cv::Size(H * us_frame_.image.cols / us_frame_.image.rows, H));
  cv::cvtColor(usimg, usbgr, cv::COLOR_GRAY2BGR);
  cv::hconcat(scene, usbgr, canvas);
  const sim::ContactState& c = w.contact();
  char text[160];
  std::snprintf(text, sizeof(text), "t %.2f s   force %.1f N   indentation %.1f mm   %s", toSeconds(tn),
                c.normal_force_n, c.indentation_m * 1e3, s_.controller.c_str());
  cv::rectangle(canvas, cv::Rect(0, 0, canvas.cols, 26), cv::Scalar(0, 0, 0), cv::FILLED);
  cv::putText(canvas, text, cv::Point(8, 18), cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  if (canvas.cols % 2) cv::copyMakeBorder(canvas, canvas, 0, 0, 0, 1, cv::BORDER_CONSTANT);
  video_->write(canvas);
}

void ScriptedSinks::close() {
  if (csv_) csv_->commit();
  if (video_) video_->close();
  if (log_) {
    log_events_ = log_->events();
    log_->close();
  }
}

}  // namespace vhmmt::chain
