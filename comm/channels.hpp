// The channel table: every LCM channel of the testbed, its type, nominal rate and direction.
// docs/channels.md is the prose version; keep them together.
#pragma once

#include <string>
#include <vector>

namespace vhmmt::comm {

enum class Direction { E2F, F2E, ExpertLocal, FollowerLocal, Any };

struct ChannelInfo {
  const char* name;
  const char* type;  ///< lcm type in package vhmmt_msgs
  const char* rate;
  Direction dir;
};

namespace ch {
inline constexpr const char* kGoalPose = "GOAL_POSE";
inline constexpr const char* kControlCmd = "CONTROL_CMD";
inline constexpr const char* kExpertEvent = "SM_EVENT_EXPERT";
inline constexpr const char* kRobotState = "ROBOT_STATE";
inline constexpr const char* kUsFrame = "US_FRAME";
inline constexpr const char* kRgbFrame = "RGB_FRAME";
inline constexpr const char* kDepthFrame = "DEPTH_FRAME";
inline constexpr const char* kPointCloud = "POINT_CLOUD";
inline constexpr const char* kContactForce = "CONTACT_FORCE";
inline constexpr const char* kFollowerEvent = "SM_EVENT_FOLLOWER";
inline constexpr const char* kSweepFrame = "SWEEP_FRAME";
inline constexpr const char* kHapticState = "HAPTIC_STATE";
inline constexpr const char* kHapticForce = "HAPTIC_FORCE";
inline constexpr const char* kLinkStats = "LINK_STATS";
}  // namespace ch
using namespace ch;  // comm::kGoalPose works too

inline const std::vector<ChannelInfo>& channelTable() {
  static const std::vector<ChannelInfo> t = {
      {ch::kGoalPose, "goal_pose_t", "100-500 Hz", Direction::E2F},
      {ch::kControlCmd, "control_cmd_t", "on event", Direction::E2F},
      {ch::kExpertEvent, "sm_event_t", "on change", Direction::E2F},
      {ch::kRobotState, "robot_state_t", "100-1000 Hz", Direction::F2E},
      {ch::kUsFrame, "us_frame_t", "30 Hz", Direction::F2E},
      {ch::kRgbFrame, "rgb_frame_t", "15 Hz", Direction::F2E},
      {ch::kDepthFrame, "depth_frame_t", "5-15 Hz", Direction::F2E},
      {ch::kPointCloud, "point_cloud_t", "1-5 Hz", Direction::F2E},
      {ch::kContactForce, "contact_force_t", "100-1000 Hz", Direction::F2E},
      {ch::kFollowerEvent, "sm_event_t", "on change", Direction::F2E},
      {ch::kSweepFrame, "sweep_frame_t", "30 Hz during the sweep", Direction::F2E},
      {ch::kHapticState, "haptic_device_state_t", "1 kHz", Direction::ExpertLocal},
      {ch::kHapticForce, "haptic_force_t", "1 kHz", Direction::ExpertLocal},
      {ch::kLinkStats, "link_stats_t", "1 Hz", Direction::Any},
  };
  return t;
}

/// Regex (LCM whole-name match) of the channels that cross the link in direction `d`.
inline std::string channelRegex(Direction d) {
  std::string r;
  for (auto& c : channelTable())
    if (c.dir == d) r += (r.empty() ? "" : "|") + std::string(c.name);
  return r.empty() ? std::string("$^") : "(" + r + ")";
}

}  // namespace vhmmt::comm
