// A run's LCM log (run.lcm, as `vhmmt run` records it) as time-indexed streams for replay.
// Two clocks: `t` is the sender's stamp (msg.utime: when the follower measured / the expert
// sent), `at` is the log stamp (when the message was seen on the logged side: in a teleop log,
// the expert side, so follower streams arrive one delay late). Times in us. A teleop log opens,
// at log time 0, with what the expert holds before teleoperation: the sweep frames it received
// (SWEEP_FRAME) and the patient model (POINT_CLOUD).
#pragma once

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "comm/time.hpp"
#include "controllers/robot_api.hpp"
#include "expert/sweep_volume.hpp"

namespace vhmmt::video {

struct StateSample {
  utime_t t = 0, at = 0;
  ctrl::Vec7 q = ctrl::Vec7::Zero();    ///< joint angles (rad)
  Eigen::Isometry3d sTf = Eigen::Isometry3d::Identity();
  double force_n = 0.0;                 ///< |contact force| (N)
};

struct ImageSample {
  utime_t t = 0, at = 0;
  cv::Mat image;                        ///< US: CV_8UC1; RGB: CV_8UC3 BGR
  Eigen::Isometry3d sTi = Eigen::Isometry3d::Identity();  ///< image plane (US) / camera (RGB) in s
  double spacing_lateral_m = 0.0, spacing_axial_m = 0.0, force_n = 0.0;  ///< US: pixel spacing (m), contact (N)
};

struct GoalSample {
  utime_t t = 0, at = 0;
  Eigen::Isometry3d sTf = Eigen::Isometry3d::Identity();
  int mode = 0;              ///< teleop FSM state (goal_pose_t.mode)
  double force_n = 0.0;      ///< haptic force the expert rendered (N)
};

struct Timeline {
  std::string path;
  std::vector<StateSample> states;   ///< ROBOT_STATE, in log order
  std::vector<ImageSample> us, rgb;  ///< US_FRAME, RGB_FRAME
  std::vector<GoalSample> goals;     ///< GOAL_POSE
  std::vector<expert::PosedImage> sweep;  ///< SWEEP_FRAME (the pre-acquired sweep)
  std::vector<Eigen::Vector3d> cloud;     ///< POINT_CLOUD, all messages (the patient model, s, m)
  utime_t t_begin = 0, t_end = 0;    ///< span of the ROBOT_STATE stamps

  /// Reads every known channel. @throws std::runtime_error naming the file if it cannot be
  /// read or holds no ROBOT_STATE. Damage is counted, and reported in one stderr line: messages
  /// that fail to decode, corrupt regions the reader skipped, the bytes of a cut last event.
  static Timeline load(const std::string& path);
  uint64_t bad_messages = 0;
  uint64_t corrupt_regions = 0, corrupt_bytes = 0, truncated_bytes = 0;

  /// Joint angles at follower time t, linear between the two nearest samples (clamped).
  ctrl::Vec7 qAt(utime_t t) const;
  /// Latest sample seen on the logged side by log time `at` (nullptr if none yet).
  const StateSample* stateSeen(utime_t at) const;
  const ImageSample* imageSeen(const std::vector<ImageSample>& v, utime_t at) const;
  const GoalSample* goalSeen(utime_t at) const;
  /// State sample nearest follower time t.
  const StateSample& stateAt(utime_t t) const;
};

}  // namespace vhmmt::video
