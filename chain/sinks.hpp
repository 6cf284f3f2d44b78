// Recording sinks: everything a run writes besides its summary. Each output is switched by the
// scenario's `output:` section and rendered only when written (a headless run with every output
// off renders nothing and writes only summary.json).
//   ScriptedSinks: state.csv, frames/ (B-mode PNG + JSON, RGB, 16-bit depth, PLY), video.mp4,
//                  run.lcm (ROBOT_STATE, US_FRAME) of a scripted follower run.
#pragma once

#include <Eigen/Geometry>
#include <memory>
#include <string>

#include "chain/follower.hpp"
#include "chain/output.hpp"
#include "chain/scheduler.hpp"
#include "comm/lcm_log.hpp"
#include "comm/transport.hpp"
#include "expert/console.hpp"
#include "sim/rgbd_camera.hpp"
#include "sim/ultrasound.hpp"
#include "vhmmt_msgs/robot_state_t.hpp"
#include "vhmmt_msgs/us_frame_t.hpp"

namespace vhmmt::chain {

/// An LCM log of messages published on a private memq:// bus, stamped with the simulated clock.
class LogSink {
 public:
  explicit LogSink(const std::string& path);
  template <class T>
  void publish(utime_t t, const std::string& channel, const T& msg) {
    clock_.set(t);
    bus_.publish(channel, msg);
    while (bus_.handleTimeout(0) > 0) {
    }
  }
  uint64_t events() const { return log_.events(); }
  void close() { log_.close(); }

 private:
  SimClock clock_;
  comm::Transport bus_{"memq://"};
  comm::LogRecorder log_;
};

class ScriptedSinks {
 public:
  ScriptedSinks(const Scenario& s, const std::string& out_dir, const sim::World& world);
  /// After the control period ending at `tn`: writes whatever is due.
  void afterControl(utime_t tn, Follower& f, const Eigen::Vector3d& goal_w);
  void close();
  uint64_t ultrasoundFrames() const { return us_frames_; }
  uint64_t rgbdFrames() const { return rgbd_frames_; }
  uint64_t lcmEvents() const { return log_events_; }

 private:
  void stateRow(utime_t tn, Follower& f, const Eigen::Vector3d& goal_w);
  void ultrasound(utime_t tn, Follower& f);
  void rgbd(utime_t tn, Follower& f);
  void video(utime_t tn, Follower& f, bool us_fresh);

  const Scenario& s_;
  std::string frames_dir_;
  std::unique_ptr<AtomicFile> csv_;
  std::unique_ptr<LogSink> log_;
  std::unique_ptr<sim::UltrasoundSimulator> us_;
  sim::UltrasoundFrame us_frame_;
  std::unique_ptr<sim::RgbdCamera> rgbd_cam_, video_cam_;
  std::unique_ptr<expert::ConsoleRecorder> video_;
  sim::RgbdFrame rgbd_, vframe_;
  RateTimer t_state_, t_us_, t_rgbd_, t_video_;
  vhmmt_msgs::robot_state_t rsm_;
  vhmmt_msgs::us_frame_t usm_;
  uint64_t us_frames_ = 0, rgbd_frames_ = 0, state_rows_ = 0, log_events_ = 0;
};

}  // namespace vhmmt::chain
