// Expert-side teleoperation state machine (paper Sec. II-B "Calibration", last paragraphs):
// idle, alignment, calibration, indexing and teleoperation, switched by stylus buttons, the
// alignment of the handle with the follower, and calibration requests.
//
//   Idle --mode button / start()--> Alignment      (latches the follower pose sTf_hold)
//   Alignment: logs the angular error between handle and follower (as seen in the camera);
//     error < align_threshold_rad for align_hold_s --> T_off = alignTo(sTf_hold, mTh),
//     Teleoperation (the first command equals sTf_hold: no jump)
//   Teleoperation: goal sTf = T_off sTr mTh inv(fTu)
//     index button pressed --> Indexing (goal frozen at sTf0, clutch = true, no haptic force)
//   Indexing --index button released--> T_off <- sTf0 inv(inv(T_off) sTf1), Teleoperation
//   Alignment / Teleoperation / Indexing --mode button / stop()--> Idle
//   Idle --requestCalibration()--> Calibration --finishCalibration(sTr, fTu)--> Idle
//
// The state numbers are the goal_pose_t.mode values. Inputs are what the expert station has:
// the device state and the (delayed) robot state from the link.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "comm/time.hpp"
#include "expert/haptic_device.hpp"
#include "expert/teleop_mapping.hpp"
#include "expert/virtual_fixture.hpp"
#include "vhmmt_msgs/sm_event_t.hpp"

namespace vhmmt::expert {

enum class TeleopState : std::int8_t { Idle = 0, Alignment = 1, Calibration = 2, Indexing = 3, Teleoperation = 4 };
const char* toString(TeleopState s);

struct TeleopFsmConfig {
  /// Alignment completes when the handle-follower angle stays below this (rad; 5 deg).
  double align_threshold_rad = 5.0 * 3.14159265358979323846 / 180.0;
  /// ... for this long (s), so that a hand swinging through the threshold does not trigger it.
  double align_hold_s = 0.2;
  /// Alignment error log period (s) (the paper printed it on screen).
  double align_log_period_s = 0.1;
  /// Re-indexing with the paper's full formula (true) or translation only (false).
  bool reindex_orientation = true;
  std::uint32_t index_button = kButtonIndex;
  std::uint32_t mode_button = kButtonMode;
};

struct TeleopInput {
  utime_t utime = 0;
  Eigen::Isometry3d mTh = Eigen::Isometry3d::Identity();  ///< handle pose (device base m)
  std::uint32_t buttons = 0;                              ///< stylus button bitmask
  /// Latest follower flange pose received over the link (base s), and whether there is one.
  Eigen::Isometry3d sTf_measured = Eigen::Isometry3d::Identity();
  bool robot_state_valid = false;
};

struct TeleopTransition {
  utime_t utime = 0;
  TeleopState from = TeleopState::Idle, to = TeleopState::Idle;
  std::string reason;
  double value = 0.0;
};
vhmmt_msgs::sm_event_t toMsg(const TeleopTransition& t, std::int64_t seq);

struct TeleopOutput {
  TeleopState state = TeleopState::Idle;
  bool send_goal = false;  ///< a goal pose should be sent this tick
  Eigen::Isometry3d sTf_goal = Eigen::Isometry3d::Identity();
  bool clutch = false;               ///< goal_pose_t.clutch (indexing: follower frozen)
  bool haptics_enabled = false;      ///< render the fixture force (teleoperation only)
  double alignment_error_rad = 0.0;  ///< valid in Alignment
};

class TeleopFsm {
 public:
  /// @throws std::invalid_argument for a non-positive threshold or negative hold time.
  explicit TeleopFsm(const TeleopMapping& mapping, const TeleopFsmConfig& cfg = {});

  /// One expert tick (any rate; button edges are detected between consecutive calls).
  TeleopOutput step(const TeleopInput& in);

