// libFuzzer target: strict LCM decoding and validation of every message type the follower and
// the expert receive. Byte 0 picks the type, bytes 1-8 the receiver clock, the rest is the
// message. Each type's validator keeps its state across the inputs of one process (sequence and
// jump references), as on a live link.
#include <cstdint>
#include <cstring>

#include "comm/validate.hpp"

using namespace vhmmt;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static comm::GoalValidator goals(comm::GoalLimits(), "GOAL_POSE", 1000000, [](const std::string&) {});
  static comm::InputValidator inputs(comm::InputValidator::Limits(), 1000000, [](const std::string&) {});
  if (size < 9) return 0;
  utime_t now;
  std::memcpy(&now, data + 1, sizeof now);
  const uint8_t* msg = data + 9;
  const size_t n = size - 9;
  switch (data[0] % 8) {
    case 0: {
      vhmmt_msgs::goal_pose_t g;
      goals.checkRaw(msg, n, now, g);
      break;
    }
    case 1: { vhmmt_msgs::robot_state_t m; inputs.checkRaw(msg, n, now, m); break; }
    case 2: { vhmmt_msgs::contact_force_t m; inputs.checkRaw(msg, n, now, m); break; }
    case 3: { vhmmt_msgs::us_frame_t m; inputs.checkRaw(msg, n, now, m); break; }
    case 4: { vhmmt_msgs::rgb_frame_t m; inputs.checkRaw(msg, n, now, m); break; }
    case 5: { vhmmt_msgs::depth_frame_t m; inputs.checkRaw(msg, n, now, m); break; }
    case 6: { vhmmt_msgs::point_cloud_t m; inputs.checkRaw(msg, n, now, m); break; }
    case 7: { vhmmt_msgs::sweep_frame_t m; inputs.checkRaw(msg, n, now, m); break; }
  }
  return 0;
}
