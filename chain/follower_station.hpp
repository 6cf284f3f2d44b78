// FollowerStation: the patient side as one part with LCM ports, the same in lockstep (a
// memq:// side of comm::LockstepLink on the simulated clock) and in real time (udpm).
//   In:  GOAL_POSE (validated: fresh, finite, in the workspace, no jump; counted by reason).
//   Out: ROBOT_STATE (goal_seq = the last goal handed to the controller), US_FRAME, RGB_FRAME,
//        SWEEP_FRAME (during the autonomous sweep).
// A sensor renders only when its stream is on (rate > 0).
#pragma once

#include <map>
#include <memory>
#include <string>

#include "chain/follower.hpp"
#include "chain/scheduler.hpp"
#include "chain/summary.hpp"
#include "comm/transport.hpp"
#include "comm/validate.hpp"
#include "sim/rgbd_camera.hpp"
#include "sim/ultrasound.hpp"
#include "vhmmt_msgs/goal_pose_t.hpp"
#include "vhmmt_msgs/rgb_frame_t.hpp"
#include "vhmmt_msgs/robot_state_t.hpp"
#include "vhmmt_msgs/sweep_frame_t.hpp"
#include "vhmmt_msgs/us_frame_t.hpp"

namespace vhmmt::chain {

struct FollowerStationConfig {
  FollowerStreams streams;
  comm::FreshnessLimits goal_freshness;  ///< from freshness(LinkSpec)
  int camera_width = 320, camera_height = 240;
  sim::UltrasoundConfig ultrasound;  ///< the live B-mode model (Scenario::ultrasound)
  uint64_t seed = 1;
  double hold_goal_hz = 100.0;  ///< before the first goal: the hold goal is re-issued at this rate
  Eigen::Isometry3d sTr_published = Eigen::Isometry3d::Identity();  ///< RGB_FRAME.sTr as calibrated
};

/// The station's configuration as a teleop scenario gives it (streams, link freshness, camera,
/// the calibrated sTr it publishes with RGB frames).
FollowerStationConfig followerStationConfig(const Scenario& s, const Eigen::Isometry3d& sTr_calibrated);

class FollowerStation {
 public:
  /// The rig and the bus must outlive the station.
  FollowerStation(Follower& rig, comm::Transport& bus, const Clock& clock, const FollowerStationConfig& cfg);
  /// One control period starting at `now` (station clock; goals that arrived are already handed
  /// over by the bus handler), then the streams due at the end of the period, stamped with the
  /// station clock (`now` + period). False if the robot stopped.
  bool step(utime_t now);
  /// The two halves of step(), for a lockstep loop that advances the link's clock to the end of
  /// the period before the streams leave (so they are sent when they are stamped, and arrive
  /// exactly the link's delay later): the control period, then publishStreams(now + period()).
  bool stepControl(utime_t now);
  void publishStreams(utime_t t) { streams_.tick(t); }
  utime_t period() const { return period_us_; }
  /// Holds the current flange pose until the first goal arrives (called before teleoperation).
  void holdCurrentPose();
  Follower& rig() { return rig_; }
  /// Benchmarks: CPU time of physics + control and of each stream (ROBOT_STATE, US_FRAME,
  /// RGB_FRAME: sensor rendering and message encoding) goes to `p` (null: off).
  void setProfile(CpuProfile* p) {
    prof_ = p;
    streams_.setProfile(p);
  }
  FollowerFigures figures() const;
  const comm::GoalValidator& goalValidator() const { return gv_; }
  bool hasGoal() const { return has_goal_; }
  const AgeStats& goalAge() const { return goal_age_; }  ///< accepted goals, as received
 private:
  void accumulate();  ///< contact metrics each control cycle
  void onGoal(const vhmmt_msgs::goal_pose_t& g, utime_t now);
  void publishState(utime_t tn);
  void publishUs(utime_t tn);
  void publishRgb(utime_t tn);

  Follower& rig_;
  comm::Transport& bus_;
  const Clock& clock_;
  FollowerStationConfig cfg_;
  RateTimer hold_timer_;
  utime_t period_us_;
  comm::GoalValidator gv_;
  std::unique_ptr<sim::UltrasoundSimulator> us_;
  std::unique_ptr<sim::RgbdCamera> cam_;
  sim::UltrasoundFrame usf_;
  sim::RgbdFrame rgbd_;
  Scheduler streams_;
  CpuProfile* prof_ = nullptr;
  int64_t state_seq_ = 0, us_seq_ = 0, rgb_seq_ = 0;
  bool has_goal_ = false;
  Eigen::Isometry3d hold_sTf_ = Eigen::Isometry3d::Identity();
  FollowerFigures fig_;
  AgeStats goal_age_;
  vhmmt_msgs::robot_state_t rsm_;
  vhmmt_msgs::us_frame_t usm_;
  vhmmt_msgs::rgb_frame_t rgbm_;
};

}  // namespace vhmmt::chain