  void start(utime_t t);  ///< Idle -> Alignment (needs a robot state; ignored otherwise)
  void stop(utime_t t, const std::string& reason = "stop");  ///< -> Idle
  /// Idle -> Calibration. @return false (no change) from any other state.
  bool requestCalibration(utime_t t);
  /// Calibration -> Idle with the new calibration in the mapping.
  void finishCalibration(utime_t t, const Eigen::Isometry3d& sTr, const Eigen::Isometry3d& fTu);

  TeleopState state() const { return state_; }
  const TeleopMapping& mapping() const { return mapping_; }
  /// Transitions since the last call (for SM_EVENT_EXPERT), then cleared.
  std::vector<TeleopTransition> takeTransitions();
  /// (utime, alignment error rad) samples logged during alignment phases.
  const std::vector<std::pair<utime_t, double>>& alignmentLog() const { return align_log_; }
  const Eigen::Isometry3d& lastGoal() const { return last_goal_; }

 private:
  void go(utime_t t, TeleopState to, const std::string& reason, double value = 0.0);
  /// The state's reaction to this tick's button edges (pressed, released) and, in alignment, to
  /// the alignment error; may change state.
  void handleEvents(const TeleopInput& in, std::uint32_t pressed, std::uint32_t released);
  /// Alignment: logs the error (rad) and goes to teleoperation once it stayed below the threshold
  /// for align_hold_s.
  void stepAlignment(const TeleopInput& in);
  /// The outputs (goal, clutch, haptics) of the current state; remembers the goal sent.
  TeleopOutput stateOutputs(const TeleopInput& in);

  TeleopMapping mapping_;
  TeleopFsmConfig cfg_;
  TeleopState state_ = TeleopState::Idle;
  std::uint32_t prev_buttons_ = 0;
  bool have_robot_ = false;
  Eigen::Isometry3d sTf_latest_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d sTf_hold_ = Eigen::Isometry3d::Identity();  // alignment: follower held here
  Eigen::Isometry3d sTf0_ = Eigen::Isometry3d::Identity();      // indexing: frozen goal
  Eigen::Isometry3d last_goal_ = Eigen::Isometry3d::Identity();
  utime_t below_since_ = -1;
  utime_t last_log_ = -1;
  std::vector<TeleopTransition> transitions_;
  std::vector<std::pair<utime_t, double>> align_log_;
};

/// The expert's 1 kHz servo tick wired together: device + hand -> state machine -> fixture ->
/// force for the next tick. Holds references; all objects must outlive it. Order per tick:
///  1. the device integrates one period with the hand target and the force from the last tick;
///  2. the FSM turns the device state (and the latest robot state) into a goal;
///  3. in Teleoperation the fixture renders at the HIP (mapped into s) and the force is mapped
///     back into the device base; otherwise the force is zero and the proxy is left alone
///     (the HIP in s is continuous across re-indexing, so the proxy stays valid); on entering
///     Teleoperation from Alignment the proxy is reset onto the HIP.
class TeleopLoop {
 public:
  struct Tick {
    HapticDeviceState device;
    TeleopOutput teleop;
    FixtureOutput fixture;                                // valid if teleop.haptics_enabled
    Eigen::Vector3d force_m = Eigen::Vector3d::Zero();    ///< command for the next device tick (N, m)
    Eigen::Vector3d hip_s = Eigen::Vector3d::Zero();      ///< HIP in s (m)
  };
  /// fixture may be null (no haptic model yet: zero force).
  TeleopLoop(InputDevice& device, TeleopFsm& fsm, VirtualFixture* fixture) : dev_(device), fsm_(fsm), fx_(fixture) {}
  Tick step(const HandTarget& hand, const Eigen::Isometry3d& sTf_measured, bool robot_state_valid);
  void setFixture(VirtualFixture* fixture) { fx_ = fixture; }
  const Tick& last() const { return last_; }

 private:
  InputDevice& dev_;
  TeleopFsm& fsm_;
  VirtualFixture* fx_;
  Eigen::Vector3d force_m_ = Eigen::Vector3d::Zero();
  TeleopState prev_state_ = TeleopState::Idle;
  Tick last_;
};

}  // namespace vhmmt::expert
